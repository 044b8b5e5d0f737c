"""``powder-codesign report``: through the real entry point, and its one-line errors (in process)."""

from __future__ import annotations

import json

from powder_codesign.cli.common import run_cli
from powder_codesign.cli.main import cli
from tests.cli.test_search_cli import run


def test_report_json_prints_one_object_and_compares_runs(grid_run, demo_run, tmp_path):
    demo, _ = demo_run
    proc = run("report", "--run", str(grid_run), "--out", str(tmp_path / "r"), "--compare", str(demo), "--best", "1",
               "--no-animation", "--json")
    assert proc.returncode == 0, proc.stderr
    assert len(proc.stdout.strip().splitlines()) == 1
    result = json.loads(proc.stdout)
    assert result["html"] == str(tmp_path / "r" / "index.html") and (tmp_path / "r" / "index.html").exists()
    assert [e["label"] for e in result["exploration"]] == ["search (similarity BOHB)"]  # the grid run has no curve
    assert "unique-configurations" in result["figures"] and result["fidelity_gap"]["n"] == 2
    assert "report: " in proc.stderr  # progress on stderr


def test_bad_arguments_fail_in_one_line(grid_run, tmp_path, capsys):
    for args, message in [((str(tmp_path),), "is not a run folder (it has no run.json)"),
                          ((str(tmp_path / "missing"),), "does not exist"),
                          ((str(grid_run), "--compare", str(grid_run)), "is a grid run; comparison runs must"),
                          ((str(grid_run), "--best", "0"), "0 must be an integer in [1, 100000]")]:
        assert run_cli(cli, ["report", "--run", *args]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
