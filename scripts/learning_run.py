"""Does SAC learn the weighing task? Train the standard tool in stages and evaluate after each (SPEC §4).

    .venv/bin/python scripts/learning_run.py --out runs/learning --stages 250,500,1000 [--gradient-steps 1]

Each stage resumes the same run (``OUT/<key>/seed-<seed>``) to a larger budget, then evaluates the
deterministic policy with the evaluation protocol (E episodes per in-distribution material, low fidelity;
``--high`` adds the high fidelity at the last stage). The scripted baseline is evaluated once with the
same protocol and seeds. Results go to ``OUT/learning.json`` after every stage (atomically), so an
interrupted run keeps what it measured and a rerun resumes training where it stopped. Hours of compute:
not part of CI; the results of the run quoted in the README are kept in ``results/learning/``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from powder_codesign.train import SACSettings, ScriptedController, TrainingRun, evaluate
from powder_codesign.utils.io import atomic_write_json


def _summary(result, seconds: float) -> dict:
    return {"score_mg": result.score, "per_material": result.per_material, "seconds": round(seconds, 1)}


def _number_or_text(value: str) -> float | str:
    try:
        return float(value)
    except ValueError:
        return value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/learning"))
    parser.add_argument("--design", default="standard")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stages", default="250,500,1000", help="episode budgets, comma-separated")
    parser.add_argument("--episodes-per-material", type=int, default=10)
    parser.add_argument("--gradient-steps", type=int, default=1)
    parser.add_argument("--net", default="256,256", help="hidden layer widths")
    parser.add_argument("--ent-coef", default="0.01", help="a number (fixed α) or auto")
    parser.add_argument("--target-entropy", default="auto", help="a number or auto")
    parser.add_argument("--target-mg", type=float, default=15.0)
    parser.add_argument("--load-mg", default=None, help="LOW,HIGH load of the standard tool (default: the env's)")
    parser.add_argument("--high", action="store_true", help="also evaluate in high fidelity at the last stage")
    args = parser.parse_args()
    stages = sorted(int(s) for s in args.stages.split(","))
    settings = SACSettings(net_arch=tuple(int(n) for n in args.net.split(",")), gradient_steps=args.gradient_steps,
                           ent_coef=_number_or_text(args.ent_coef), target_entropy=_number_or_text(args.target_entropy))
    task = {"target_mg": args.target_mg}
    if args.load_mg:
        task["load_mg"] = tuple(float(v) for v in args.load_mg.split(","))
    run = TrainingRun(args.out, args.design, seed=args.seed, settings=settings, env_kwargs=task)
    path = args.out / "learning.json"
    record = json.loads(path.read_text()) if path.exists() else {"settings": vars(args) | {"out": str(args.out)},
                                                                    "stages": {}}
    protocol = {"episodes_per_material": args.episodes_per_material, "seed": 12345, **task}
    if "baseline" not in record:
        start = time.monotonic()
        record["baseline"] = _summary(evaluate(ScriptedController(), args.design, "low", **protocol),
                                      time.monotonic() - start)
        atomic_write_json(path, record)
    for budget in stages:
        if str(budget) in record["stages"]:
            continue
        start = time.monotonic()
        run.train(budget)
        trained = time.monotonic() - start
        start = time.monotonic()
        entry = {"train_seconds": round(trained, 1),
                 "low": _summary(evaluate(run.controller(), args.design, "low", **protocol), time.monotonic() - start)}
        if args.high and budget == stages[-1]:
            start = time.monotonic()
            entry["high"] = _summary(evaluate(run.controller(), args.design, "high", **protocol),
                                     time.monotonic() - start)
        record["stages"][str(budget)] = entry
        atomic_write_json(path, record)
        print(f"{budget} episodes: L = {entry['low']['score_mg']:.2f} mg (baseline "
              f"{record['baseline']['score_mg']:.2f} mg)", flush=True)
    if args.high and "baseline_high" not in record:
        start = time.monotonic()
        record["baseline_high"] = _summary(evaluate(ScriptedController(), args.design, "high", **protocol),
                                           time.monotonic() - start)
        atomic_write_json(path, record)


if __name__ == "__main__":
    main()
