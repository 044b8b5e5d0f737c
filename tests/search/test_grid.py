"""A tiny real grid search in both fidelities, resumable; designs side by side on a pool."""

from __future__ import annotations

import csv
import importlib
from contextlib import contextmanager
from dataclasses import replace

import pytest

from powder_codesign import ToolDesign
from powder_codesign.errors import InputError
from powder_codesign.morphology.presets import grid_designs
from powder_codesign.search import Registry, run_grid
from powder_codesign.search.trial import run_trial


def test_tiny_grid_in_both_fidelities_resumes(tmp_path, tiny):
    config = replace(tiny, grid_budget=2, grid_seeds=1, grid_fidelities=("low", "high"))
    designs = [ToolDesign.preset("grid-d0.7-w0.7-manual"), ToolDesign.preset("grid-d1.5-w1.5-full")]
    summary = run_grid(config, tmp_path, designs=designs, log=lambda m: None)
    rows = list(csv.DictReader((tmp_path / "results.csv").read_text().splitlines()))
    assert [r["key"] for r in rows] == [d.key for d in designs]
    assert all(float(r["error_low_mg"]) >= 0 and float(r["error_high_mg"]) >= 0 for r in rows)
    assert summary["episodes"] == 4 and (tmp_path / "results.json").exists()
    again = run_grid(config, tmp_path, designs=designs, resume=True, log=lambda m: None)
    assert len(Registry(tmp_path)) == 2 and again["best"] == summary["best"]


def test_a_resumed_grid_runs_its_crashed_designs_again(tmp_path, tiny, fake, monkeypatch):
    from tests.search.conftest import fail_at_call

    config = replace(tiny, grid_budget=2, grid_seeds=1, grid_fidelities=("low",), workers=1)
    designs = [ToolDesign.preset("grid-d0.7-w0.7-manual"), ToolDesign.preset("grid-d1.5-w1.5-full")]
    fail_at_call(monkeypatch, "_evaluate", 2, RuntimeError("the worker running it died"))
    first = run_grid(config, tmp_path, designs=designs, log=lambda m: None)
    assert [r["status"] for r in first["results"]] == ["ok", "crashed"]
    again = run_grid(config, tmp_path, designs=designs, resume=True, log=lambda m: None)
    assert [r["status"] for r in again["results"]] == ["ok", "ok"]
    assert [(r.key, r.status) for r in Registry(tmp_path)] == [
        (designs[0].key, "ok"), (designs[1].key, "crashed"), (designs[1].key, "ok")]  # the first design once


class NewestFirst:
    """Runs each trial in this process when it is submitted and gives back the newest result first, while two
    are in flight: a completion order a two-worker pool can give, made repeatable."""

    description = "2 in flight, newest result first"

    def __init__(self):
        self.outcomes, self.most_in_flight = {}, 0

    def capacity(self):
        return 2

    def submit(self, task, name):
        self.outcomes[name] = run_trial(task)
        self.most_in_flight = max(self.most_in_flight, len(self.outcomes))
        return name

    def wait(self, handles):
        return [(handles[-1], self.outcomes.pop(handles[-1]))]


def test_grid_designs_in_flight_side_by_side_keep_their_order_and_resume(tmp_path, tiny, fake, monkeypatch):
    pool = NewestFirst()

    @contextmanager
    def open_pool(workers, scheduler, run_dir, log):
        yield pool

    designs = grid_designs()[:5]
    serial = run_grid(tiny, tmp_path / "serial", designs=designs, log=lambda m: None)
    # the module, not the function the package exports as ``grid``
    monkeypatch.setattr(importlib.import_module("powder_codesign.search.grid"), "open_pool", open_pool)
    side_by_side = run_grid(tiny, tmp_path / "two", designs=designs, log=lambda m: None)
    assert pool.most_in_flight == 2
    recorded = [r.key for r in Registry(tmp_path / "two")]
    assert sorted(recorded) == sorted(d.key for d in designs) and recorded != [d.key for d in designs]
    rows = list(csv.DictReader((tmp_path / "two" / "results.csv").read_text().splitlines()))
    assert [r["key"] for r in rows] == [d.key for d in designs]
    assert [r["score"] for r in side_by_side["results"]] == [r["score"] for r in serial["results"]]
    fake.clear()
    again = run_grid(tiny, tmp_path / "two", designs=designs, resume=True, log=lambda m: None)
    assert fake == [] and again["best"] == serial["best"]


def test_grid_refuses_workers_beside_a_scheduler_before_touching_the_folder(tmp_path, tiny):
    with pytest.raises(InputError, match="workers: 2 with a scheduler"):
        run_grid(replace(tiny, workers=2), tmp_path / "grid", scheduler="tcp://127.0.0.1:8786")
    assert not (tmp_path / "grid").exists()
