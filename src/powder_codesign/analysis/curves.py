"""Learning curves of the trained policies: the final weighing error against training episodes.

The source is each policy's TensorBoard log (``tb/``, tag ``weighing/error_mg``, read with tensorboard's
``EventAccumulator``). Stable-Baselines3 writes it every 4th episode (its ``log_interval``), so a policy
shorter than that has no TensorBoard points; then its ``curve.csv`` (every episode) is used instead.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from powder_codesign.analysis.runfolder import RunData
from powder_codesign.search.layout import RunLayout
from powder_codesign.search.registry import TrialRecord

ERROR_TAG = "weighing/error_mg"
EPISODE_TAG = "weighing/episodes"


@dataclass(frozen=True)
class LearningCurve:
    """One policy's curve.

    :param key: design key.
    :param seed: the learner's seed.
    :param folder: the training run's folder.
    :param episodes: x: episodes this policy has trained.
    :param error_mg: y: the final error of that episode (mg).
    :param source: ``tensorboard`` or ``curve.csv``.
    """

    key: str
    seed: int
    folder: Path
    episodes: tuple[float, ...]
    error_mg: tuple[float, ...]
    source: str


def policy_root(run: RunData, record: TrialRecord) -> Path | None:
    """The folder holding the policies of *record* at its budget (its snapshot, else its live lineage)."""
    if record.snapshot:
        return run.resolve(record.snapshot)
    if record.lineage:
        return RunLayout(run.path).lineage(record.lineage)
    return None


def read_tensorboard(folder: Path) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(episodes, errors) of the ``weighing/error_mg`` scalars under *folder* (every run sub-folder)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    points: dict[int, tuple[float, float]] = {}
    for run_dir in sorted(p for p in folder.glob("*") if p.is_dir()) if folder.is_dir() else []:
        acc = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})
        acc.Reload()
        tags = acc.Tags().get("scalars", [])
        if ERROR_TAG not in tags:
            continue
        episodes = {e.step: e.value for e in acc.Scalars(EPISODE_TAG)} if EPISODE_TAG in tags else {}
        for e in acc.Scalars(ERROR_TAG):  # a step written twice (a resumed run) keeps its last value
            points[e.step] = (episodes.get(e.step, e.step / 10), e.value)
    ordered = [points[s] for s in sorted(points)]
    return tuple(x for x, _ in ordered), tuple(y for _, y in ordered)


def _curve_file(folder: Path) -> Path:
    """The ``curve.csv`` of the run checkpointed in *folder* (where its manifest points)."""
    from powder_codesign.train import CheckpointError, checkpoint

    try:
        return checkpoint.file(folder, "curve.csv")
    except CheckpointError:
        return folder / "curve.csv"


def read_curve_csv(path: Path) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(episodes, errors) of a training run's ``curve.csv``."""
    if not path.exists():
        return (), ()
    with open(path, newline="") as fh:
        rows = [(float(r["episode"]), float(r["error_mg"])) for r in csv.DictReader(fh)]
    return tuple(x for x, _ in rows), tuple(y for _, y in rows)


def learning_curves(run: RunData, record: TrialRecord) -> list[LearningCurve]:
    """The curves of every seed of *record*'s policies (none where the policies are gone)."""
    root = policy_root(run, record)
    if root is None:
        return []
    curves = []
    for seed in record.seeds:
        folder = root / record.key / f"seed-{seed}"
        x, y = read_tensorboard(folder / "tb")
        source = "tensorboard"
        if not x:
            x, y = read_curve_csv(_curve_file(folder))
            source = "curve.csv"
        if x:
            curves.append(LearningCurve(record.key, seed, folder, x, y, source))
    return curves
