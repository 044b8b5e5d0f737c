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

from powder_codesign.analysis.curves import read_curve_csv
from powder_codesign.train import SACSettings, ScriptedController, TrainingRun, evaluate
from powder_codesign.utils.io import atomic_write_bytes, atomic_write_json


def _summary(result, seconds: float) -> dict:
    return {"score_mg": result.score, "per_material": result.per_material, "seconds": round(seconds, 1)}


def plot(record: dict, curve: Path, path: Path) -> Path:
    """The training curve (each episode's final error and a 20-episode mean), the deterministic policy's
    evaluated L at each stage and the scripted baseline's L."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from powder_codesign.analysis.figures import png

    episodes, errors = read_curve_csv(curve)
    fig = Figure(figsize=(6.4, 3.6), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot(episodes, errors, ".", ms=2, alpha=0.3, color="C0", label="training episode (stochastic policy)")
    if len(errors) >= 20:
        ax.plot(episodes[19:], np.convolve(errors, np.ones(20) / 20, mode="valid"), color="C0", lw=1.5,
                label="mean of 20 episodes")
    stages = sorted(int(b) for b in record["stages"])
    ax.plot(stages, [record["stages"][str(b)]["low"]["score_mg"] for b in stages], "o-", color="C3",
            label="evaluated L (deterministic, low fidelity)")
    ax.axhline(record["baseline"]["score_mg"], color="k", ls="--", lw=1, label="scripted baseline L")
    ax.set_xlabel("training episodes")
    ax.set_ylabel("final error (mg)")
    ax.set_ylim(0, max(5.0, record["baseline"]["score_mg"] * 2))
    ax.legend(fontsize=7, frameon=False)
    return atomic_write_bytes(path, png(fig))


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
        entry = record["stages"].get(str(budget))
        if entry is None:
            start = time.monotonic()
            run.train(budget)
            trained = time.monotonic() - start
            start = time.monotonic()
            entry = {"train_seconds": round(trained, 1), "low": _summary(
                evaluate(run.controller(), args.design, "low", **protocol), time.monotonic() - start)}
            print(f"{budget} episodes: L = {entry['low']['score_mg']:.2f} mg (baseline "
                  f"{record['baseline']['score_mg']:.2f} mg)", flush=True)
        if args.high and budget == stages[-1] and "high" not in entry:
            if run.episodes != budget:
                raise SystemExit(f"{run.folder} has {run.episodes} episodes, not {budget}: stage {budget} is gone")
            start = time.monotonic()
            entry["high"] = _summary(evaluate(run.controller(), args.design, "high", **protocol),
                                     time.monotonic() - start)
        record["stages"][str(budget)] = entry
        atomic_write_json(path, record)
        plot(record, run.folder / "curve.csv", args.out / "learning.png")
    if args.high and "baseline_high" not in record:
        start = time.monotonic()
        record["baseline_high"] = _summary(evaluate(ScriptedController(), args.design, "high", **protocol),
                                           time.monotonic() - start)
        atomic_write_json(path, record)


if __name__ == "__main__":
    main()
