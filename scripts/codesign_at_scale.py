"""Issue 30's experiment: the scaled preset's similarity and plain BOHB side by side, the final protocol on the
best search, and results/codesign/ from them. Resumable: the same command continues where it stopped.

    .venv/bin/python scripts/codesign_at_scale.py [--runs runs/codesign] [--out results/codesign] \\
        [--seeds 0] [--variants similarity,plain] [--workers 2] [--export-only]

First the grid warm start, ``powder-codesign grid --settings scaled`` in ``RUNS/grid`` (27 designs × 30
episodes, one seed, low fidelity): every search is given it (``--grid``), so all of them start from the same
warm start and it is paid once. Then, for each optimiser seed and variant, ``powder-codesign search
--settings scaled --seed S --similarity`` (or ``--no-similarity``) in ``RUNS/<variant>-s<S>``, one after
the other. Each step runs on ``--workers`` local workers and is resumed when its folder exists. Last,
``powder-codesign final`` on the finished search with the lowest best error at its top budget (top 3
designs, 2 more seeds, E = 10 per powder in high fidelity).

OUT (``--export-only`` writes only this, from whatever the runs hold, finished or not):
``OUT/grid/`` and ``OUT/<variant>-s<S>/`` each run's records and results without checkpoints (run.json,
trials.jsonl, progress.csv, summary.json, final.json, the grid's table, the best designs' STL, the final
protocol's chosen STL and ONNX policy) and its report (``report/``, partial while the run is); OUT/searches.json
and searches.md (per search: finished or not, trials, unique configurations, warm starts, episodes, best
design); OUT/exploration.png (unique configurations against episodes, every search).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

from powder_codesign.analysis.figures import unique_configurations
from powder_codesign.search.registry import Registry
from powder_codesign.utils.io import atomic_write_bytes, atomic_write_json, atomic_write_text

VARIANTS = {"similarity": "--similarity", "plain": "--no-similarity"}
#: the small files of a run folder that results/ keeps (paths relative to it; no checkpoints, no SMAC state)
KEPT = ("run.json", "trials.jsonl", "progress.csv", "summary.json", "final.json", "comparison.json",
        "results.csv", "results.json")
KEPT_GLOBS = ("best/*.stl", "final/chosen/*")


def cli(*args: str) -> None:
    """Run ``powder-codesign`` (this interpreter's) with *args*; its progress goes to this stderr."""
    command = [sys.executable, "-m", "powder_codesign.cli.main", *args]
    print("+ powder-codesign " + " ".join(args), file=sys.stderr, flush=True)
    subprocess.run(command, check=True)


def resumed(folder: Path, *args: str) -> None:
    """``powder-codesign *args* --out folder``, with ``--resume`` once the folder holds a run."""
    cli(*args, "--out", str(folder), *(["--resume"] if (folder / "run.json").exists() else []))


def search(folder: Path, variant: str, seed: int, grid: Path, workers: int) -> None:
    """The scaled preset's search of *variant* with optimiser *seed* in *folder*, warm-started from *grid*."""
    resumed(folder, "search", "--settings", "scaled", "--seed", str(seed), VARIANTS[variant], "--grid", str(grid),
            "--workers", str(workers))


def summary_row(folder: Path) -> dict[str, Any]:
    """What a search folder holds: finished (its summary written) or not, and its trials so far."""
    summary_file = folder / "summary.json"
    registry = Registry(folder, repair=False)
    trials = [r for r in registry if r.kind == "trial"]
    best = registry.best(n=1)
    return {"search": folder.name, "finished": summary_file.exists(), "trials": len(trials),
            "unique_configurations": registry.unique_configurations(), "episodes_spent": registry.episodes_spent(),
            "warm_starts": sum(1 for r in trials if r.warm_start is not None),
            "best_key": best[0].key if best else None, "best_budget": best[0].budget if best else None,
            "best_error_mg": best[0].score if best else None}


def best_finished(folders: list[Path]) -> Path | None:
    """The finished search whose best design (at its top budget) has the lowest error."""
    rows = [(summary_row(f), f) for f in folders if (f / "summary.json").exists()]
    rows = [(r, f) for r, f in rows if r["best_error_mg"] is not None]
    return min(rows, key=lambda rf: (-rf[0]["best_budget"], rf[0]["best_error_mg"]))[1] if rows else None


def keep(folder: Path, target: Path) -> None:
    """Copy the small files of run *folder* (:data:`KEPT`, :data:`KEPT_GLOBS`) into *target*, and write its
    report there."""
    for path in [folder / name for name in KEPT] + [p for pattern in KEPT_GLOBS for p in folder.glob(pattern)]:
        if path.exists():
            (target / path.relative_to(folder)).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target / path.relative_to(folder))


def export(grid: Path, folders: list[Path], out: Path) -> list[dict[str, Any]]:
    """Copy the grid's and each search's small files into OUT/<name>/ with its report, and the table of
    searches."""
    keep(grid, out / grid.name)
    cli("report", "--run", str(grid), "--out", str(out / grid.name / "report"), "--no-animation")
    for folder in folders:
        keep(folder, out / folder.name)
        others = [a for other in folders if other != folder for a in ("--compare", str(other))]
        cli("report", "--run", str(folder), "--out", str(out / folder.name / "report"), "--no-animation", *others)
    rows = [summary_row(folder) for folder in folders]
    atomic_write_json(out / "searches.json", rows)
    atomic_write_text(out / "searches.md", markdown(rows))
    if folders:  # no search has started yet: nothing to draw
        curves = [(f.name, [p for _, p in Registry(f, repair=False).progress()]) for f in folders]
        atomic_write_bytes(out / "exploration.png", unique_configurations(curves))
    return rows


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["| search | state | trials | unique configurations | warm starts | episodes | best (budget) "
             "| best error (mg, low fidelity) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        best = "—" if r["best_key"] is None else f"{r['best_key']} ({r['best_budget']})"
        error = "—" if r["best_error_mg"] is None else f"{r['best_error_mg']:.3f}"
        state = "finished" if r["finished"] else "in progress"
        lines.append(f"| {r['search']} | {state} | {r['trials']} | {r['unique_configurations']} | {r['warm_starts']} "
                     f"| {r['episodes_spent']} | {best} | {error} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="runs/codesign", help="root of the search run folders")
    parser.add_argument("--out", default="results/codesign")
    parser.add_argument("--seeds", default="0", help="optimiser seeds, comma-separated")
    parser.add_argument("--variants", default="similarity,plain", help=f"of {', '.join(VARIANTS)}, in this order")
    parser.add_argument("--workers", type=int, default=2, help="trials in flight in each search")
    parser.add_argument("--export-only", action="store_true", help="only write OUT from the runs as they are")
    args = parser.parse_args()
    variants = args.variants.split(",")
    for v in variants:
        if v not in VARIANTS:
            parser.error(f"--variants: {v!r} is not one of {', '.join(VARIANTS)}")
    seeds = [int(s) for s in args.seeds.split(",")]
    runs, out = Path(args.runs), Path(args.out)
    grid = runs / "grid"
    searches = [(v, s, runs / f"{v}-s{s}") for s in seeds for v in variants]
    folders = [folder for _, _, folder in searches]
    if not args.export_only:
        resumed(grid, "grid", "--settings", "scaled", "--workers", str(args.workers))
        crashed = [r["key"] for r in json.loads((grid / "results.json").read_text())["results"] if r["status"] != "ok"]
        if crashed:  # every search would start from a grid with a hole; the grid runs them again when resumed
            sys.exit(f"the grid's {', '.join(crashed)} crashed (see {grid}/trials.jsonl); run this command again")
        for variant, seed, folder in searches:
            search(folder, variant, seed, grid, args.workers)
        chosen = best_finished(folders)
        if chosen is not None:
            cli("final", "--run", str(chosen), "--no-report")
    rows = export(grid, [f for f in folders if (f / "run.json").exists()], out)
    print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
