"""``powder-codesign materials list|aor|calibrate`` (fast: a tiny calibration budget into a tmp library)."""

from __future__ import annotations

import json

from powder_codesign.cli.common import run_cli
from powder_codesign.cli.main import cli
from powder_codesign.sim.calibrate import SHIPPED, read_library


def run(capsys, *args: str) -> tuple[int, str, str]:
    code = run_cli(cli, list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_list_shows_the_shipped_library(capsys):
    code, out, _ = run(capsys, "materials", "list", "--json")
    assert code == 0
    rows = {r["name"]: r for r in json.loads(out)["materials"]}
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
    code, _, err = run(capsys, "materials", "aor", "--material", "sand", "--set", "9")
    assert code == 2 and "set" in err
    code, _, err = run(capsys, "materials", "aor")
    assert code == 2 and "--material" in err
    code, _, err = run(capsys, "materials", "aor", "--material", "sand", "--friction", "0.3")
    assert code == 2


def test_calibrate_merges_a_user_powder_into_a_library(capsys, tmp_path):
    path = tmp_path / "lib.json"
    code, out, err = run(capsys, "materials", "calibrate", "mine=30", "--budget", "2", "--k", "1", "--path",
                         str(path), "--json")
    assert code == 0, err
    assert [r["name"] for r in json.loads(out)["materials"]] == ["mine"]
    code, _, err = run(capsys, "materials", "calibrate", "other=40", "--budget", "1", "--k", "1", "--path", str(path))
    assert code == 0, err
    _, materials = read_library(path)
    assert [m.name for m in materials] == ["mine", "other"]  # merged, not replaced
    assert materials[0].note.startswith("user powder")
    # free-flowing powders (AoR ≤ 40°) are calibrated without cohesion
    assert all(p.cohesion == 0.0 for m in materials for p in m.parameter_sets)
    code, _, err = run(capsys, "materials", "calibrate", "mine", "--path", str(path))
    assert code == 2 and "NAME=AOR" in err
