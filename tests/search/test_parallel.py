"""Trials on Dask workers: a 2-worker search whose worker is killed mid-trial and whose main process is then
killed (SIGKILL) and resumed; a search on the workers of a running scheduler. Real (tiny) training."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import pytest

from powder_codesign.search import Registry, run_search
from powder_codesign.utils.lock import holder
from tests.search.conftest import SMALL_DEMO_YAML

TINY = SMALL_DEMO_YAML + "eval_episodes: 1\nn_initial: 3\nmin_trials: 3\nchallengers: 200\nuse_similarity: false\n"
TOTAL = 6  # six 1-episode trials of Hyperband's first rung (it holds 9), whatever order they finish in
DEADLINE_S = 240


def _wait_for(what: str, check, proc: subprocess.Popen, log: Path):
    deadline = time.monotonic() + DEADLINE_S
    while time.monotonic() < deadline:
        found = check()
        if found:
            return found
        assert proc.poll() is None, f"the search ended before {what}:\n{log.read_text()[-3000:]}"
        time.sleep(0.05)
    raise AssertionError(f"no {what} within {DEADLINE_S} s")


def _lock_holder(out: Path, main_pid: int):
    """(pid, design key) of a worker process holding a trial's lock now."""
    for lock in out.glob("locks/*/*.lock"):
        held = holder(lock)
        if held is not None and held[1] != main_pid:
            return held[1], lock.name.removesuffix(".lock")
    return None


def _trials(out: Path) -> list:
    return [r for r in Registry(out) if r.kind == "trial"]


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory) -> SimpleNamespace:
    """A 2-worker search: a worker is killed during its trial, later the main process is killed with SIGKILL
    while trials are in flight, and the search is resumed to its end."""
    root = tmp_path_factory.mktemp("parallel")
    env = dict(os.environ, POWDER_CODESIGN_CACHE=str(root / "cache"))
    (root / "tiny.yaml").write_text(TINY)
    out = root / "run"
    args = [sys.executable, "-m", "powder_codesign.cli.main", "search", "--config", str(root / "tiny.yaml"),
            "--budget-episodes", str(TOTAL), "--workers", "2", "--out", str(out), "--json"]
    log = root / "session-1.log"
    with open(log, "w") as err:
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=err, env=env)
        try:
            worker_pid, key = _wait_for("trial holding its lock", lambda: _lock_holder(out, proc.pid), proc, log)
            os.kill(worker_pid, signal.SIGKILL)
            _wait_for("third record", lambda: len(_trials(out)) >= 3, proc, log)
            proc.send_signal(signal.SIGKILL)
        finally:
            proc.kill()
            proc.wait()
    before = _trials(out)
    resumed = subprocess.run([*args, "--resume"], capture_output=True, text=True, env=env, timeout=DEADLINE_S)
    assert resumed.returncode == 0, resumed.stderr
    return SimpleNamespace(out=out, main_pid=proc.pid, worker_pid=worker_pid, killed_key=key, before=before,
                           summary=json.loads(resumed.stdout), after=_trials(out), stderr=resumed.stderr)


@pytest.mark.slow
def test_a_killed_worker_costs_only_its_trial(interrupted):
    crashed = [r for r in interrupted.after if r.status == "crashed"]
    assert [r.key for r in crashed] == [interrupted.killed_key]
    assert "the worker running it died" in crashed[0].error and crashed[0].score is None
    assert interrupted.worker_pid != interrupted.main_pid
    others = [r for r in interrupted.after if r.status == "ok"]
    assert len(others) == TOTAL - 1 and all(r.score is not None and r.lineage == "scratch" for r in others)
    assert interrupted.summary["crashed"] == 1
    assert any(r.told_after > r.ask for r in interrupted.after)  # trials ran side by side: asks ahead of results


@pytest.mark.slow
def test_resume_after_the_main_process_is_killed(interrupted):
    before, after, summary = interrupted.before, interrupted.after, interrupted.summary
    assert 3 <= len(before) < len(after)  # the kill left trials in flight; they ran again after the resume
    assert [r.to_dict() for r in after[: len(before)]] == [r.to_dict() for r in before]
    assert summary["replay"] == {"told": len(before), "diverged": 0}  # SMAC went the recorded way again
    # every ask up to the one the budget stopped has exactly one record: none lost, none repeated
    assert sorted(r.ask for r in after) == list(range(1, len(after) + 1))
    assert len({(r.key, r.budget) for r in after}) == len(after)
    # the same as an uninterrupted run: six 1-episode trials, stopped by the episode budget
    assert summary["episodes_spent"] == TOTAL == len(after) and all(r.budget == 1 for r in after)
    assert summary["stopped"].startswith(f"episode budget: {TOTAL} of {TOTAL} spent")
    rows = list(csv.DictReader((interrupted.out / "progress.csv").read_text().splitlines()))
    assert len(rows) == TOTAL and int(rows[-1]["episodes_spent"]) == TOTAL
    assert (interrupted.out / "smac" / "session-2").is_dir()


def test_search_on_the_workers_of_a_running_scheduler(tmp_path, tiny):
    from distributed import LocalCluster

    messages: list[str] = []
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        config = replace(tiny, total_episodes=2, use_similarity=False)
        summary = run_search(config, tmp_path / "run", scheduler=cluster.scheduler_address, log=messages.append)
    trials = _trials(tmp_path / "run")
    assert summary["crashed"] == 0 and summary["episodes_spent"] == 2 == len(trials)
    assert [(r.ask, r.told_after) for r in trials] == [(1, 1), (2, 2)]  # one worker thread: one in flight
    assert f"the Dask workers of {cluster.scheduler_address}" in messages[0]
    with pytest.raises(ValueError, match="workers: 2 with a scheduler"):
        run_search(replace(config, workers=2), tmp_path / "other", scheduler=cluster.scheduler_address)
    with pytest.raises(ValueError, match=r"scheduler: 'tcp://127.0.0.1:x' is not an address .*tcp://host:8786"):
        run_search(config, tmp_path / "other", scheduler="tcp://127.0.0.1:x")
    with pytest.raises(ValueError, match="is unreachable"):
        run_search(config, tmp_path / "other", scheduler=cluster.scheduler_address)  # closed now
    assert not (tmp_path / "other").exists()
