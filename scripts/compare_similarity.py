"""Plain BOHB against similarity BOHB at equal total episode budgets, over several optimiser seeds (SPEC
§5.3; the paper: 136 against 106 unique configurations within 200,000 episodes).

    .venv/bin/python scripts/compare_similarity.py --out runs/compare --seeds 0,1,2 [--budget-episodes 150]

Runs one search per (variant, optimiser seed) on a reduced preset (the ``demo`` preset with rungs 3, 9 and
27 episodes, so that a warm start at φ = 0.33 trains 1, 3 or 9 episodes), each in its own run folder
``OUT/<variant>-seed<k>`` (resumed if it exists). Prints a Markdown table of unique configurations and
best error per run and their means, and writes ``OUT/comparison.json``. Tens of minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import replace
from pathlib import Path

from powder_codesign.search import preset, run_search
from powder_codesign.search.objective import quiet
from powder_codesign.utils.io import atomic_write_json

VARIANTS = {"bohb": False, "similarity-bohb": True}


def reduced_preset(budget_episodes: int, seed: int, use_similarity: bool, eval_episodes: int):
    """The demo preset with rungs 3/9/27 and the given episode budget, optimiser seed, variant and
    evaluation episodes per material."""
    return replace(preset("demo"), b_min=3, b_max=27, total_episodes=budget_episodes, seed=seed,
                   use_similarity=use_similarity, eval_episodes=eval_episodes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/compare"))
    parser.add_argument("--seeds", default="0,1,2", help="optimiser seeds, comma-separated")
    parser.add_argument("--budget-episodes", type=int, default=150)
    parser.add_argument("--eval-episodes", type=int, default=1, help="evaluation episodes per material")
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = []
    for seed in seeds:
        for name, use_similarity in VARIANTS.items():
            config = reduced_preset(args.budget_episodes, seed, use_similarity, args.eval_episodes)
            summary = run_search(config, args.out / f"{name}-seed{seed}", resume=True, log=quiet)
            best = summary["best"][0]["error_mg"] if summary["best"] else None
            rows.append({"variant": name, "seed": seed, "unique_configurations": summary["unique_configurations"],
                         "trials": summary["trials"], "warm_starts": summary["warm_starts"],
                         "episodes_spent": summary["episodes_spent"], "best_error_mg": best})
            print(f"{name} seed {seed}: {rows[-1]}", flush=True)
    means = {name: {"unique_configurations": statistics.mean(r["unique_configurations"] for r in rows
                                                             if r["variant"] == name),
                    "best_error_mg": statistics.mean(r["best_error_mg"] for r in rows if r["variant"] == name)}
             for name in VARIANTS}
    atomic_write_json(args.out / "comparison.json", {"budget_episodes": args.budget_episodes, "seeds": seeds,
                                                     "eval_episodes": args.eval_episodes,
                                                     "runs": rows, "means": means})
    print(f"\n{args.budget_episodes} episodes per search, optimiser seeds {seeds}\n")
    print("| variant | seed | unique configurations | trials | warm starts | episodes | best error mg |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['variant']} | {r['seed']} | {r['unique_configurations']} | {r['trials']} | {r['warm_starts']} | "
              f"{r['episodes_spent']} | {r['best_error_mg']:.3f} |")
    for name, m in means.items():
        print(f"| {name} | mean | {m['unique_configurations']:.1f} | | | | {m['best_error_mg']:.3f} |")


if __name__ == "__main__":
    main()
