"""Grid search (paper §IV-B, SPEC §5.1): every grid design trained with n seeds, evaluated in each fidelity.

The designs run ``workers`` at a time on the search's pools (:mod:`.pool`); results go to
``<run>/results.csv`` and ``results.json`` in the designs' order; the run resumes from its registry, and
runs its crashed designs again.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from powder_codesign.morphology import ToolDesign
from powder_codesign.morphology.presets import grid_designs
from powder_codesign.search.config import SearchConfig
from powder_codesign.search.layout import RunLayout
from powder_codesign.search.objective import Objective
from powder_codesign.search.pool import Pool, check_pool, open_pool
from powder_codesign.search.registry import Registry, TrialRecord
from powder_codesign.search.run import prepare_run
from powder_codesign.search.trial import TrialTask
from powder_codesign.utils.io import atomic_write_json, atomic_write_text
from powder_codesign.utils.lock import run_folder
from powder_codesign.utils.log import Log, stderr_log


def grid_fidelities(config: SearchConfig) -> tuple[str, ...]:
    """The grid's fidelities with the search's own first (it is the score BOHB is warm-started with)."""
    return (config.fidelity, *(f for f in config.grid_fidelities if f != config.fidelity))


def run_grid(config: SearchConfig, out: str | Path, designs: Sequence[ToolDesign] | None = None,
             resume: bool = False, log: Log = stderr_log, scheduler: str | None = None) -> dict[str, Any]:
    """Train and evaluate *designs* (default: the 27 of :func:`grid_designs`), ``config.workers`` at a time
    (or on *scheduler*'s Dask workers); return the summary."""
    check_pool(config.workers, scheduler)
    out = Path(out)
    designs = list(grid_designs() if designs is None else designs)
    with run_folder(out, "out"):  # no second job in this folder while this one runs
        return _grid(config, out, designs, resume, log, scheduler)


def _grid(config: SearchConfig, out: Path, designs: list[ToolDesign], resume: bool, log: Log,
          scheduler: str | None) -> dict[str, Any]:
    prepare_run(out, config, "grid", resume, extra={"designs": [d.key for d in designs]})
    registry = Registry(out)
    objective = Objective(config, out, registry, kind="grid", seeds=range(config.seed, config.seed + config.grid_seeds),
                          fidelities=grid_fidelities(config), use_similarity=False, log=log)
    # a design that crashed (a lost worker, say) runs again: unlike a search's trials, a grid's are a fixed list
    records = {d.key: r for d in designs
               if (r := objective.cached(d, config.grid_episodes)) is not None and r.status == "ok"}
    todo = list({d.key: d for d in designs if d.key not in records}.values())  # a design named twice runs once
    if todo:
        with open_pool(config.workers, scheduler, out, log) as pool:
            records.update(_train_designs(objective, pool, todo, config.grid_episodes, len(designs) - len(todo),
                                          len(designs)))
    return write_results(out, [records[d.key] for d in designs])


def _train_designs(objective: Objective, pool: Pool, designs: list[ToolDesign], budget: int, done: int,
                   total: int) -> dict[str, TrialRecord]:
    """Run *designs* on *pool*, as many at a time as it takes; each record is appended as its trial ends."""
    queue, running, records = list(designs), {}, {}
    while queue or running:
        while queue and len(running) < pool.capacity():
            design = queue.pop(0)
            plan = objective.plan(design, budget)
            objective.log(f"[grid] {design.key} budget {budget}: {plan.describe()}, seeds {list(objective.seeds)}")
            running[pool.submit(TrialTask.of(objective, design, budget, plan), f"grid-{design.key}")] = design, plan
        for handle, outcome in pool.wait(list(running)):
            design, plan = running.pop(handle)
            record = objective.registry.append(objective.make_record(design, budget, plan, outcome,
                                                                     objective.registry.next_index()))
            records[design.key] = record
            done += 1
            objective.report(f"grid {done}/{total}", record, outcome)
    return records


def write_results(out: Path, records: list[TrialRecord]) -> dict[str, Any]:
    rows = []
    for r in records:
        row: dict[str, Any] = {"key": r.key, "depth_scale": r.design["depth_scale"],
                               "width_scale": r.design["width_scale"], "budget": r.budget,
                               "seeds": len(r.seeds), "status": r.status}
        for fidelity, scores in r.scores.items():
            row[f"error_{fidelity}_mg"] = sum(scores) / len(scores)
        rows.append(row)
    columns = list(dict.fromkeys(k for row in rows for k in row))
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_text(RunLayout(out).grid_csv, text.getvalue())
    ranked = sorted((r for r in records if r.score is not None), key=lambda r: r.score)  # type: ignore[arg-type]
    summary = {"run": str(out), "designs": len(records), "episodes": sum(r.episodes_spent for r in records),
               "results": [r.to_dict() for r in records],
               "best": ranked[0].key if ranked else None, "best_error_mg": ranked[0].score if ranked else None}
    atomic_write_json(RunLayout(out).summary("grid"), summary)
    return summary


def grid_records(grid_dir: str | Path) -> list[TrialRecord]:
    """The finished grid records of a grid run folder."""
    return [r for r in Registry(grid_dir) if r.kind == "grid" and r.status == "ok"]
