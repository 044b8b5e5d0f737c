"""Search throughput: training episodes per hour of a short BOHB search with 1 and 2 workers (wall time, so
evaluation, SMAC and every per-trial cost are included), and the wall time that gives the ``paper`` preset.

    .venv/bin/python benchmarks/search_throughput.py [--budget-episodes 30] [--workers 1,2] [--paper-episodes 3]

The short searches use the ``demo`` preset (tiny networks and loads) with a fresh bed cache each, so each
pays the same settling of new designs. The paper figure is not a search: per-episode times are measured at
the paper's settings (SAC 256×256, default load, all four materials, low fidelity; learning from the second
episode on, so that every timed episode has its gradient steps), and combined with the number of trials
and evaluation episodes of plain Hyperband's schedule for 200,000 episodes; the demo searches' speed-up
stands in for the paper's with N workers. Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import gymnasium as gym

from powder_codesign import ToolDesign
from powder_codesign.env import ENV_ID
from powder_codesign.search import SearchConfig, preset, run_search
from powder_codesign.train import TrainingRun, evaluate


def hyperband_iteration(config: SearchConfig) -> tuple[int, int, int]:
    """(trials, new configurations, training episodes per seed) of one Hyperband iteration (every bracket
    once) with SMAC 3's bracket sizes; a promotion trains only the difference to the lower rung."""
    rungs, eta = config.rungs, config.eta
    s_max = len(rungs) - 1
    trials = new = episodes = 0
    for bracket in range(s_max + 1):
        stages = s_max - bracket
        first = math.ceil(eta**stages * (s_max + 1) / (stages + 1))
        new += first
        for k in range(stages + 1):
            n = math.floor(first * eta**-k)
            trials += n
            episodes += n * (rungs[bracket + k] - (rungs[bracket + k - 1] if k else 0))
    return trials, new, episodes


def measure_search(config: SearchConfig, workers: int, root: Path) -> dict[str, float]:
    """Run the search with *workers* in a fresh folder and bed cache; wall time and what it did."""
    os.environ["POWDER_CODESIGN_CACHE"] = str(root / f"cache-{workers}")
    started = time.monotonic()
    summary = run_search(replace(config, workers=workers), root / f"run-{workers}", log=lambda m: None)
    wall = time.monotonic() - started
    n_materials = len(config.task.materials)
    evals = summary["trials"] * config.n_seeds * n_materials * config.eval_episodes
    return {"trials": summary["trials"], "episodes": summary["episodes_spent"], "evals": evals, "wall": wall}


def measure_paper_episode(episodes: int, root: Path) -> dict[str, float]:
    """Seconds per training and per evaluation episode at the paper's settings, and a new design's setup
    (its environment and one settled bed per material, from an empty bed cache)."""
    paper = preset("paper")
    design = ToolDesign()
    os.environ["POWDER_CODESIGN_CACHE"] = str(root / "cache-paper")
    started = time.monotonic()
    env = gym.make(ENV_ID, design=design, fidelity=paper.fidelity, task=paper.task)
    materials = env.unwrapped.task.materials
    for i, material in enumerate(materials):
        env.reset(seed=i, options={"material": material})
    env.close()
    setup = time.monotonic() - started
    run = TrainingRun(root / "paper", design, seed=0, fidelity=paper.fidelity, task=paper.task,
                      settings=replace(paper.learner, learning_starts_episodes=1), checkpoint_every=10_000)
    run.train(1, progress=False)  # learning starts after this episode
    started = time.monotonic()
    run.train(1 + episodes, progress=False)
    train = (time.monotonic() - started) / episodes
    started = time.monotonic()
    result = evaluate(run.controller(), design, paper.fidelity, episodes_per_material=1, seed=0,
                      task=paper.task)
    n_eval = sum(len(v) for v in result.errors.values())
    return {"train": train, "eval": (time.monotonic() - started) / n_eval, "setup": setup,
            "materials": len(materials)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget-episodes", type=int, default=30, help="episodes of each short search")
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts (default 1,2)")
    parser.add_argument("--paper-episodes", type=int, default=3,
                        help="timed training episodes at paper settings (0: skip the paper estimate)")
    args = parser.parse_args()
    counts = [int(w) for w in args.workers.split(",") if w.strip()]
    if args.budget_episodes < 1 or not counts or min(counts) < 1 or args.paper_episodes < 0:
        parser.error("--budget-episodes and each of --workers must be ≥ 1, --paper-episodes ≥ 0")
    config = replace(preset("demo"), total_episodes=args.budget_episodes)
    with tempfile.TemporaryDirectory(prefix="search-throughput-") as tmp:
        root = Path(tmp)
        print(f"demo preset, {args.budget_episodes} episodes per search, {os.cpu_count()} CPUs\n")
        print("| workers | trials | training episodes | evaluation episodes | wall s | training episodes/h "
              "(wall) | speed-up |")
        print("|---|---|---|---|---|---|---|")
        rates: dict[int, float] = {}
        for w in counts:
            print(f"search with {w} worker(s)…", file=sys.stderr, flush=True)
            m = measure_search(config, w, root)
            rates[w] = m["episodes"] / m["wall"] * 3600
            base = rates.get(1)
            speedup = f"{rates[w] / base:.2f}" if base else "–"
            print(f"| {w} | {m['trials']} | {m['episodes']} | {m['evals']} | {m['wall']:.0f} | {rates[w]:.0f} | "
                  f"{speedup} |", flush=True)
        if args.paper_episodes == 0:
            return
        print("paper settings: timing episodes…", file=sys.stderr, flush=True)
        t = measure_paper_episode(args.paper_episodes, root)
    paper = preset("paper")
    it_trials, it_new, it_episodes = hyperband_iteration(paper)
    iterations = paper.total_episodes / (it_episodes * paper.n_seeds)
    trials, designs = it_trials * iterations, it_new * iterations
    evals = trials * paper.n_seeds * t["materials"] * paper.eval_episodes
    serial = paper.total_episodes * t["train"] + evals * t["eval"] + designs * t["setup"]
    print(f"\npaper preset: {paper.total_episodes} episodes, {paper.n_seeds} seeds, rungs {list(paper.rungs)}; "
          f"plain Hyperband: {it_trials} trials ({it_new} new designs) and {it_episodes * paper.n_seeds} episodes "
          f"per iteration → about {trials:.0f} trials, {designs:.0f} designs, {evals:.0f} evaluation episodes\n")
    print("| measured at paper settings | seconds |")
    print("|---|---|")
    print(f"| training episode (SAC 256×256, default load) | {t['train']:.2f} |")
    print(f"| evaluation episode | {t['eval']:.2f} |")
    print(f"| a new design's setup (environment, {t['materials']} beds settled) | {t['setup']:.1f} |")
    print("\n| workers | estimated wall time of the paper search | from |")
    print("|---|---|---|")
    for w in counts:
        speedup = rates[w] / rates[1] if 1 in rates else float(w)
        hours = serial / speedup / 3600
        print(f"| {w} | {hours:.0f} h ({hours / 24:.1f} days) | serial time / measured speed-up {speedup:.2f} |")


if __name__ == "__main__":
    main()
