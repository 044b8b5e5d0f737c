"""Which learner learns the twin in a few hundred episodes? Learning curves and evaluations of several
learners, designs and seeds against the scripted baseline, untuned and tuned (SPEC §4, issue 14).

    .venv/bin/python scripts/learning_run.py --out runs/learning --designs standard,config-2 --seeds 0,1,2 \\
        --learners configs/learners/sac.yaml,configs/learners/droq.yaml,configs/learners/tqc.yaml,\\
configs/learners/crossq.yaml --episodes 330 --workers 2 --gains runs/baseline

A job is one (learner, design, seed): it trains in low fidelity to ``--episodes`` (resuming its checkpoint in
``OUT/runs/<learner>``), then evaluates the deterministic policy with the protocol (E episodes per
in-distribution powder, evaluation seed 12345) in both fidelities. The baseline is evaluated with the same
episodes, with its default gains and with the gains ``powder-codesign tune-baseline`` found per design
(``--gains FOLDER`` of ``<design key>.json``). Jobs run ``--workers`` at a time, one process and one thread
each. ``OUT/results.json`` is rewritten (atomically) after every job, so an interrupted experiment keeps what
it measured and a rerun goes on where it stopped; ``OUT/curves.png`` and ``OUT/table.md`` (the evaluations,
then the training error and validation L averaged over five spans of the budget) are redrawn from it.
Hours of compute: not part of CI. The results quoted in docs/train.md are kept in ``results/learning/``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict
from itertools import pairwise
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from powder_codesign.analysis.curves import read_curve_csv
from powder_codesign.env.task import TaskConfig
from powder_codesign.sim.config import FIDELITY_NAMES
from powder_codesign.train import BaselineTuning, LearnerSettings, ScriptedController, TrainingRun, evaluate
from powder_codesign.utils.io import atomic_write_bytes, atomic_write_json, atomic_write_text

EVALUATION_SEED = 12345


def _summary(result: Any, seconds: float) -> dict[str, Any]:
    return {"score_mg": result.score, "per_material": result.per_material, "errors": result.errors,
            "seconds": round(seconds, 1)}


def _evaluate_all(controller: Any, design: str, episodes_per_material: int, task: TaskConfig) -> dict[str, Any]:
    out = {}
    for fidelity in FIDELITY_NAMES:
        start = time.monotonic()
        result = evaluate(controller, design, fidelity, episodes_per_material=episodes_per_material, task=task,
                          seed=EVALUATION_SEED)
        out[fidelity] = _summary(result, time.monotonic() - start)
    return out


def _orphan_watch(parent: int) -> Any:
    """An SB3 callback that stops training (at the next checkpoint) once the experiment's process is gone: a
    killed experiment leaves no worker training on."""
    from stable_baselines3.common.callbacks import BaseCallback

    class StopIfOrphaned(BaseCallback):
        def _on_step(self) -> bool:
            return os.getppid() == parent

    return StopIfOrphaned()


def learner_job(out: str, name: str, settings: dict[str, Any], design: str, seed: int, episodes: int,
                episodes_per_material: int, parent: int) -> dict[str, Any]:
    """Train one (learner, design, seed) to *episodes* and evaluate it in both fidelities."""
    run = TrainingRun(Path(out) / "runs" / name, design, seed, settings=LearnerSettings.from_dict(settings))
    start = time.monotonic()
    before = run.episodes
    run.train(episodes, progress=True, callbacks=[_orphan_watch(parent)])
    if os.getppid() != parent:
        raise SystemExit(f"{run.folder}: the experiment is gone; stopped at {run.episodes} episodes")
    trained = time.monotonic() - start
    result = _evaluate_all(run.controller(), design, episodes_per_material, run.task)
    result.update(folder=str(run.folder), train_seconds=round(trained, 1), trained_episodes=episodes - before,
                  curve_mg=_training_errors(run.folder), validation_mg=run.validation().history)
    return result


def baseline_job(gains: dict[str, float] | None, design: str, episodes_per_material: int) -> dict[str, Any]:
    """The scripted baseline (default or tuned *gains*) on the evaluation episodes, in both fidelities."""
    controller = ScriptedController(**(gains or {}))
    result = _evaluate_all(controller, design, episodes_per_material, TaskConfig())
    result["gains"] = controller.gains
    return result


def _tuned_gains(folder: Path | None, design: str) -> dict[str, float] | None:
    from powder_codesign.morphology import ToolDesign

    if folder is None:
        return None
    path = folder / f"{ToolDesign.preset(design).key}.json"
    if not path.exists():
        return None
    return BaselineTuning.load(path).best_gains


# ------------------------------------------------------------------------------ figures and tables
def _training_errors(folder: Path) -> list[float]:
    """Every training episode's final error (mg) of the run in *folder*, in order."""
    return [float(e) for e in read_curve_csv(_curve_file(folder))[1]]


def _jobs(record: dict[str, Any], name: str, design: str) -> list[dict[str, Any]]:
    """The evaluated jobs of learner *name* on *design*, in seed order."""
    return [j for key, j in sorted(record["jobs"].items()) if key.startswith(f"{name}/{design}/")]


def _job_curve(job: dict[str, Any]) -> list[float]:
    """A job's training errors: saved with it, or (older records) read from its run folder."""
    return job["curve_mg"] if "curve_mg" in job else _training_errors(Path(job["folder"]))


def _mean_curve(curves_mg: list[list[float]], episodes: int, window: int = 20
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The seeds' running means of the training error (x, mean over seeds, sd over seeds)."""
    curves = []
    for errors in curves_mg:
        errors = np.asarray(errors[:episodes], dtype=float)
        if len(errors) >= window:
            curves.append(np.convolve(errors, np.ones(window) / window, mode="valid"))
    if not curves:
        return np.array([]), np.array([]), np.array([])
    n = min(len(c) for c in curves)
    stack = np.array([c[:n] for c in curves])
    return np.arange(window, window + n), stack.mean(axis=0), stack.std(axis=0)


def _mean_validation(jobs: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The validations (deterministic policy, held-out episodes) at the episodes every seed of *jobs* has:
    (episodes, mean L over seeds, sd over seeds); empty for a learner that does not validate."""
    histories = [dict(j.get("validation_mg") or []) for j in jobs]
    shared = sorted(set.intersection(*(set(h) for h in histories))) if histories else []
    if not shared:
        return np.array([]), np.array([]), np.array([])
    stack = np.array([[h[e] for e in shared] for h in histories])
    return np.array(shared), stack.mean(axis=0), stack.std(axis=0)


def _curve_file(folder: Path) -> Path:
    from powder_codesign.train import checkpoint

    return checkpoint.file(folder, "curve.csv")


def _unfinished(runs: Path, name: str, design: str) -> list[Path]:
    """Folders of *name*'s runs of *design* that have a checkpoint but no evaluation yet."""
    from powder_codesign.morphology import ToolDesign

    return sorted(f for f in (runs / name / ToolDesign.preset(design).key).glob("seed-*")
                  if (f / "checkpoint.json").exists())


def plot(record: dict[str, Any], path: Path, runs: Path) -> Path:
    """Per design: the training error (20-episode running mean, mean ± sd over seeds) against episodes and
    against training wall time, the validations of a learner that validates (mean ± sd over seeds), the
    evaluated L (low fidelity) per seed, and the baselines' L; a learner
    with no evaluated run yet is drawn from its unfinished runs' curves (*runs*: ``OUT/runs``, dashed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from powder_codesign.analysis.figures import png

    designs = record["designs"]
    fig = Figure(figsize=(11, 3.4 * len(designs)), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_2d(fig.subplots(len(designs), 2, squeeze=False))
    for row, design in enumerate(designs):
        for col, against in enumerate(("episodes", "wall time (min, one core)")):
            ax = axes[row, col]
            for k, name in enumerate(record["learners"]):
                jobs = _jobs(record, name, design)
                curves = [_job_curve(j) for j in jobs] \
                    or [_training_errors(f) for f in _unfinished(runs, name, design)]
                x, mean, sd = _mean_curve(curves, record["episodes"])
                if not len(x) or (col == 1 and not jobs):
                    continue  # no wall time without a finished job's clock
                label = f"{name} (training, {len(curves)} seed{'s' * (len(curves) > 1)}" + \
                    (")" if jobs else f", unfinished: {x[-1]} episodes)")
                seconds = np.mean([j["train_seconds"] / max(j["trained_episodes"], 1) for j in jobs]) if jobs else 0
                xs = x if col == 0 else x * seconds / 60
                ax.plot(xs, mean, color=f"C{k}", lw=1.4, ls="-" if jobs else "--", label=label)
                ax.fill_between(xs, mean - sd, mean + sd, color=f"C{k}", alpha=0.15, lw=0)
                evaluated = [j["low"]["score_mg"] for j in jobs]
                at = record["episodes"] if col == 0 else record["episodes"] * seconds / 60
                ax.plot([at] * len(evaluated), evaluated, "o", color=f"C{k}", ms=4, mfc="none")
                vx, vmean, vsd = _mean_validation(jobs)
                if len(vx):
                    vxs = vx if col == 0 else vx * seconds / 60
                    ax.errorbar(vxs, vmean, yerr=vsd, color=f"C{k}", ls=":", lw=1, marker="s", ms=3, capsize=2,
                                label=f"{name} (validation L, deterministic)")
            for label, style in (("baseline", ":"), ("tuned baseline", "--")):
                entry = record["baselines"].get(f"{label}/{design}")
                if entry is not None:
                    ax.axhline(entry["low"]["score_mg"], color="k", ls=style, lw=1, label=f"{label} L (low)")
            ax.set_xlabel(f"training {against}")
            ax.set_ylabel("final error (mg, log; 15: none dosed)")
            ax.set_yscale("log")
            ax.set_ylim(0.2, 20)
            ax.set_title(f"{design}: error against {against.split(' (')[0]}", fontsize=9)
            if col == 0:
                ax.legend(fontsize=6.5, frameon=False, ncol=2)
    return atomic_write_bytes(path, png(fig))


def table(record: dict[str, Any]) -> str:
    """Markdown: per design, controller and fidelity, L (mean ± sd over seeds) and each powder's mean ± sd over
    all evaluation episodes of all seeds."""
    materials = TaskConfig().materials
    lines = ["| design | controller | fidelity | seeds | L (mg) | " + " | ".join(materials) + " |",
             "|---" * (5 + len(materials)) + "|"]
    for design in record["designs"]:
        rows = [(label, [entry]) for label in ("baseline", "tuned baseline")
                if (entry := record["baselines"].get(f"{label}/{design}")) is not None]
        for name in record["learners"]:
            jobs = _jobs(record, name, design)
            if jobs:
                rows.append((f"{name}, {record['episodes']} episodes", jobs))
        for fidelity in FIDELITY_NAMES:
            for label, entries in rows:
                scores = [e[fidelity]["score_mg"] for e in entries]
                cells = []
                for m in materials:
                    errors = np.concatenate([e[fidelity]["errors"][m] for e in entries])
                    cells.append(f"{errors.mean():.2f} ± {errors.std():.2f}")
                spread = f" ± {np.std(scores):.2f}" if len(scores) > 1 else ""
                n = "–" if label.endswith("baseline") else len(entries)
                lines.append(f"| {design} | {label} | {fidelity} | {n} | "
                             f"**{np.mean(scores):.2f}**{spread} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _seed_spread(values: list[float]) -> str:
    """A table cell: the mean of one value per seed, ± their sd when there are several; "–" for none."""
    if not values:
        return "–"
    return f"{np.mean(values):.2f}" + (f" ± {np.std(values):.2f}" if len(values) > 1 else "")


def _between(points: np.ndarray, first: int, last: int) -> np.ndarray:
    """The (episode, mg) *points* with an episode in (*first*, *last*]."""
    return points[(points[:, 0] > first) & (points[:, 0] <= last)]


def _slope_per_100(points: np.ndarray) -> float:
    """The least-squares slope of (episode, mg) *points*, in mg per 100 episodes."""
    return 100.0 * float(np.polyfit(points[:, 0], points[:, 1], 1)[0])


def window_table(record: dict[str, Any], windows: int = 5) -> str:
    """Markdown: per design and learner, the training error and the validation L averaged over each of
    *windows* equal spans of the budget, and the slope of a straight line fitted to the second half of the
    budget (mean ± sd over seeds), to tell whether the curves have flattened."""
    spans = list(pairwise(np.linspace(0, record["episodes"], windows + 1).astype(int).tolist()))
    half = record["episodes"] // 2
    lines = ["| design | learner | seeds | mean over episodes | " +
             " | ".join(f"{a + 1}–{b}" for a, b in spans) +
             f" | slope over {half + 1}–{record['episodes']} (mg per 100 episodes) |", "|---" * (5 + windows) + "|"]
    for design in record["designs"]:
        for name in record["learners"]:
            jobs = _jobs(record, name, design)
            if not jobs:
                continue
            curves = [np.asarray(_job_curve(j), dtype=float) for j in jobs]
            validations = [np.asarray(j.get("validation_mg") or np.empty((0, 2)), dtype=float) for j in jobs]
            series = [np.column_stack([np.arange(1, len(c) + 1), c]) for c in curves]
            rows = (("training error (mg)", series), ("validation L (mg)", [v for v in validations if len(v)]))
            for label, per_seed in rows:
                cells = [_seed_spread([float(np.mean(span[:, 1])) for v in per_seed
                                       if len(span := _between(v, a, b))]) for a, b in spans]
                cells.append(_seed_spread([_slope_per_100(last) for v in per_seed
                                           if len(last := _between(v, half, record["episodes"])) > 2]))
                if any(c != "–" for c in cells[:-1]):
                    lines.append(f"| {design} | {name} | {len(jobs)} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------ the experiment
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/learning"))
    parser.add_argument("--designs", default="standard", help="design presets, comma-separated")
    parser.add_argument("--seeds", default="0,1,2", help="learner seeds, comma-separated")
    parser.add_argument("--learners", default="configs/learners/sac.yaml",
                        help="learner settings files (YAML/TOML), comma-separated; a learner is named by its file")
    parser.add_argument("--episodes", type=int, default=330, help="training budget of every job")
    parser.add_argument("--episodes-per-material", type=int, default=10, help="evaluation episodes E per powder")
    parser.add_argument("--gains", type=Path, default=None,
                        help="folder of tune-baseline results (<design key>.json) for the tuned baseline")
    parser.add_argument("--workers", type=int, default=2, help="jobs at a time (one process and thread each)")
    parser.add_argument("--runs", type=Path, default=None, help="folder of the training runs (default OUT/runs)")
    parser.add_argument("--report-only", action="store_true",
                        help="only redraw curves.png and table.md from OUT/results.json")
    args = parser.parse_args()
    designs = [d.strip() for d in args.designs.split(",") if d.strip()]
    seeds = [int(s) for s in args.seeds.split(",")]
    learners = {Path(p).stem: LearnerSettings.load(p) for p in args.learners.split(",") if p.strip()}
    path = args.out / "results.json"
    record = json.loads(path.read_text(encoding="utf-8")) if path.exists() else {"jobs": {}, "baselines": {}}
    for name, settings in learners.items():
        saved = record.setdefault("settings", {}).get(name)  # settings added since then have their defaults
        if saved is not None and LearnerSettings.from_dict(saved) != settings:
            raise SystemExit(f"learner {name!r}: its settings differ from those in {path}; use another --out")
        record["settings"][name] = asdict(settings)
    if record.get("episodes", args.episodes) != args.episodes or \
            record.get("episodes_per_material", args.episodes_per_material) != args.episodes_per_material:
        raise SystemExit(f"{path} holds another budget or E; use another --out")
    record.update(episodes=args.episodes, episodes_per_material=args.episodes_per_material,
                  evaluation_seed=EVALUATION_SEED,
                  designs=list(dict.fromkeys([*record.get("designs", []), *designs])),
                  learners=list(dict.fromkeys([*record.get("learners", []), *learners])))
    if not args.report_only:
        record["command"] = "python scripts/learning_run.py " + " ".join(
            f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items() if v not in (None, False))

    def save() -> None:
        atomic_write_json(path, record)
        plot(record, args.out / "curves.png", args.runs or args.out / "runs")
        atomic_write_text(args.out / "table.md", table(record) + "\n" + window_table(record))

    if args.report_only:
        save()
        return
    pending: dict[str, tuple[Any, ...]] = {}
    for design in designs:
        for label, gains in (("baseline", None), ("tuned baseline", _tuned_gains(args.gains, design))):
            if (label == "baseline" or gains is not None) and f"{label}/{design}" not in record["baselines"]:
                pending[f"{label}/{design}"] = (baseline_job, gains, design, args.episodes_per_material)
    for seed in seeds:  # seed-major: an interrupted experiment has every learner at the same seeds
        for design in designs:
            for name, settings in learners.items():
                key = f"{name}/{design}/{seed}"
                if key not in record["jobs"]:
                    pending[key] = (learner_job, str(args.out), name, asdict(settings), design, seed, args.episodes,
                                    args.episodes_per_material, os.getpid())
    print(f"{len(pending)} jobs to run, {args.workers} at a time: {', '.join(pending)}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(job[0], *job[1:]): key for key, job in pending.items()}
        for future in as_completed(futures):
            key = futures[future]
            result = future.result()
            (record["baselines"] if key.split("/")[0].endswith("baseline") else record["jobs"])[key] = result
            save()
            print(f"done {key}: L low {result['low']['score_mg']:.2f} mg, high {result['high']['score_mg']:.2f} mg",
                  flush=True)
    save()


if __name__ == "__main__":
    main()
