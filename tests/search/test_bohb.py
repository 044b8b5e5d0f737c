"""BOHB through SMAC3's ask/tell: budgets, the episode budget, warm starts, resume after a kill."""

from __future__ import annotations

import csv
import itertools
import json
from dataclasses import replace

import pytest

from powder_codesign.morphology.presets import grid_designs
from powder_codesign.search import Registry, run_grid, run_search
from tests.search.conftest import fail_at_call, fake_score


def _trials(out):
    return [(r.key, r.budget, r.episodes, r.score) for r in Registry(out) if r.kind == "trial"]


def test_search_stops_at_the_episode_budget_and_resumes_after_a_kill(tmp_path, tiny, fake, monkeypatch):
    config = replace(tiny, total_episodes=24, use_similarity=False)
    seen: list[tuple[int, int]] = []
    full = run_search(config, tmp_path / "full", log=lambda m: None, on_progress=lambda *a: seen.append(a))
    reference = _trials(tmp_path / "full")
    assert full["episodes_spent"] <= 24 and "episode budget" in full["stopped"]
    # progress: from nothing, once per trial, never backwards, ending at what was spent
    assert seen[0] == (0, 24) and len(seen) == len(reference) + 1 and seen[-1][0] == full["episodes_spent"]
    assert all(a[0] <= b[0] for a, b in itertools.pairwise(seen))
    assert {b for _, b, _, _ in reference} <= {1, 3, 9} and any(b == 9 for _, b, _, _ in reference)
    assert len({(k, b) for k, b, _, _ in reference}) == len(reference)  # no (design, budget) twice
    # a promoted design trains only the difference: every design's episodes sum to its highest budget
    for key in {k for k, _, _, _ in reference}:
        assert sum(e[0] for k, _, e, _ in reference if k == key) == max(b for k, b, _, _ in reference if k == key)

    fail_at_call(monkeypatch, "_train", 6, KeyboardInterrupt())  # killed during the sixth trial
    out = tmp_path / "killed"
    with pytest.raises(KeyboardInterrupt):
        run_search(config, out, log=lambda m: None)
    assert len(_trials(out)) == 5
    with pytest.raises(ValueError, match="already holds a search run; pass --resume"):
        run_search(config, out, log=lambda m: None)
    with pytest.raises(ValueError, match=r"settings differ .*\(eta \d+ -> 2\)"):
        run_search(replace(config, eta=2), out, resume=True, log=lambda m: None)
    fake.clear()
    resumed = run_search(config, out, resume=True, log=lambda m: None)
    assert _trials(out) == reference  # every finished trial once, the same episodes spent
    assert resumed["episodes_spent"] == full["episodes_spent"]
    assert len(fake) == len(reference) - 5  # only the unfinished trials trained
    assert (out / "smac" / "session-2").is_dir()
    rows = list(csv.DictReader((out / "progress.csv").read_text().splitlines()))
    assert int(rows[-1]["episodes_spent"]) == resumed["episodes_spent"]
    assert int(rows[-1]["unique_configurations"]) == resumed["unique_configurations"]
    one_worker = [(n, n) for n in range(1, 1 + len(reference))]  # each result told before the next ask
    assert [(r.ask, r.told_after) for r in Registry(out)] == one_worker
    # a run folder written before asks were recorded: its n-th record was the n-th ask
    old = tmp_path / "old"
    old.mkdir()
    (old / "run.json").write_text((out / "run.json").read_text())
    lines = [json.loads(line) for line in (out / "trials.jsonl").read_text().splitlines()[:5]]
    stripped = [{k: v for k, v in line.items() if k not in ("ask", "told_after")} for line in lines]
    (old / "trials.jsonl").write_text("".join(json.dumps(line) + "\n" for line in stripped))
    fake.clear()
    again = run_search(config, old, resume=True, log=lambda m: None)
    assert _trials(old) == reference and again["replay"] == {"told": 5, "diverged": 0}
    assert len(fake) == len(reference) - 5
    # a larger budget on resume continues the same search
    more = run_search(replace(config, total_episodes=40), out, resume=True, log=lambda m: None)
    assert _trials(out)[: len(reference)] == reference and more["episodes_spent"] > full["episodes_spent"]


def test_grid_results_warm_start_the_search_without_retraining(tmp_path, tiny, fake):
    config = replace(tiny, grid_seeds=2, grid_fidelities=("low", "high"), total_episodes=6)
    designs = grid_designs()[:4]
    grid = run_grid(config, tmp_path / "grid", designs=designs, log=lambda m: None)
    assert grid["designs"] == 4 and grid["best"] == min(designs, key=fake_score).key
    assert len(fake) == 8  # 4 designs × 2 seeds
    fake.clear()
    summary = run_search(config, tmp_path / "search", grid_dir=tmp_path / "grid", log=lambda m: None)
    warm = [r for r in Registry(tmp_path / "search") if r.kind == "warmstart"]
    assert [r.key for r in warm] == [d.key for d in designs] and all(r.budget == config.b_max for r in warm)
    assert {k for k, _, _ in fake}.isdisjoint(r.key for r in warm)  # never retrained
    assert summary["episodes_spent"] == sum(t - s for _, s, t in fake) <= 6


def test_tiny_real_search_end_to_end(tmp_path, tiny):
    config = replace(tiny, total_episodes=5, n_initial=3)
    summary = run_search(config, tmp_path, log=lambda m: None, best_stl=1)
    assert summary["trials"] >= 3 and summary["episodes_spent"] <= 5 and summary["crashed"] == 0
    best = summary["best"][0]
    assert best["error_mg"] >= 0 and (tmp_path / "best").is_dir() and best["stl"].endswith(".stl")
    assert json.loads((tmp_path / "summary.json").read_text())["best"][0]["key"] == best["key"]


def test_a_crashed_trial_is_recorded_and_the_search_goes_on(tmp_path, tiny, fake, monkeypatch):
    fail_at_call(monkeypatch, "_evaluate", 2, RuntimeError("the simulator blew up"))
    summary = run_search(replace(tiny, total_episodes=24, use_similarity=False), tmp_path, log=lambda m: None)
    crashed = [r for r in Registry(tmp_path) if r.status == "crashed"]
    assert summary["crashed"] == 1 and crashed[0].error == "RuntimeError: the simulator blew up"
    assert crashed[0].index == 1 and crashed[0].lineage is None and crashed[0].score is None
    # the surrogate was trained after the crash (SMAC's log-scaled costs cannot take the crash's infinite cost)
    assert summary["trials"] > 4 and "episode budget" in summary["stopped"]



ASK_SEQUENCE = """
import sys
from dataclasses import replace
from pathlib import Path
from smac.runhistory.dataclasses import TrialValue
from powder_codesign.morphology import ToolDesign
from powder_codesign.search import preset
from powder_codesign.search.bohb import make_smac
from tests.search.conftest import fake_score
config = replace(preset("demo"), challengers=200, n_initial=4, min_trials=3, use_similarity=False)
smac = make_smac(config, Path(sys.argv[1]), "session-1")
for _ in range(int(sys.argv[2])):
    info = smac.ask()
    design = ToolDesign.from_configuration(info.config)
    print(design.key, info.budget)
    smac.tell(info, TrialValue(cost=fake_score(design)))
"""


@pytest.mark.slow
def test_smac_asks_the_same_trials_in_every_process(tmp_path):
    """A resume is a new process: with another string-hash salt SMAC must still propose the same trials."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    runs = []
    for salt in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": salt}
        done = subprocess.run([sys.executable, "-c", ASK_SEQUENCE, str(tmp_path / salt), "16"], cwd=root, env=env,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        runs.append(done.stdout.splitlines())
    assert len(runs[0]) == 16 and runs[0] == runs[1]


def test_a_replay_that_leaves_the_recorded_path_stays_within_the_budget(tmp_path, tiny, fake):
    config = replace(tiny, total_episodes=24, use_similarity=False)
    run_search(config, tmp_path, log=lambda m: None)
    first = list(fake)  # what the first run trained: (key, start, target) per seed
    # other results than SMAC was told: the resumed SMAC models them and proposes other trials
    path = tmp_path / "trials.jsonl"
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    for line in lines:
        line["score"] = 10.0 - line["score"]
    path.write_text("".join(json.dumps(line) + "\n" for line in lines))
    fake.clear()
    resumed = run_search(config, tmp_path, resume=True, log=lambda m: None)
    assert resumed["replay"]["diverged"] > 0
    assert resumed["episodes_spent"] <= 24
    # counted independently of the registry: the first run's trainings plus the resumed run's new ones, and no
    # recorded training is run again (the recorded trials are replayed, not retrained: none is spent twice)
    assert resumed["episodes_spent"] == sum(t - s for _, s, t in first) + sum(t - s for _, s, t in fake)
    assert not set(first) & set(fake)
