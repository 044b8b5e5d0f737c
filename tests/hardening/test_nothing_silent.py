"""Issue 31, item 3: nothing silently ignored, clamped or replaced. The pitch is clamped at 0° and 45° (the
task's rule, SPEC §3): every step that was says so. A warm start that cannot apply (the run exists) is
refused; a resumed run refuses a change of what defines it (fidelity, task, search settings), naming the
field, its old and its new value."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from powder_codesign.env.weighing import PowderWeighingEnv
from powder_codesign.search import SearchConfig
from powder_codesign.search.run import prepare_run
from powder_codesign.sim.simulator import MAX_PITCH_DEG
from powder_codesign.train import checkpoint
from tests.hardening.conftest import TINY, cli_run, one_line_error


# ------------------------------------------------------------------------------ the pitch clamp
@pytest.fixture(scope="module")
def env():
    e = PowderWeighingEnv("standard", materials=["salt"], load_mg=(2.0, 2.0), target_mg=1.0)
    yield e
    e.close()


def test_every_clamped_step_says_so_in_its_info(env):
    env.reset(seed=0)
    _, _, *_, info = env.step(np.array([-1.0, -1.0]))  # tip back at level: −5° asked, nothing applied
    assert info["pitch_clamped"] and info["clamped_deg"] == pytest.approx(-env.task.max_incline_deg)
    assert info["pitch_deg"] == 0.0
    env.reset(seed=0)
    pitches, clamped = [], []
    while env.steps_done < env.task.steps:
        _, _, *_, info = env.step(np.array([1.0, -1.0]))  # full inclines: the pitch reaches 45° and stays
        pitches.append(info["pitch_deg"])
        clamped.append(info["clamped_deg"])
    step = env.task.max_incline_deg
    expected = [min((i + 1) * step, MAX_PITCH_DEG) for i in range(len(pitches))]
    assert pitches == pytest.approx(expected)
    # what was not applied is exactly the asked pitch beyond 45°, step by step; zero below it
    asked = [p + step for p in [0.0, *expected[:-1]]]
    assert clamped == pytest.approx([a - e for a, e in zip(asked, expected)], abs=1e-9)
    assert clamped[-1] == pytest.approx(env.task.steps * step - MAX_PITCH_DEG) and clamped[-1] > 0


def test_simulate_reports_its_clamped_steps_in_the_output_and_the_json(capsys, tmp_path):
    args = ["simulate", "--friction", "0.5", "--particles", "20", "--actions", "-3,0;3,0", "--frames-per-step",
            "1", "--no-gif", "--out"]
    code, out, err = cli_run(capsys, *args, tmp_path / "a", "--json")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["pitch_clamped_steps"] == [1]
    assert [s["clamped_deg"] for s in summary["steps"]] == pytest.approx([-3.0, 0.0])
    assert json.loads((tmp_path / "a" / "summary.json").read_text())["pitch_clamped_steps"] == [1]
    code, out, err = cli_run(capsys, *args, tmp_path / "b")
    lines = out.splitlines()
    assert code == 0 and "clamped" in next(x for x in lines if x.startswith("step  1"))
    assert "clamped" not in next(x for x in lines if x.startswith("step  2"))


# ------------------------------------------------------------------------------ warm starts and resumes
def test_a_warm_start_on_a_run_that_exists_is_refused(capsys, run_copy, trained_run):
    root = run_copy.parent.parent
    code, _, err = cli_run(capsys, "train", "--episodes", "4", "--out", root, "--warm-start", trained_run, *TINY)
    line = one_line_error(code, err)
    assert "--warm-start" in line and "already has 2 episodes" in line and "without a warm start" in line, line
    assert checkpoint.read(run_copy)["episodes"] == 2  # nothing trained


def test_rerunning_the_command_that_began_a_warm_started_run_resumes_it(capsys, tmp_path, trained_run):
    donor = tmp_path / "donor" / trained_run.parent.name / "seed-0"
    shutil.copytree(trained_run, donor)  # the same donor at another path: the run folder moved
    args = ["train", "--episodes", "2", "--out", tmp_path / "new", *TINY]
    assert cli_run(capsys, *args, "--warm-start", trained_run)[0] == 0
    code, out, err = cli_run(capsys, *args, "--warm-start", donor, "--json")
    assert code == 0, err
    assert json.loads(out)["warm_start"] == str(trained_run)


@pytest.mark.parametrize("change, named", [
    (["--fidelity", "high"], "fidelity: 'low' -> 'high'"),
    (["--target-mg", "3"], "target_mg [2.0, 2.0] -> [3.0, 3.0]"),
], ids=["fidelity", "task"])
def test_a_resumed_training_run_refuses_a_change_of_what_defines_it(capsys, run_copy, change, named):
    code, _, err = cli_run(capsys, "train", "--episodes", "4", "--out", run_copy.parent.parent, *TINY, *change)
    assert named in one_line_error(code, err)
    assert checkpoint.read(run_copy)["episodes"] == 2


@pytest.mark.parametrize("job", ["search", "grid"])
@pytest.mark.parametrize("field, value", [("fidelity", "high"), ("eta", 2), ("seed", 7)])
def test_a_resumed_search_or_grid_refuses_a_change_naming_old_and_new(capsys, tmp_path, job, field, value):
    out = tmp_path / "run"
    config = SearchConfig(base_policy=None, grid_warm_start=False)
    prepare_run(out, config, job, resume=False, extra={"designs": ["standard"]} if job == "grid" else {"grid": None})
    started = (out / "run.json").read_bytes()
    changed = tmp_path / "changed.yaml"
    changed.write_text(yaml.safe_dump({**config.to_dict(), field: value}))
    args = [job, "--config", changed, "--resume", "--out", out] + (["--designs", "standard"] if job == "grid" else [])
    code, _, err = cli_run(capsys, *args)
    line = one_line_error(code, err)
    old = config.to_dict()[field]
    assert f"{field} {old!r} -> {value!r}" in line, line
    assert (out / "run.json").read_bytes() == started and not (out / "trials.jsonl").exists()


def test_search_resume_with_the_same_settings_passes_the_check(tmp_path):
    config = SearchConfig(base_policy=None, grid_warm_start=False)
    prepare_run(Path(tmp_path), config, "search", resume=False)
    prepare_run(Path(tmp_path), SearchConfig(base_policy=None, grid_warm_start=False, total_episodes=5),
                "search", resume=True)  # the budget may change


@pytest.mark.parametrize("args, named", [
    (["--materials", "nope"], "materials"),  # found when the environment is made, inside the run's lock
    (["--episodes", "5"], "budget_episodes"),  # below the default learner's 10 demonstration episodes
], ids=["unknown material", "below the demonstrations"])
def test_a_training_refused_as_it_starts_leaves_no_folder(capsys, tmp_path, args, named):
    out = tmp_path / "out"
    code, _, err = cli_run(capsys, "train", "--episodes", "30", "--out", out, *args)
    assert named in one_line_error(code, err)
    assert not out.exists()  # before: <out>/<key>/seed-0/run.lock was left behind
