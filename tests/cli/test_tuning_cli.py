"""``powder-codesign tune-baseline`` and ``evaluate --baseline --gains`` in this process, at tiny sizes."""

from __future__ import annotations

import json

import pytest

from powder_codesign.morphology import ToolDesign
from powder_codesign.train import BaselineTuning, ScriptedController
from tests.conftest import fresh_bed_cache
from tests.hardening.conftest import cli_run, one_line_error

TASK = ["--materials", "salt", "--target-mg", "2", "--load-mg", "6,8"]
STANDARD = ToolDesign.preset("standard").key


@pytest.fixture(scope="module", autouse=True)
def _bed_cache(tmp_path_factory):
    yield from fresh_bed_cache(tmp_path_factory)


def tune(capsys, out, *args: str) -> tuple[int, str, str]:
    return cli_run(capsys, "tune-baseline", "--preset", "standard", "--episodes-per-material", "1", "--out", out,
                   *TASK, *args)


def test_tune_writes_the_design_file_resumes_it_and_refuses_other_settings(capsys, tmp_path):
    code, out, err = tune(capsys, tmp_path, "--candidates", "2", "--json")
    assert code == 0, err
    summary = json.loads(out)
    path = tmp_path / f"{STANDARD}.json"
    assert summary["file"] == str(path) and summary["complete"] and len(summary["scored"]) == 2
    assert summary["scored"][0]["gains"] == ScriptedController().gains
    assert BaselineTuning.load(path).best_gains == summary["best_gains"]
    code, out, err = tune(capsys, tmp_path, "--candidates", "3")  # resumed and extended: one more candidate
    assert code == 0 and "resuming" in err and len(BaselineTuning.load(path).scored) == 3
    assert "untuned" in out and "best #" in out and "L " in out
    code, _, err = tune(capsys, tmp_path, "--candidates", "3", "--seed", "1")
    assert "a tuning with other settings (seed 0 -> 1)" in one_line_error(code, err)


def test_evaluate_takes_the_gains_of_a_tuning_file_of_its_design_or_pairs(capsys, tmp_path):
    assert tune(capsys, tmp_path, "--candidates", "2")[0] == 0
    path = tmp_path / f"{STANDARD}.json"
    tuned = BaselineTuning.load(path)
    code, out, err = cli_run(capsys, "evaluate", "--baseline", "--gains", path, "--preset", "standard",
                             "--episodes-per-material", "1", "--json")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["gains"] == tuned.best_gains and set(summary["per_material"]) == {"salt"}  # the tuning's task
    code, _, err = cli_run(capsys, "evaluate", "--baseline", "--gains", path, "--preset", "config-2")
    assert f"tuned the design {STANDARD}, not the evaluated d1.10" in one_line_error(code, err)
    code, out, err = cli_run(capsys, "evaluate", "--baseline", "--gains", " hold_fraction=0.4, ease=2,overshoot=0.3",
                             "--episodes-per-material", "1", *TASK, "--json")
    assert code == 0, err
    assert json.loads(out)["gains"] == {"hold_fraction": 0.4, "ease": 2.0, "overshoot": 0.3}


@pytest.mark.parametrize(("gains", "message"), [
    ("ease=x", "--gains: ease: 'x' is not a number"),
    ("ease=11", "--gains: ease: 11.0 must be a number in [0, 10]"),
    ("foo=1", "--gains: unknown gain(s) ['foo']; allowed are ['ease', 'hold_fraction', 'overshoot']"),
    ("ease=1,ease=2", "give each gain once"),
    ("ease=1,,overshoot=0.2", "give each gain once"),
    ("nothing.json", "'nothing.json' is neither a file nor NAME=VALUE pairs"),
])
def test_bad_gains_are_one_line_errors(capsys, gains, message):
    code, _, err = cli_run(capsys, "evaluate", "--baseline", "--gains", gains)
    assert message in one_line_error(code, err)


def test_gains_need_the_baseline_and_a_readable_file(capsys, tmp_path):
    code, _, err = cli_run(capsys, "evaluate", "--run", tmp_path, "--gains", "ease=1")
    assert "--gains sets the gains of --baseline" in one_line_error(code, err)
    broken = tmp_path / "tuning.json"
    broken.write_text("{not json")
    code, _, err = cli_run(capsys, "evaluate", "--baseline", "--gains", broken)
    assert f"--gains: {broken}: not readable as a baseline tuning" in one_line_error(code, err)
