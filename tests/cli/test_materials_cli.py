"""``powder-codesign materials list|aor|calibrate|check`` (fast: a tiny calibration budget into a tmp library)."""

from __future__ import annotations

import json

import pytest

from powder_codesign.cli.common import run_cli
from powder_codesign.cli.main import cli
from powder_codesign.sim.calibrate import SHIPPED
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
    assert code == 0 and "semolina" in out and "in distribution" in out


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
                         str(path), "--json")
    assert code == 0, err
    assert [r["name"] for r in json.loads(out)["materials"]] == ["mine"]
    code, _, err = run(capsys, "materials", "calibrate", "other=40", "--budget", "1", "--k", "1", "--library",
                       str(path))
    assert code == 0, err
    materials = list(MaterialLibrary.read(path).values())
    assert [m.name for m in materials] == ["mine", "other"]  # merged, not replaced
    assert materials[0].note.startswith("user powder")
    # free-flowing powders (AoR ≤ 40°) are calibrated without cohesion
    assert all(p.cohesion == 0.0 for m in materials for p in m.parameter_sets)
    code, _, err = run(capsys, "materials", "calibrate", "mine", "--library", str(path))
    assert code == 2 and "NAME=AOR" in err


def test_a_user_powder_goes_to_the_user_library_and_survives_a_reinstall(capsys):
    shipped = shipped_path().read_bytes()
    code, _, err = run(capsys, "materials", "calibrate", "mine=30", "--budget", "1", "--k", "1")
    assert code == 0, err
    assert shipped_path().read_bytes() == shipped  # the installed package is never written
    assert [m.name for m in MaterialLibrary.read(user_path()).values()] == ["mine"]
    # a reinstall replaces the package's files, not the user's: the powder is still looked up everywhere
    merged = MaterialLibrary.load()
    assert "mine" in merged and set(SHIPPED) <= set(merged) and merged.sources["mine"] == user_path()
    code, out, _ = run(capsys, "materials", "list", "--json")
    listing = json.loads(out)
    assert listing["user_exists"] and {r["name"]: r["source"] for r in listing["materials"]}["mine"] == str(user_path())
    user_path().unlink()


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
