"""``powder-codesign grid`` and ``powder-codesign search`` (SPEC §5)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import click

from powder_codesign.cli.common import JSON_OPTION, SEED, comma_names, count, emit, out_option, progress, progress_bar
from powder_codesign.morphology import ToolDesign
from powder_codesign.search.config import PRESET_NAMES, SearchConfig, preset
from powder_codesign.utils import checks


def load_config(preset_name: str | None, config_file: Path | None) -> SearchConfig:
    """The preset, or the file (which may name its own ``preset``), or the paper's settings."""
    if config_file is not None:
        return SearchConfig.load(config_file, base=preset_name)
    return preset(preset_name or "paper")


SETTINGS_OPTION = click.option("--settings", "preset_name", type=click.Choice(PRESET_NAMES), default=None,
                               help="Search settings preset (default: paper; a --config file may name its own).")
SEED_OPTION = click.option("--seed", type=SEED, default=None,
                           help="Seed of the optimiser, the learner (seed … seed + n_seeds − 1) and the evaluations "
                                "(default: the settings', 0).")
CONFIG_OPTION = click.option("--config", "config_file", type=click.Path(exists=True, dir_okay=False, path_type=Path),
                             default=None, help="A YAML or TOML file of search settings (may name a preset).")
RESUME_OPTION = click.option("--resume", is_flag=True, help="Continue the run in --out (finished work is kept).")
WORKERS_OPTION = click.option("--workers", type=count(checks.MAX_WORKERS), default=None,
                              help="Trials in flight on this machine; N > 1 runs them on N Dask worker processes "
                                   "(default: the settings' workers).")
SCHEDULER_OPTION = click.option("--scheduler", default=None, metavar="ADDRESS",
                                help="Run the trials on the workers of this running Dask scheduler, e.g. "
                                     "tcp://host:8786 (they must see --out at the same path).")


def _human_search(r: dict[str, Any]) -> str:
    lines = [f"{r['trials']} trials ({r['warm_starts']} warm-started), {r['unique_configurations']} unique "
             f"configurations, {r['episodes_spent']}/{r['total_episodes']} episodes; stopped: {r['stopped']}"]
    for b in r["best"]:
        lines.append(f"#{b['rank']} {b['key']}  error {b['error_mg']:.3f} mg at {b['budget']} episodes  STL {b['stl']}")
    return "\n".join(lines)


def _search_with_bar(config: SearchConfig, out: Path, **kwargs: Any) -> dict[str, Any]:
    """:func:`~powder_codesign.search.run_search` with progress lines and a bar of the episodes spent."""
    from powder_codesign.search import run_search

    with progress_bar(config.total_episodes, "episode", "search") as bar:
        return run_search(config, out, log=progress, on_progress=lambda spent, _total: bar.update(spent - bar.n),
                          **kwargs)


@click.command("search")
@SETTINGS_OPTION
@CONFIG_OPTION
@click.option("--similarity/--no-similarity", default=None,
              help="Similarity-accelerated BOHB (paper Algorithm 1); default from the settings.")
@click.option("--budget-episodes", type=count(checks.MAX_EPISODES), default=None,
              help="Total training episodes (every seed counted) that end the search.")
@click.option("--grid", "grid_dir", type=click.Path(exists=True, file_okay=False, path_type=Path), default=None,
              help="A grid run whose results warm-start the search (default: run the grid in OUT/grid when the "
                   "settings ask for a grid warm start).")
@click.option("--no-grid", is_flag=True, help="No grid warm start.")
@WORKERS_OPTION
@SCHEDULER_OPTION
@SEED_OPTION
@RESUME_OPTION
@out_option("search", "Run folder.")
@JSON_OPTION
def search_command(preset_name, config_file, similarity, budget_episodes, grid_dir, no_grid, workers, scheduler,
                   seed, resume, out, as_json) -> None:
    """BOHB co-design search (SMAC3, Hyperband, n seeds per trial); progress on stderr."""

    config = load_config(preset_name, config_file)
    changes: dict[str, Any] = {}
    if similarity is not None:
        changes["use_similarity"] = similarity
    if budget_episodes is not None:
        changes["total_episodes"] = budget_episodes
    if workers is not None:
        changes["workers"] = workers
    if seed is not None:
        changes["seed"] = seed
    if no_grid:
        if grid_dir is not None:
            raise click.UsageError("--grid and --no-grid exclude each other")
        changes["grid_warm_start"] = False
    if grid_dir is not None:
        changes["grid_warm_start"] = True
    config = replace(config, **changes)
    summary = _search_with_bar(config, out, resume=resume, grid_dir=grid_dir, scheduler=scheduler)
    emit(summary, as_json, _human_search)


@click.command("grid")
@SETTINGS_OPTION
@CONFIG_OPTION
@click.option("--designs", default=None, metavar="NAMES",
              help="Comma-separated preset names or design keys (default: the 27 grid designs).")
@WORKERS_OPTION
@SCHEDULER_OPTION
@SEED_OPTION
@RESUME_OPTION
@out_option("grid", "Run folder.")
@JSON_OPTION
def grid_command(preset_name, config_file, designs, workers, scheduler, seed, resume, out, as_json) -> None:
    """Grid search: train every grid design with n seeds, evaluate both fidelities."""
    from powder_codesign.search import run_grid

    config = load_config(preset_name, config_file)
    changes = {k: v for k, v in (("workers", workers), ("seed", seed)) if v is not None}
    config = replace(config, **changes)
    names = comma_names(designs, "--designs", "design")
    chosen = None if names is None else [_design(name) for name in names]
    summary = run_grid(config, out, designs=chosen, resume=resume, log=progress, scheduler=scheduler)
    summary.pop("results")
    emit(summary, as_json, lambda r: f"{r['designs']} designs, {r['episodes']} episodes; best {r['best']} "
                                     f"({r['best_error_mg']:.3f} mg); results in {r['run']}/results.csv")


def _design(name: str) -> ToolDesign:
    if name.startswith("d") and "-w" in name:
        return ToolDesign.from_key(name)
    return ToolDesign.preset(name)


def search_demo(out: Path, budget_episodes: int | None = None, seed: int | None = None,
                config: SearchConfig | None = None, compare_episodes: int = 3) -> dict[str, Any]:
    """A short similarity-BOHB search on the ``demo`` preset (or *config*) in *out* (an existing demo run is
    resumed), the best design against the standard tool on the same high-fidelity episodes (E =
    *compare_episodes* per material; 0: no comparison), and the run's report in ``out/report``."""
    import time

    from powder_codesign.analysis import report
    from powder_codesign.search.comparison import compare_with_standard

    config = config or preset("demo")
    if budget_episodes is not None:
        config = replace(config, total_episodes=budget_episodes)
    if seed is not None:
        config = replace(config, seed=seed)
    started = time.monotonic()
    summary = _search_with_bar(config, out, resume=True)
    summary["comparison"] = (compare_with_standard(out, config, episodes_per_material=compare_episodes, log=progress)
                             if compare_episodes else None)
    summary["seconds"] = round(time.monotonic() - started, 1)
    summary["report"] = report(out, log=progress)["html"]
    return summary


def human_demo(r: dict[str, Any]) -> str:
    lines = [f"similarity BOHB (demo preset): {r['trials']} trials, {r['warm_starts']} warm-started, "
             f"{r['unique_configurations']} unique designs, {r['episodes_spent']} episodes, {r['seconds']} s"]
    if r["best"]:
        b = r["best"][0]
        lines.append(f"best design {b['key']}: error {b['error_mg']:.3f} mg after {b['budget']} episodes (search)")
        lines.append(f"STL: {b['stl']}")
    c = r.get("comparison")
    if c:
        e = c["settings"]["episodes_per_material"]
        from powder_codesign.search.comparison import format_p

        test = c.get("test") or {}
        lines.append(f"on the same {c['settings']['fidelity']}-fidelity episodes ({e} per powder): best "
                     f"{c['best']['error_mg']:.3f} mg, standard tool {c['standard']['error_mg']:.3f} mg "
                     f"({-100 * c['improvement']:+.0f} %; paired t-test over {test.get('n')} episodes: "
                     f"p = {format_p(test.get('p_value'))})")
    lines.append(f"report: {r['report']}")
    return "\n".join(lines)
