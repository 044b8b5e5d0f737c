"""``powder-codesign materials list|aor|calibrate|check`` (fast: a tiny calibration budget into a tmp library)."""

from __future__ import annotations

import json

import pytest

from powder_codesign.cli.common import run_cli
from powder_codesign.cli.main import cli
from powder_codesign.sim.calibrate import SHIPPED
from powder_codesign.sim.config import FIDELITY_NAMES
from powder_codesign.sim.library import MaterialLibrary, shipped_path, user_path


def run(capsys, *args: str) -> tuple[int, str, str]:
    code = run_cli(cli, list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_list_shows_the_shipped_library_and_where_the_user_library_goes(capsys):
    code, out, _ = run(capsys, "materials", "list", "--json")
    assert code == 0
    listing = json.loads(out)
    assert listing["path"] == str(shipped_path()) and listing["user_path"] == str(user_path())
    assert not listing["user_exists"]
    rows = {r["name"]: r for r in listing["materials"]}
    assert set(SHIPPED) <= set(rows)
    assert rows["sand"]["target_aor_deg"] == 28.0 and rows["sand"]["in_distribution"]
    assert not rows["flour"]["in_distribution"] and rows["flour"]["sets"] == 7
    code, out, _ = run(capsys, "materials", "list")
    assert code == 0 and "semolina" in out and "in distribution" in out and "(low fidelity)" in out
    code, out, _ = run(capsys, "materials", "list", "--fidelity", "high", "--json")
    assert code == 0 and json.loads(out)["path"] == str(shipped_path("high"))


def test_aor_of_explicit_parameters_writes_the_heap_png(capsys, tmp_path):
    png = tmp_path / "heap.png"
    code, out, err = run(capsys, "materials", "aor", "--friction", "0.1", "--png", str(png), "--json")
    assert code == 0, err
    info = json.loads(out)
    assert 15.0 < info["aor_deg"] < 60.0
    assert abs(info["params"]["friction_dynamic"] - 0.08) < 1e-12
    assert png.stat().st_size > 1000


def test_aor_errors_are_one_line_with_exit_2(capsys):
    code, _, err = run(capsys, "materials", "aor", "--material", "chalk")
    assert code == 2 and "chalk" in err and err.count("\n") == 1
    code, _, err = run(capsys, "materials", "aor", "--material", "sand", "--parameter-set", "9")
    assert code == 2 and "--parameter-set" in err
    code, _, err = run(capsys, "materials", "aor")
    assert code == 2 and "--material" in err
    code, _, err = run(capsys, "materials", "aor", "--material", "sand", "--friction", "0.3")
    assert code == 2


@pytest.mark.slow
def test_calibrate_merges_a_user_powder_into_a_library(capsys, tmp_path):
    path = tmp_path / "lib.json"
    code, out, err = run(capsys, "materials", "calibrate", "mine=30", "--budget", "2", "--k", "1", "--library",
                         str(path), "--fidelity", "low", "--json")
    assert code == 0, err
    (done,) = json.loads(out)["libraries"]
    assert done["fidelities"] == ["low"] and [r["name"] for r in done["materials"]] == ["mine"]
    code, _, err = run(capsys, "materials", "calibrate", "other=40", "--budget", "1", "--k", "1", "--library",
                       str(path), "--fidelity", "low")
    assert code == 0, err
    materials = list(MaterialLibrary.read(path).values())
    assert [m.name for m in materials] == ["mine", "other"]  # merged, not replaced
    assert materials[0].note.startswith("user powder")
    # free-flowing powders (AoR ≤ 40°) are calibrated without cohesion
    assert all(p.cohesion == 0.0 for m in materials for p in m.parameter_sets)
    code, _, err = run(capsys, "materials", "calibrate", "mine", "--library", str(path), "--fidelity", "low")
    assert code == 2 and "NAME=AOR" in err


def test_a_user_powder_goes_to_the_user_libraries_and_survives_a_reinstall(capsys):
    shipped = {f: shipped_path(f).read_bytes() for f in FIDELITY_NAMES}
    code, _, err = run(capsys, "materials", "calibrate", "mine=30", "--budget", "1", "--k", "1")
    assert code == 0, err
    for fidelity in FIDELITY_NAMES:  # calibrated at each fidelity's stepping, into its user library
        assert shipped_path(fidelity).read_bytes() == shipped[fidelity]  # the installed package is never written
        user = MaterialLibrary.read(user_path(fidelity))
        assert [m.name for m in user.values()] == ["mine"] and fidelity in user.fidelities
        # a reinstall replaces the package's files, not the user's: the powder is still looked up everywhere
        merged = MaterialLibrary.load(fidelity=fidelity)
        assert "mine" in merged and set(SHIPPED) <= set(merged) and merged.sources["mine"] == user_path(fidelity)
    code, out, _ = run(capsys, "materials", "list", "--json")
    listing = json.loads(out)
    assert listing["user_exists"] and {r["name"]: r["source"] for r in listing["materials"]}["mine"] == str(user_path())
    for path in {user_path(f) for f in FIDELITY_NAMES}:  # one file where the fidelities step alike
        path.unlink()


def test_a_library_calibrated_at_other_settings_is_refused(tmp_path):
    import gymnasium as gym

    from powder_codesign.sim.library import calibration_settings

    other = MaterialLibrary(tuple(MaterialLibrary.shipped().values()), calibration_settings().replace(dt=1e-3),
                            tmp_path / "old.json")
    other.write()
    with pytest.raises(ValueError, match=r"calibrated at other solver settings \(dt 0.001 ≠ 0.0005"):
        gym.make("PowderWeighing-v0", library=MaterialLibrary.read(tmp_path / "old.json"))
    with pytest.raises(ValueError, match="other solver settings"):
        MaterialLibrary.shipped().merged(other)
    # a library of another stepping (sleeping particles) is refused, naming the library of this one
    sleeping = MaterialLibrary(tuple(MaterialLibrary.shipped().values()),
                               calibration_settings().replace(sleep_speed=1.0))
    with pytest.raises(ValueError, match=r"sleep_speed 1.0 ≠ 0.0.*use the library calibrated at this stepping "
                                         r"\(materials.json\)"):
        gym.make("PowderWeighing-v0", fidelity="high", library=sleeping)


def test_each_fidelity_ships_the_same_powders_calibrated_at_its_stepping():
    # each fidelity reads the library calibrated at its stepping: its own file where it steps its own way,
    # high fidelity's where it steps as that one does
    libraries = {f: MaterialLibrary.shipped(f) for f in FIDELITY_NAMES}
    for fidelity, library in libraries.items():
        assert fidelity in library.fidelities
        assert (shipped_path(fidelity) == shipped_path("high")) == (set(library.fidelities) == set(FIDELITY_NAMES))
    low, high = libraries["low"], libraries["high"]
    assert list(low) == list(high) and all(low[n].aor_deg == high[n].aor_deg for n in low)
    assert all(len(low[n].parameter_sets) == len(high[n].parameter_sets) == 7 for n in low)


def test_nothing_is_written_into_an_installed_package(tmp_path):
    installed = tmp_path / "lib" / "site-packages" / "powder_codesign" / "data" / "materials.json"
    with pytest.raises(ValueError, match="inside the installed package"):
        MaterialLibrary.shipped().write(installed)
    assert not installed.exists()


def test_check_re_measures_a_library(capsys, tmp_path):
    path = tmp_path / "lib.json"
    MaterialLibrary.shipped().only(["sand"]).write(path)
    code, out, err = run(capsys, "materials", "check", "sand", "--repeats", "1", "--library", str(path), "--json")
    assert code in (0, 1), err
    (row,) = json.loads(out)["materials"]
    assert row["name"] == "sand" and len(row["angles_deg"]) == 7
