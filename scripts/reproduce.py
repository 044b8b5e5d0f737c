"""The paper's experiments at a scale this machine can run (issue 17), one subcommand each, resumable.

    .venv/bin/python scripts/reproduce.py grid [--out results/reproduction/grid] [--runs runs/reproduction/grid] \\
        [--episodes 5] [--seeds 2] [--episodes-per-material 2] [--workers 2] [--seed 0]

``grid`` — the paper's grid (§IV-B, SPEC §5.1): the 27 designs, each fine-tuned ``--episodes`` low-fidelity
episodes from the demo's base policy (DroQ trained on the standard tool, with its replay buffer) with
``--seeds`` seeds, evaluated in both fidelities (E episodes per in-distribution powder), ``--workers``
designs at a time. The grid run (``--runs``: the search package's run folder, resumed when it exists) gets
its report (OUT/report: heat maps, anchor rankings, the fidelity gap), and OUT/findings.json and
findings.md put each of the paper's grid findings beside ours (:mod:`powder_codesign.analysis.grid_findings`);
OUT/results.csv is the run's table.

    .venv/bin/python scripts/reproduce.py table1 [--out results/reproduction/table1-policies] \\
        [--runs runs/reproduction/table1] [--episodes 20] [--episodes-per-material 3] [--workers 2] \\
        [--base droq-standard] [--seed 0]

``table1`` — the twin against the real bench with trained policies (paper Table I). The standard tool and
Config 1–9, the designs the paper weighed on its bench, each start from the shipped base policy (its
networks and replay buffer, as a search's cold trials do) and train ``--episodes`` low-fidelity episodes
(DroQ, the base's settings); then ``powder-codesign validate --controller policies`` runs those policies in
high fidelity, E episodes per powder of the table, and compares with the bench (Spearman, Kendall, the gap).
The trainings (in ``--runs``, checkpoints and replay buffers: not for committing) resume from their
checkpoints when the command is run again; the validation runs again.
``OUT/experiment.json`` records the command, the budget and the time taken (``training_seconds``: per
design, of this invocation; a resumed design counts only the episodes it trained then); the validation's files
(``validation.json``, ``.csv``, ``.md``, ``.png``) are written to OUT as the CLI writes them.

The paper trained 3000 episodes × 3 seeds per design; ``--episodes 20`` from a base trained on the standard
tool is a fine-tuning, and the output says so. The other experiments of issue 17 (the grid, plain against
similarity BOHB, the best design against the standard tool) are not scripted yet: docs/reproduction.md.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from multiprocessing import get_context
from pathlib import Path

from powder_codesign.analysis.bench import BenchTable
from powder_codesign.analysis.build import report
from powder_codesign.analysis.grid_findings import grid_findings
from powder_codesign.morphology import ToolDesign
from powder_codesign.morphology.presets import grid_designs
from powder_codesign.search import preset, run_grid
from powder_codesign.search.base_policy import source_folder
from powder_codesign.search.grid import grid_records
from powder_codesign.search.layout import RunLayout
from powder_codesign.sim.config import FIDELITY_NAMES
from powder_codesign.train import TrainingRun
from powder_codesign.utils.io import atomic_write_json, atomic_write_text


def base_run(base: str) -> TrainingRun:
    """The base policy's run of the standard tool (seed 0)."""
    return TrainingRun.from_folder(source_folder(base) / ToolDesign().key / "seed-0", f"--base {base}")


def fine_tune(key: str, root: str, base: str, episodes: int, seed: int) -> tuple[str, float, int]:
    """Train design *key* for *episodes* episodes from the base policy (or resume to that); returns the key,
    the seconds it took and the run's episodes."""
    started = time.monotonic()
    donor = base_run(base)
    run = TrainingRun(root, ToolDesign.from_key(key), seed=seed, settings=donor.settings)
    state = run.train(episodes, warm_start=donor, progress=False, warm_start_buffer=True)
    return key, time.monotonic() - started, int(state["episodes"])


def table1(args: argparse.Namespace) -> None:
    out, runs = Path(args.out), Path(args.runs)
    table = BenchTable.shipped()
    started = time.monotonic()
    print(f"table1: {len(table.designs)} designs × {args.episodes} fine-tuning episodes from {args.base} "
          f"({args.workers} at a time), then validate in high fidelity, E = {args.episodes_per_material}",
          file=sys.stderr, flush=True)
    seconds: dict[str, float] = {}
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=get_context("spawn")) as pool:
        jobs = [pool.submit(fine_tune, key, str(runs), args.base, args.episodes, args.seed) for key in table.designs]
        for done, job in enumerate(as_completed(jobs), 1):
            key, took, episodes = job.result()
            seconds[key] = round(took, 1)
            print(f"[{done}/{len(jobs)}] {table.designs[key]} ({key}): {episodes} episodes, {took:.0f} s",
                  file=sys.stderr, flush=True)
    trained = time.monotonic() - started
    command = [sys.executable, "-m", "powder_codesign.cli.main", "validate", "--controller", "policies",
               "--runs", str(runs), "--episodes-per-material", str(args.episodes_per_material),
               "--seed", str(args.seed), "--out", str(out)]
    subprocess.run(command, check=True)
    atomic_write_json(out / "experiment.json", {
        "experiment": "table1",
        "command": " ".join(["scripts/reproduce.py", *sys.argv[1:]]),
        "budget": f"{args.episodes} low-fidelity episodes per design from the base policy {args.base!r} "
                  f"(a fine-tuning; the paper trained 3000 episodes × 3 seeds), then E = "
                  f"{args.episodes_per_material} high-fidelity episodes per powder",
        "runs": str(runs), "base": args.base, "episodes": args.episodes,
        "episodes_per_material": args.episodes_per_material, "seed": args.seed, "training_seconds": seconds,
        "training_wall_s": round(trained, 1), "wall_s": round(time.monotonic() - started, 1)})


def grid(args: argparse.Namespace) -> None:
    out, runs = Path(args.out), Path(args.runs)
    config = replace(preset("demo"), grid_budget=args.episodes, grid_seeds=args.seeds, grid_fidelities=FIDELITY_NAMES,
                     eval_episodes=args.episodes_per_material, workers=args.workers, seed=args.seed)
    started = time.monotonic()
    names = None if args.designs is None else args.designs.split(",")
    designs = grid_designs() if names is None else [ToolDesign.preset(n.strip()) for n in names]
    print(f"grid: {len(designs)} designs × {args.seeds} seeds × {args.episodes} fine-tuning episodes from "
          f"{config.base_policy}, evaluated in both fidelities (E = {args.episodes_per_material}), "
          f"{args.workers} at a time, in {runs}", file=sys.stderr, flush=True)
    summary = run_grid(config, runs, designs=designs, resume=RunLayout(runs).run_file.exists())
    report(runs, out=out / "report", animation=False)
    findings = grid_findings(grid_records(runs))
    budget = (f"{args.episodes} low-fidelity episodes per seed from the base policy {config.base_policy!r} "
              f"(a fine-tuning; the paper trained 3000 episodes × 3 seeds from scratch), {args.seeds} seeds, "
              f"E = {args.episodes_per_material} episodes per powder and fidelity")
    atomic_write_json(out / "findings.json", findings.to_dict())
    atomic_write_text(out / "findings.md", f"Budget: {budget}.\n\n{findings.markdown()}")
    atomic_write_text(out / "results.csv", RunLayout(runs).grid_csv.read_text(encoding="utf-8"))
    atomic_write_json(out / "experiment.json", {
        "experiment": "grid", "command": " ".join(["scripts/reproduce.py", *sys.argv[1:]]), "budget": budget,
        "runs": str(runs), "episodes": args.episodes, "seeds": args.seeds,
        "episodes_per_material": args.episodes_per_material, "seed": args.seed, "designs": summary["designs"],
        "episodes_trained": summary["episodes"], "wall_s": round(time.monotonic() - started, 1)})
    print(findings.markdown(), end="")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="experiment", required=True)
    t1 = sub.add_parser("table1", help="the twin against the bench's Table I with fine-tuned policies")
    t1.add_argument("--out", default="results/reproduction/table1-policies")
    t1.add_argument("--runs", default="runs/reproduction/table1", help="root of the training runs")
    t1.add_argument("--episodes", type=int, default=20, help="fine-tuning episodes per design")
    t1.add_argument("--episodes-per-material", type=int, default=3)
    t1.add_argument("--workers", type=int, default=2, help="designs trained at a time (one process each)")
    t1.add_argument("--base", default="droq-standard", help="a shipped base policy or a folder of runs")
    t1.add_argument("--seed", type=int, default=0, help="seed of the trainings and of the validation episodes")
    g = sub.add_parser("grid", help="the 27 grid designs in both fidelities: heat maps, rankings, findings")
    g.add_argument("--out", default="results/reproduction/grid")
    g.add_argument("--runs", default="runs/reproduction/grid", help="the grid's run folder")
    g.add_argument("--episodes", type=int, default=5, help="fine-tuning episodes per design and seed")
    g.add_argument("--seeds", type=int, default=2, help="learner seeds per design")
    g.add_argument("--episodes-per-material", type=int, default=2)
    g.add_argument("--workers", type=int, default=2, help="designs trained at a time (one process each)")
    g.add_argument("--seed", type=int, default=0, help="the first learner seed and the evaluation seed")
    g.add_argument("--designs", default=None, help="comma-separated preset names (default: the 27 grid designs)")
    args = parser.parse_args()
    for name in ("episodes", "episodes_per_material", "workers", "seeds"):
        if getattr(args, name, 1) < 1:
            parser.error(f"--{name.replace('_', '-')} must be ≥ 1, not {getattr(args, name)}")
    {"table1": table1, "grid": grid}[args.experiment](args)


if __name__ == "__main__":
    main()
