"""A tiny real grid search in both fidelities, resumable."""

from __future__ import annotations

import csv
from dataclasses import replace

from powder_codesign import ToolDesign
from powder_codesign.search import Registry, run_grid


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
