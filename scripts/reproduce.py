"""The paper's experiments at a scale this machine can run (issue 17), one subcommand each, resumable.

    .venv/bin/python scripts/reproduce.py grid [--out results/reproduction/grid] [--runs runs/reproduction/grid] \\
        [--episodes 5] [--seeds 2] [--episodes-per-material 1] [--workers 2] [--seed 0]

``grid`` — the paper's grid (§IV-B, SPEC §5.1): the 27 designs, each fine-tuned ``--episodes`` low-fidelity
episodes from the demo's base policy (DroQ trained on the standard tool, with its replay buffer) with
``--seeds`` seeds, evaluated in both fidelities (E episodes per in-distribution powder), ``--workers``
designs at a time. The grid run (``--runs``: the search package's run folder, resumed when it exists) gets
its report (OUT/report: heat maps, anchor rankings, the fidelity gap), and OUT/findings.json and
findings.md put each of the paper's grid findings beside ours (:mod:`powder_codesign.analysis.grid_findings`);
OUT/results.csv is the run's table.

    .venv/bin/python scripts/reproduce.py table1 [--out results/reproduction/table1-policies] \\
        [--runs runs/reproduction/table1] [--episodes 20] [--episodes-per-material 3] [--workers 2] \\
        [--base droq-g09-standard] [--seeds 0,1] [--seed 0] [--materials sand,sugar,salt,semolina] \\
        [--table configs/bench/paper_bohb_designs.csv]

``table1`` — the twin against the real bench with trained policies (paper Table I). The standard tool and
Config 1–9, the designs the paper weighed on its bench, each start from the shipped base policy (its
networks and replay buffer, as a search's cold trials do) and train ``--episodes`` low-fidelity episodes
per learner seed of ``--seeds`` (DroQ, the base's settings); then ``powder-codesign validate --controller
policies`` runs every seed's policy in high fidelity, E episodes per powder of the table (or of
``--materials``), and compares each design's mean over its seeds with the bench (Spearman, Kendall, the gap).
``--table`` takes another bench CSV instead of Table I (``powder-codesign validate --table``'s format), e.g. the
paper's searched designs in ``configs/bench/paper_bohb_designs.csv``.
The trainings (in ``--runs``, checkpoints and replay buffers: not for committing) resume from their
checkpoints when the command is run again; the validation runs again.
``OUT/experiment.json`` records the command, the budget and the time taken (``training_seconds``: per
design, of this invocation; a resumed design counts only the episodes it trained then); the validation's files
(``validation.json``, ``.csv``, ``.md``, ``.png``) are written to OUT as the CLI writes them.

The paper trained 3000 episodes × 3 seeds per design; ``--episodes 20`` from a base trained on the standard
tool is a fine-tuning, and the output says so.

    .venv/bin/python scripts/reproduce.py best [--design config-2] [--out results/reproduction/best] \\
        [--runs runs/reproduction/best] [--learner configs/learners/droq.yaml] [--episodes 330] [--seeds 0,1,2] \\
        [--episodes-per-material 3] [--workers 2] [--seed 0]

``best`` — a co-designed tool against the standard tool (paper §IV-D): both are trained ``--episodes``
low-fidelity episodes per seed with the learner (runs in ``--runs``, ``<root>/<design key>/seed-<n>`` as
``learning_run.py`` writes them: finished runs are used as they are, unfinished ones resumed), then
evaluated in high fidelity on the seven powders of Table I (in- and out-of-distribution) on the same
episodes. OUT/best.json, best.md (per powder: the twin's errors and change, the bench's beside them, and the
paper's −45 %) and best.png.

    .venv/bin/python scripts/reproduce.py similarity [--out results/reproduction/similarity] \\
        [--runs runs/reproduction/similarity] [--seeds 0,1,2] [--budget-episodes 90] [--eval-episodes 1] [--workers 2]

``similarity`` — plain against similarity BOHB (paper §IV-C, SPEC §5.3) at equal episode budgets: one search
per (variant, optimiser seed) on the demo preset with rungs 3, 9 and 27 episodes (a warm start at φ = 0.33
trains 1, 3 or 9), each in its own run folder ``RUNS/<variant>-seed<k>`` (resumed if it exists), one
process each and ``--workers`` at a time (each search is the reproducible one-worker search).
OUT/comparison.json and comparison.md (unique configurations, trials, warm starts and their hit rate,
episodes, best error per search and their means, the paper's 106 against 136), OUT/exploration.png
(unique configurations against episodes spent) and OUT/report (the first similarity search's report, the
other searches' exploration curves beside it).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import replace
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from powder_codesign.analysis.bench import BenchTable
from powder_codesign.analysis.build import report
from powder_codesign.analysis.grid_findings import grid_findings
from powder_codesign.morphology import ToolDesign
from powder_codesign.morphology.presets import grid_designs
from powder_codesign.search import preset, run_grid
from powder_codesign.search.base_policy import source_folder
from powder_codesign.search.grid import grid_records
from powder_codesign.search.layout import RunLayout
from powder_codesign.search.registry import Registry
from powder_codesign.sim.config import FIDELITY_NAMES
from powder_codesign.train import TrainingRun
from powder_codesign.utils.io import atomic_write_bytes, atomic_write_json, atomic_write_text


def base_run(base: str) -> TrainingRun:
    """The base policy's run of the standard tool (seed 0)."""
    return TrainingRun.from_folder(source_folder(base) / ToolDesign().key / "seed-0", f"--base {base}")


def seed_list(text: str) -> list[int]:
    """The learner or optimiser seeds of a comma-separated ``--seeds``."""
    return [int(s) for s in text.split(",")]


def fine_tune(key: str, root: str, base: str, episodes: int, seed: int, shake_time: float | None = None
              ) -> tuple[str, int, float, int]:
    """Train design *key* with learner *seed* for *episodes* episodes from the base policy (or resume to
    that), on the default task or with the twin's shake out and back in *shake_time* each; returns the key,
    the seed, the seconds it took and the run's episodes."""
    from powder_codesign.env.task import TaskConfig

    started = time.monotonic()
    donor = base_run(base)
    task = TaskConfig() if shake_time is None else TaskConfig(shake_time_s=shake_time)
    run = TrainingRun(root, ToolDesign.from_key(key), seed=seed, settings=donor.settings, task=task)
    state = run.train(episodes, warm_start=donor, progress=False, warm_start_buffer=True)
    return key, seed, time.monotonic() - started, int(state["episodes"])


def table1(args: argparse.Namespace) -> None:
    out, runs = Path(args.out), Path(args.runs)
    table = BenchTable.shipped() if args.table is None else BenchTable.read(args.table)
    seeds = seed_list(args.seeds)
    started = time.monotonic()
    print(f"table1: {len(table.designs)} designs × {len(seeds)} seeds × {args.episodes} "
          f"fine-tuning episodes from {args.base} ({args.workers} at a time), then validate in high fidelity, "
          f"E = {args.episodes_per_material}",
          file=sys.stderr, flush=True)
    seconds: dict[str, float] = {}
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=get_context("spawn")) as pool:
        jobs = [pool.submit(fine_tune, key, str(runs), args.base, args.episodes, seed, args.shake_time)
                for seed in seeds for key in table.designs]
        for done, job in enumerate(as_completed(jobs), 1):
            key, seed, took, episodes = job.result()
            seconds[f"{key}/seed-{seed}"] = round(took, 1)
            print(f"[{done}/{len(jobs)}] {table.designs[key]} ({key}) seed {seed}: {episodes} episodes, "
                  f"{took:.0f} s", file=sys.stderr, flush=True)
    trained = time.monotonic() - started
    command = [sys.executable, "-m", "powder_codesign.cli.main", "validate", "--controller", "policies",
               "--runs", str(runs), "--episodes-per-material", str(args.episodes_per_material),
               "--seed", str(args.seed), "--out", str(out)]
    if args.table is not None:
        command += ["--table", args.table]
    if args.materials:
        command += ["--materials", args.materials]
    if args.shake_time is not None:
        command += ["--shake-time", str(args.shake_time)]
    subprocess.run(command, check=True)
    atomic_write_json(out / "experiment.json", {
        "experiment": "table1",
        "command": " ".join(["scripts/reproduce.py", *sys.argv[1:]]),
        "budget": f"{args.episodes} low-fidelity episodes per design from the base policy {args.base!r} "
                  f"(a fine-tuning; the paper trained 3000 episodes × 3 seeds), {len(seeds)} learner seeds, "
                  f"then E = {args.episodes_per_material} high-fidelity episodes per powder and seed",
        "table": args.table or "the paper's Table I (shipped)",
        "runs": str(runs), "base": args.base, "episodes": args.episodes, "seeds": seeds,
        "materials": args.materials or "all of the table's", "shake_time_s": args.shake_time,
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


# ------------------------------------------------------------------------------ plain against similarity BOHB
VARIANTS = {"bohb": False, "similarity-bohb": True}


def one_search(runs: str, variant: str, seed: int, budget: int, eval_episodes: int) -> dict[str, Any]:
    """One search of *variant* with optimiser *seed* on the reduced preset (resumed if its folder exists)."""
    from powder_codesign.search import run_search
    from powder_codesign.search.trial import limit_threads
    from powder_codesign.utils.log import quiet

    limit_threads()
    config = replace(preset("demo"), b_min=3, b_max=27, total_episodes=budget, seed=seed, workers=1,
                     use_similarity=VARIANTS[variant], eval_episodes=eval_episodes)
    folder = Path(runs) / f"{variant}-seed{seed}"
    started = time.monotonic()
    summary = run_search(config, folder, resume=RunLayout(folder).run_file.exists(), log=quiet, best_stl=1)
    return {"variant": variant, "seed": seed, "folder": str(folder),
            "unique_configurations": summary["unique_configurations"], "trials": summary["trials"],
            "warm_starts": summary["warm_starts"], "hit_rate": summary["warm_starts"] / max(1, summary["trials"]),
            "episodes_spent": summary["episodes_spent"],
            "best_error_mg": summary["best"][0]["error_mg"] if summary["best"] else None,
            "best_key": summary["best"][0]["key"] if summary["best"] else None,
            "seconds": round(time.monotonic() - started, 1)}


def similarity(args: argparse.Namespace) -> None:
    from powder_codesign.analysis.figures import unique_configurations

    out, runs = Path(args.out), Path(args.runs)
    seeds = seed_list(args.seeds)
    started = time.monotonic()
    print(f"similarity: plain against similarity BOHB, optimiser seeds {seeds}, {args.budget_episodes} episodes "
          f"per search (rungs 3/9/27 from the base policy), {args.workers} searches at a time, in {runs}",
          file=sys.stderr, flush=True)
    rows = []
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=get_context("spawn")) as pool:
        jobs = [pool.submit(one_search, str(runs), variant, seed, args.budget_episodes, args.eval_episodes)
                for seed in seeds for variant in VARIANTS]
        for done, job in enumerate(as_completed(jobs), 1):
            rows.append(job.result())
            r = rows[-1]
            print(f"[{done}/{len(jobs)}] {r['variant']} seed {r['seed']}: {r['unique_configurations']} unique "
                  f"configurations, {r['warm_starts']} warm starts, best {r['best_error_mg']} mg, {r['seconds']:.0f} s",
                  file=sys.stderr, flush=True)
    rows.sort(key=lambda r: (r["seed"], r["variant"]))
    means = {v: {k: statistics.fmean(r[k] for r in rows if r["variant"] == v and r[k] is not None)
                 for k in ("unique_configurations", "warm_starts", "hit_rate", "best_error_mg")} for v in VARIANTS}
    result = {"experiment": "similarity", "command": " ".join(["scripts/reproduce.py", *sys.argv[1:]]),
              "budget": f"{args.budget_episodes} training episodes per search (rungs 3, 9, 27 episodes, the demo's "
                        f"base policy and learner; the paper: 200,000 episodes, rungs 330–3000), E = "
                        f"{args.eval_episodes} low-fidelity episodes per powder", "seeds": seeds, "runs": rows,
              "means": means, "paper": {"bohb": 106, "similarity-bohb": 136},
              "wall_s": round(time.monotonic() - started, 1)}
    atomic_write_json(out / "comparison.json", result)
    curves = [(f"{r['variant']} seed {r['seed']}", [p for _, p in Registry(r["folder"]).progress()]) for r in rows]
    atomic_write_bytes(out / "exploration.png", unique_configurations(curves))
    atomic_write_text(out / "comparison.md", _similarity_markdown(result))
    first = next(r for r in rows if r["variant"] == "similarity-bohb")
    report(first["folder"], out=out / "report", compare=[r["folder"] for r in rows if r is not first], animation=False)
    print(_similarity_markdown(result), end="")


def _similarity_markdown(result: dict[str, Any]) -> str:
    lines = [f"Budget: {result['budget']}.", "",
             "| variant | seed | unique configurations | trials | warm starts (hit rate) | episodes | best (mg) |",
             "|---|---|---|---|---|---|---|"]
    for r in result["runs"]:
        best = "—" if r["best_error_mg"] is None else f"{r['best_error_mg']:.3f}"
        lines.append(f"| {r['variant']} | {r['seed']} | {r['unique_configurations']} | {r['trials']} | "
                     f"{r['warm_starts']} ({r['hit_rate']:.0%}) | {r['episodes_spent']} | {best} |")
    for variant, m in result["means"].items():
        lines.append(f"| **{variant}** | mean | {m['unique_configurations']:.1f} | | {m['warm_starts']:.1f} "
                     f"({m['hit_rate']:.0%}) | | {m['best_error_mg']:.3f} |")
    plain, sim = (result["means"][v]["unique_configurations"] for v in VARIANTS)
    lines += ["", f"Unique configurations: similarity BOHB {sim / plain - 1:+.0%} against plain BOHB (the paper: "
              f"136 against 106, +28 %, within 200,000 episodes)."]
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------ best against standard
#: The paper's real-bench means (Table I, §IV-D): over the in-distribution powders and over all seven.
PAPER_BENCH_MG = {"in-distribution": {"standard": 1.93, "config-2": 1.17, "config-b": 0.81},
                  "all seven": {"standard": 4.09, "config-b": 2.23}}
#: The powders a mean is taken over, by the name of the group (rows of the result as ``best`` builds them).
POWDER_GROUPS = {"in-distribution": lambda row: row["in_distribution"], "all seven": lambda row: True}


def train_and_evaluate(root: str, key: str, seed: int, learner: str, episodes: int, episodes_per_material: int,
                       eval_seed: int) -> tuple[str, int, dict[str, list[float]], float]:
    """Train (or resume) *key*'s run of *seed* in low fidelity to *episodes*, then evaluate it in high fidelity
    on the seven powders of Table I (the same episodes for every design and seed)."""
    from powder_codesign.env.task import IN_DISTRIBUTION, OUT_OF_DISTRIBUTION, TaskConfig
    from powder_codesign.search.trial import limit_threads
    from powder_codesign.train import LearnerSettings, evaluate

    limit_threads()
    started = time.monotonic()
    run = TrainingRun(root, ToolDesign.from_key(key), seed, settings=LearnerSettings.load(learner))
    run.train(episodes, progress=False)
    task = TaskConfig(materials=(*IN_DISTRIBUTION, *OUT_OF_DISTRIBUTION))
    result = evaluate(run.controller(), run.design, "high", episodes_per_material=episodes_per_material, task=task,
                      seed=eval_seed)
    return key, seed, {m: [float(e) for e in v] for m, v in result.errors.items()}, time.monotonic() - started


def best(args: argparse.Namespace) -> None:
    from powder_codesign.env.task import IN_DISTRIBUTION

    out, runs = Path(args.out), Path(args.runs)
    designs = {"standard": ToolDesign().key, args.design: ToolDesign.preset(args.design).key}
    seeds = seed_list(args.seeds)
    started = time.monotonic()
    print(f"best: {args.design} against the standard tool, {len(seeds)} seeds × {args.episodes} low-fidelity "
          f"episodes ({args.learner}; trained runs in {runs} are resumed), then E = {args.episodes_per_material} "
          f"high-fidelity episodes per powder", file=sys.stderr, flush=True)
    errors: dict[str, dict[str, list[list[float]]]] = {name: {} for name in designs}
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=get_context("spawn")) as pool:
        jobs = {pool.submit(train_and_evaluate, str(runs), key, seed, args.learner, args.episodes,
                            args.episodes_per_material, args.seed): name
                for name, key in designs.items() for seed in seeds}
        for done, job in enumerate(as_completed(jobs), 1):
            key, seed, per_material, took = job.result()
            for material, values in per_material.items():
                errors[jobs[job]].setdefault(material, []).append(values)
            mean = statistics.fmean(e for values in per_material.values() for e in values)
            print(f"[{done}/{len(jobs)}] {jobs[job]} seed {seed}: mean error {mean:.2f} mg ({took:.0f} s)",
                  file=sys.stderr, flush=True)
    bench = BenchTable.shipped()
    materials = list(errors["standard"])
    rows = []
    for material in materials:
        row: dict[str, Any] = {"material": material, "in_distribution": material in IN_DISTRIBUTION}
        for name, key in designs.items():
            row[f"{name}_mg"] = statistics.fmean(e for values in errors[name][material] for e in values)
            row[f"{name}_seed_means_mg"] = [statistics.fmean(v) for v in errors[name][material]]
            row[f"{name}_bench_mg"] = _bench(bench, key, material)
        rows.append(row)
    summary = {group: _change(rows, designs, keep) for group, keep in POWDER_GROUPS.items()}
    result = {"experiment": "best", "command": " ".join(["scripts/reproduce.py", *sys.argv[1:]]),
              "budget": f"{args.episodes} low-fidelity episodes × {len(seeds)} seeds per design ({args.learner}), "
                        f"E = {args.episodes_per_material} high-fidelity episodes per powder",
              "design": args.design, "keys": designs, "seeds": seeds, "evaluation_seed": args.seed,
              "rows": rows, "summary": summary, "paper_bench_mg": PAPER_BENCH_MG,
              "wall_s": round(time.monotonic() - started, 1)}
    atomic_write_json(out / "best.json", result)
    atomic_write_text(out / "best.md", _best_markdown(result))
    atomic_write_bytes(out / "best.png", _best_figure(result))
    print(_best_markdown(result), end="")


def _bench(bench: BenchTable, key: str, material: str) -> float | None:
    try:
        return bench.measurement(key, material).error_mg
    except StopIteration:
        return None


def _change(rows: list[dict[str, Any]], designs: dict[str, str], keep: Any) -> dict[str, Any]:
    """Mean errors of both designs over the kept powders, twin and bench, and the design's change in %."""
    name = next(n for n in designs if n != "standard")
    kept = [r for r in rows if keep(r)]
    out: dict[str, Any] = {}
    for source in ("", "_bench"):
        means = {n: [r[f"{n}{source}_mg"] for r in kept] for n in designs}
        if any(v is None for values in means.values() for v in values):
            continue
        a, b = statistics.fmean(means["standard"]), statistics.fmean(means[name])
        out["twin" if not source else "bench"] = {"standard_mg": a, f"{name}_mg": b, "change": b / a - 1}
    return out


def _best_markdown(result: dict[str, Any]) -> str:
    name = result["design"]
    lines = [f"Budget: {result['budget']}.", "",
             f"| powder | standard, twin | {name}, twin | change | standard, bench | {name}, bench | change |",
             "|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        bench = (r["standard_bench_mg"], r[f"{name}_bench_mg"])
        bench_text = (f"{bench[0]:.2f} | {bench[1]:.2f} | {bench[1] / bench[0] - 1:+.0%}" if None not in bench
                      else "— | — | —")
        label = r["material"].replace("_", " ") + ("" if r["in_distribution"] else " (OOD)")
        lines.append(f"| {label} | {r['standard_mg']:.2f} | {r[f'{name}_mg']:.2f} | "
                     f"{r[f'{name}_mg'] / r['standard_mg'] - 1:+.0%} | {bench_text} |")
    for group, s in result["summary"].items():
        twin, bench = s.get("twin"), s.get("bench")
        cells = [f"{twin['standard_mg']:.2f}", f"{twin[f'{name}_mg']:.2f}", f"{twin['change']:+.0%}"]
        cells += ([f"{bench['standard_mg']:.2f}", f"{bench[f'{name}_mg']:.2f}", f"{bench['change']:+.0%}"]
                  if bench else ["—"] * 3)
        lines.append(f"| **mean, {group}** | " + " | ".join(cells) + " |")
    lines += ["", "Per seed (the twin's mean error over the powders, mg; the paper put the best seed in "
              "simulation on its bench):", "",
              f"| seed | standard, in-distribution | standard, all seven | {name}, in-distribution | "
              f"{name}, all seven |",
              "|---|---|---|---|---|"]
    for i, seed in enumerate(result["seeds"]):
        cells = [statistics.fmean(r[f"{design}_seed_means_mg"][i] for r in result["rows"] if keep(r))
                 for design in ("standard", name) for keep in POWDER_GROUPS.values()]
        lines.append(f"| {seed} | " + " | ".join(f"{c:.2f}" for c in cells) + " |")
    iid, every = result["paper_bench_mg"]["in-distribution"], result["paper_bench_mg"]["all seven"]
    lines += ["", f"The paper's bench: in-distribution standard {iid['standard']} mg, Config 2 {iid['config-2']} mg, "
              f"BOHB's Config B {iid['config-b']} mg; all seven powders standard {every['standard']} mg, Config B "
              f"{every['config-b']} mg (−45 %)."]
    return "\n".join(lines) + "\n"


def _best_figure(result: dict[str, Any]) -> bytes:
    """Per powder: both designs' twin errors (bars, with the seeds' means as dots) and the bench's (markers)."""
    import numpy as np

    from powder_codesign.viz import style

    name, rows = result["design"], result["rows"]
    fig = style.figure(8.0, 3.6)
    ax = fig.add_subplot(111)
    x = np.arange(len(rows))
    for offset, design, colour in ((-0.2, "standard", "tab:gray"), (0.2, name, "tab:blue")):
        ax.bar(x + offset, [r[f"{design}_mg"] for r in rows], 0.38, color=colour, alpha=0.8, label=f"{design}, twin")
        for i, r in enumerate(rows):
            ax.plot([i + offset] * len(r[f"{design}_seed_means_mg"]), r[f"{design}_seed_means_mg"], ".", color="k",
                    ms=3)
            if r[f"{design}_bench_mg"] is not None:
                ax.plot(i + offset, r[f"{design}_bench_mg"], "D", color=colour, mec="k", ms=6,
                        label=f"{design}, bench" if i == 0 else None)
    ax.set_xticks(x, [r["material"].replace("_", " ") for r in rows], rotation=20, fontsize=8)
    ax.set_ylabel("weighing error (mg)")
    ax.set_title(f"{name} against the standard tool, high fidelity (dots: seeds; diamonds: the paper's bench)",
                 fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    return style.png(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="experiment", required=True)
    t1 = sub.add_parser("table1", help="the twin against the bench's Table I with fine-tuned policies")
    t1.add_argument("--out", default="results/reproduction/table1-policies")
    t1.add_argument("--runs", default="runs/reproduction/table1", help="root of the training runs")
    t1.add_argument("--episodes", type=int, default=20, help="fine-tuning episodes per design")
    t1.add_argument("--episodes-per-material", type=int, default=3)
    t1.add_argument("--workers", type=int, default=2, help="designs trained at a time (one process each)")
    t1.add_argument("--base", default="droq-g09-standard", help="a shipped base policy or a folder of runs")
    t1.add_argument("--seeds", default="0,1", help="learner seeds per design, comma-separated")
    t1.add_argument("--seed", type=int, default=0, help="seed of the validation episodes")
    t1.add_argument("--materials", default=None, help="only these powders of the table, comma-separated")
    t1.add_argument("--table", default=None, help="a bench CSV instead of the shipped Table I")
    t1.add_argument("--shake-time", type=float, default=None,
                    help="the twin's shake time (TaskConfig.shake_time_s) for fine-tuning and validation")
    g = sub.add_parser("grid", help="the 27 grid designs in both fidelities: heat maps, rankings, findings")
    g.add_argument("--out", default="results/reproduction/grid")
    g.add_argument("--runs", default="runs/reproduction/grid", help="the grid's run folder")
    g.add_argument("--episodes", type=int, default=5, help="fine-tuning episodes per design and seed")
    g.add_argument("--seeds", type=int, default=2, help="learner seeds per design")
    g.add_argument("--episodes-per-material", type=int, default=1)
    g.add_argument("--workers", type=int, default=2, help="designs trained at a time (one process each)")
    g.add_argument("--seed", type=int, default=0, help="the first learner seed and the evaluation seed")
    g.add_argument("--designs", default=None, help="comma-separated preset names (default: the 27 grid designs)")
    b = sub.add_parser("best", help="a co-designed tool against the standard tool, per powder, in high fidelity")
    b.add_argument("--design", default="config-2", help="the co-designed tool (a preset name)")
    b.add_argument("--out", default="results/reproduction/best")
    b.add_argument("--runs", default="runs/reproduction/best",
                   help="root of the training runs (<root>/<design key>/seed-<n>, as learning_run.py writes them)")
    b.add_argument("--learner", default="configs/learners/droq.yaml", help="the learner's settings file")
    b.add_argument("--episodes", type=int, default=330, help="low-fidelity training episodes per seed")
    b.add_argument("--seeds", default="0,1,2", help="learner seeds, comma-separated")
    b.add_argument("--episodes-per-material", type=int, default=3)
    b.add_argument("--workers", type=int, default=2, help="runs trained and evaluated at a time")
    b.add_argument("--seed", type=int, default=0, help="the evaluation seed")
    c = sub.add_parser("similarity", help="plain against similarity BOHB at equal episode budgets")
    c.add_argument("--out", default="results/reproduction/similarity")
    c.add_argument("--runs", default="runs/reproduction/similarity", help="root of the searches' run folders")
    c.add_argument("--seeds", default="0,1,2", help="optimiser seeds, comma-separated")
    c.add_argument("--budget-episodes", type=int, default=90, help="training episodes per search")
    c.add_argument("--eval-episodes", type=int, default=1, help="evaluation episodes per powder")
    c.add_argument("--workers", type=int, default=2, help="searches at a time (one process each)")
    args = parser.parse_args()
    if args.experiment == "best" and ToolDesign.preset(args.design).key == ToolDesign().key:
        parser.error(f"--design: {args.design!r} is the standard tool itself; give a co-designed tool")
    for name in ("episodes", "episodes_per_material", "workers", "seeds", "budget_episodes", "eval_episodes"):
        if isinstance(getattr(args, name, None), int) and getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be ≥ 1, not {getattr(args, name)}")
    {"table1": table1, "grid": grid, "best": best, "similarity": similarity}[args.experiment](args)


if __name__ == "__main__":
    main()
