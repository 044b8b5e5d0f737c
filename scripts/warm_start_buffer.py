"""Does a similarity warm start keep its donor's policy? The donor's networks fine-tuned a few episodes on a
similar design with a fresh replay buffer (paper Algorithm 1) or with the donor's buffer, against the donor's
policy as it is, on the same evaluation episodes.

    .venv/bin/python scripts/warm_start_buffer.py [--targets d1.10-w1.10-s00000000000000,...] [--seeds 0,1] \\
        [--episodes 10] [--episodes-per-material 3] [--runs runs/warm-start-buffer] \\
        [--out results/warm-start-buffer]

The donor is the shipped base policy ``droq-g09-standard`` (the default learner, 330 episodes on the standard
tool); *episodes* is what a scaled search's warm start at its first rung trains (⌈φ·30⌉ = 10). Every run is
evaluated deterministically in low fidelity, E episodes per in-distribution powder, evaluation seed 7777
(the same episodes for every run). Runs resume from ``--runs``; OUT/warm_start_buffer.json and .md.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from powder_codesign import ToolDesign, similarity
from powder_codesign.env.task import TaskConfig
from powder_codesign.search.base_policy import source_folder
from powder_codesign.train import TrainingRun
from powder_codesign.train.evaluate import evaluate
from powder_codesign.utils.io import atomic_write_json, atomic_write_text

EVAL_SEED = 7777
BASE = "droq-g09-standard"


def score(controller, design: ToolDesign, episodes_per_material: int) -> float:
    return evaluate(controller, design, "low", episodes_per_material=episodes_per_material, task=TaskConfig(),
                    seed=EVAL_SEED).score


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--targets", default="d1.10-w1.10-s00000000000000,d1.00-w1.10-s00000000000000")
    parser.add_argument("--seeds", default="0,1", help="learner seeds of the warm-started runs")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--episodes-per-material", type=int, default=3)
    parser.add_argument("--runs", default="runs/warm-start-buffer")
    parser.add_argument("--out", default="results/warm-start-buffer")
    args = parser.parse_args()
    donor = TrainingRun.from_folder(source_folder(BASE) / ToolDesign().key / "seed-0", "base")
    rows = []
    for key in args.targets.split(","):
        target = ToolDesign.from_key(key)
        row = {"target": key, "similarity": round(similarity(target, ToolDesign()), 3),
               "donor_mg": score(donor.controller(), target, args.episodes_per_material), "fresh_mg": [],
               "donor_buffer_mg": []}
        for seed in (int(s) for s in args.seeds.split(",")):
            for buffer, column in ((False, "fresh_mg"), (True, "donor_buffer_mg")):
                started = time.monotonic()
                run = TrainingRun(f"{args.runs}/{'donor-buffer' if buffer else 'fresh'}", target, seed=seed,
                                  settings=donor.settings, task=TaskConfig())
                run.train(args.episodes, warm_start=donor, progress=False, warm_start_buffer=buffer)
                row[column].append(score(run.controller(), target, args.episodes_per_material))
                print(f"{key} seed {seed} {column}: {row[column][-1]:.3f} mg ({time.monotonic() - started:.0f} s)",
                      file=sys.stderr, flush=True)
        rows.append(row)
    result = {"command": " ".join(["scripts/warm_start_buffer.py", *sys.argv[1:]]), "donor": BASE,
              "episodes": args.episodes, "episodes_per_material": args.episodes_per_material,
              "evaluation_seed": EVAL_SEED, "rows": rows}
    atomic_write_json(f"{args.out}/warm_start_buffer.json", result)
    lines = [f"Donor `{BASE}` fine-tuned {args.episodes} low-fidelity episodes on each target; L in mg, low fidelity, "
             f"E = {args.episodes_per_material} per powder, the same episodes for every policy.", "",
             "| target | S to the donor's design | donor as it is | fresh buffer (per seed) "
             "| donor's buffer (per seed) |",
             "|---|---|---|---|---|"]
    for r in rows:
        fresh, kept = r["fresh_mg"], r["donor_buffer_mg"]
        lines.append(f"| {r['target']} | {r['similarity']:.3f} | {r['donor_mg']:.3f} | {statistics.fmean(fresh):.3f} "
                     f"({', '.join(f'{x:.2f}' for x in fresh)}) | {statistics.fmean(kept):.3f} "
                     f"({', '.join(f'{x:.2f}' for x in kept)}) |")
    atomic_write_text(f"{args.out}/warm_start_buffer.md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
