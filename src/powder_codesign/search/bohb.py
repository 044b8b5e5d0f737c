"""BOHB (paper §IV-C, SPEC §5.2) and similarity BOHB (§5.3) with SMAC3's multi-fidelity facade, ask/tell.

- SMAC proposes (configuration, budget); budgets such as 333.33 are rounded to whole episodes.
- SMAC's intensifier uses one seed; the n learner seeds are trained inside the trial, the cost is their mean.
- The grid's results are told to SMAC as warm-start points at their budget (no retraining), after the
  first ask, so that the intensifier does not queue them again at b_min.
- The search ends when the next trial would exceed the total episode budget (every seed counted, trials
  in flight included).
- Trials run in this process (one worker) or on Dask workers (:mod:`.parallel`); the ask/tell loop, the
  episode budget and the replay are :mod:`.driver`'s.
- Resume: the run's registry (``trials.jsonl``) is the truth, not SMAC's files. Each session opens a new
  SMAC output folder (``smac/session-<n>``, so SMAC never finds a changed scenario and never prompts) and
  replays: SMAC is seeded, so it asks the same trials again given the same answers told at the same
  points, and every trial the registry holds is told from it without training. A trial that was running
  at the kill has no record: it is asked again and resumes its training checkpoint.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

from powder_codesign.errors import InputError
from powder_codesign.morphology import configuration_space
from powder_codesign.search.config import SearchConfig
from powder_codesign.search.driver import MAX_ASKS, Driver
from powder_codesign.search.grid import grid_records, run_grid
from powder_codesign.search.layout import RunLayout
from powder_codesign.search.objective import Objective
from powder_codesign.search.pool import check_pool, open_pool
from powder_codesign.search.registry import Registry, TrialRecord
from powder_codesign.search.run import prepare_run
from powder_codesign.utils.io import atomic_write_json, atomic_write_text
from powder_codesign.utils.lock import run_folder
from powder_codesign.utils.log import Log, stderr_log


def _dummy_target(config: Any, seed: int = 0, budget: float = 0.0) -> float:
    raise RuntimeError("trials run through ask/tell")  # pragma: no cover


def make_smac(config: SearchConfig, out: Path, name: str):
    """SMAC3's MultiFidelityFacade (random forest, EI, Hyperband) for *config* in ``out/smac/<name>``.

    The surrogate learns from successful trials only: SMAC's log-scaled costs turn a crash's infinite cost
    into NaN, which the random forest refuses (a crashed configuration is never promoted all the same)."""
    from smac import MultiFidelityFacade, Scenario
    from smac.main.config_selector import ConfigSelector
    from smac.runhistory.encoder import RunHistoryLogScaledEncoder
    from smac.runhistory.enumerations import StatusType

    scenario = Scenario(configuration_space(seed=config.seed), deterministic=True, n_trials=MAX_ASKS,
                        min_budget=config.b_min, max_budget=config.b_max, seed=config.seed,
                        output_directory=RunLayout(out).smac, name=name)
    initial = (MultiFidelityFacade.get_initial_design(scenario) if config.n_initial is None
               else MultiFidelityFacade.get_initial_design(scenario, n_configs=config.n_initial))
    return MultiFidelityFacade(
        scenario, _dummy_target, overwrite=False, logging_level=40,
        intensifier=MultiFidelityFacade.get_intensifier(scenario, eta=config.eta),
        initial_design=initial,
        runhistory_encoder=RunHistoryLogScaledEncoder(scenario, considered_states=[StatusType.SUCCESS]),
        config_selector=ConfigSelector(scenario, retrain_after=config.retrain_after, min_trials=config.min_trials),
        acquisition_maximizer=_in_stable_order(
            MultiFidelityFacade.get_acquisition_maximizer(scenario, challengers=config.challengers)),
    )


def _in_stable_order(maximizer: Any) -> Any:
    """*maximizer* with a local search whose start points come in the same order in every process.

    SMAC 2.4.1's ``LocalSearch`` removes duplicate start points through a ``set`` of configurations, which
    hash as their ``repr`` string: the order, and with it which random draws each local search gets,
    changed with Python's per-process string-hash salt. A resumed search then proposed other trials than
    the interrupted one at the same point, so the replay left the recorded path."""
    from smac.acquisition.maximizer.local_search import LocalSearch

    class StableLocalSearch(LocalSearch):
        def _get_init_points_from_previous_configs(self, previous_configs, n_points, additional_start_points):
            points = super()._get_init_points_from_previous_configs(previous_configs, n_points,
                                                                    additional_start_points)
            first: dict[Any, int] = {}
            for i, c in enumerate([*previous_configs, *(p[1] for p in additional_start_points or [])]):
                first.setdefault(c, i)
            return sorted(points, key=lambda c: first.get(c, len(first)))

    maximizer._local_search.__class__ = StableLocalSearch
    return maximizer


def _mean(values: list[float] | None) -> float | None:
    return sum(values) / len(values) if values else None


def _new_session(out: Path) -> str:
    folder = RunLayout(out).smac
    n = 1 + sum(1 for p in folder.glob("session-*")) if folder.exists() else 1
    return f"session-{n}"


def _warm_start_records(config: SearchConfig, out: Path, registry: Registry, grid_dir: Path | None,
                        log: Log, scheduler: str | None) -> list[TrialRecord]:
    """The grid's results as ``warmstart`` records of this run (running the grid first if it has none)."""
    if not config.grid_warm_start and grid_dir is None:
        return []
    if grid_dir is None:
        grid_dir = RunLayout(out).grid
        log(f"search: grid warm start from {grid_dir}")
        run_grid(config, grid_dir, resume=True, log=log, scheduler=scheduler)
    elif not (Path(grid_dir) / Registry.FILENAME).exists():
        raise InputError(f"grid: {str(grid_dir)!r} holds no grid run (no {Registry.FILENAME})")
    grid_dir = Path(grid_dir)
    existing = {r.key for r in registry if r.kind == "warmstart"}
    for g in grid_records(grid_dir):
        if g.key in existing:
            continue
        snapshot = str((grid_dir / g.snapshot).resolve()) if g.snapshot else None
        registry.append(TrialRecord(
            index=registry.next_index(), kind="warmstart", key=g.key, design=g.design, budget=g.budget,
            seeds=g.seeds, episodes=[0] * len(g.seeds), total_episodes=g.total_episodes, lineage=None,
            snapshot=snapshot, score=_mean(g.scores.get(config.fidelity)), scores=g.scores,
            per_material=g.per_material))
        existing.add(g.key)
    return [r for r in registry if r.kind == "warmstart"]


def run_search(config: SearchConfig, out: str | Path, resume: bool = False, grid_dir: str | Path | None = None,
               log: Log = stderr_log, best_stl: int = 3, scheduler: str | None = None,
               on_progress: Callable[[int, int], Any] | None = None) -> dict[str, Any]:
    """BOHB (or similarity BOHB with ``config.use_similarity``) in run folder *out*; returns the summary.

    :param grid_dir: a grid run whose results warm-start the optimiser; without it, with
        ``config.grid_warm_start``, the grid runs first in ``<out>/grid`` (resumably).
    :param best_stl: how many of the best designs get an STL file in ``<out>/best``.
    :param scheduler: address of a running Dask scheduler whose workers run the trials (then
        ``config.workers`` must be 1: the cluster's worker threads set the trials in flight).
    :param on_progress: called with (episodes spent by the recorded trials, ``config.total_episodes``) at
        the start and after each trial (e.g. to drive a progress bar).
    """
    check_pool(config.workers, scheduler)
    out = Path(out)
    with run_folder(out, "out"):  # no second job in this folder while this one runs
        return _search(config, out, resume, grid_dir, log, best_stl, scheduler, on_progress)


def _search(config: SearchConfig, out: Path, resume: bool, grid_dir: str | Path | None, log: Log, best_stl: int,
            scheduler: str | None, on_progress: Callable[[int, int], Any] | None) -> dict[str, Any]:
    prepare_run(out, config, "search", resume, extra={"grid": None if grid_dir is None else str(grid_dir)})
    registry = Registry(out)
    warm = _warm_start_records(config, out, registry, None if grid_dir is None else Path(grid_dir), log,
                                scheduler)
    view = Registry(out, records=[r for r in registry if r.kind != "trial"])
    objective = Objective(config, out, view, kind="trial", log=log)
    session = _new_session(out)
    smac = make_smac(config, out, session)
    replayed = sum(1 for r in registry if r.kind == "trial")
    with open_pool(config.workers, scheduler, out, log) as pool:
        log(f"search: {'similarity ' if config.use_similarity else ''}BOHB in {out} ({session}; "
            f"{replayed} finished trials to replay; rungs {list(config.rungs)}; "
            f"{config.total_episodes} episodes in all; {pool.description})")
        def recorded() -> None:
            write_progress(out, registry)
            if on_progress is not None:
                on_progress(sum(r.episodes_spent for r in registry if r.kind == "trial"), config.total_episodes)

        if on_progress is not None:
            on_progress(sum(r.episodes_spent for r in registry if r.kind == "trial"), config.total_episodes)
        driver = Driver(smac, objective, registry, pool, config, warm, log, on_record=recorded)
        stop = driver.run()
    if driver.diverged:
        log(f"search: {driver.diverged} of {driver.replayed} recorded trials were not asked again where they had "
            f"been; they were told to SMAC all the same")
    log(f"search: stopped ({stop})")
    write_progress(out, registry)
    return summarise(out, registry, config, stop, best_stl,
                     extra={"replay": {"told": driver.replayed, "diverged": driver.diverged},
                            "held_back": driver.skipped})


def write_progress(out: Path, registry: Registry) -> Path:
    """``progress.csv``: after each trial, episodes spent and unique configurations explored so far."""
    text = io.StringIO()
    writer = csv.writer(text)
    writer.writerow(["trial", "key", "budget", "episodes", "episodes_spent", "unique_configurations",
                     "error_mg", "best_error_mg", "warm_start"])
    for r, p in registry.progress():
        writer.writerow([r.index, r.key, r.budget, r.episodes_spent, p.episodes_spent, p.unique_configurations,
                         "" if r.score is None else f"{r.score:.6g}",
                         "" if p.best_error_mg is None else f"{p.best_error_mg:.6g}", r.warm_start or ""])
    return atomic_write_text(RunLayout(out).progress, text.getvalue())


def summarise(out: Path, registry: Registry, config: SearchConfig, stop: str, best_stl: int,
              extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Write ``summary.json`` (with *extra* entries) and the best designs' STL files; return the summary."""
    best = registry.best(n=best_stl)
    files = []
    for rank, r in enumerate(best, 1):
        path = RunLayout(out).best_stl(rank, r.key)
        if not path.exists():
            r.tool.to_stl(path)
        files.append({"rank": rank, "key": r.key, "design": r.design, "budget": r.budget, "error_mg": r.score,
                      "per_material": r.per_material.get(config.fidelity, {}), "stl": str(path)})
    trials = [r for r in registry if r.kind == "trial"]
    summary = {
        "run": str(out), "similarity": config.use_similarity, "trials": len(trials),
        "warm_starts": sum(1 for r in trials if r.warm_start), "episodes_spent": registry.episodes_spent(),
        "total_episodes": config.total_episodes, "unique_configurations": registry.unique_configurations(),
        "crashed": sum(1 for r in trials if r.status == "crashed"), "stopped": stop, "best": files,
        **(extra or {}),
    }
    atomic_write_json(RunLayout(out).summary("search"), summary)
    return summary
