"""Base policies: trained runs whose networks start a search's trials that have no similar donor.

Without one, such a trial starts from random networks (or the learner's demonstrations) and needs about a
hundred episodes before it doses at all (docs/train.md), so a short search scores noise. A base policy is
pre-training: a cold trial copies the networks and the replay buffer of the most similar base design and
trains its budget from there (Algorithm 1's donors still come first). The buffer matters: ten updates per
step on a buffer of a few transitions undo the base's policy within an episode or two.

``base_policy`` in the search settings names a shipped one (:func:`shipped_names`) or a folder of training
runs (``<dir>/<design key>/seed-<n>``, as ``train --out DIR`` writes them). The run folder keeps its own
copy in ``<run>/base`` (loaded from there only), so a run is self-contained and resumes whatever becomes
of the source.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np

from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.morphology.similarity import similarity_matrix
from powder_codesign.train import LearnerSettings, TrainingRun
from powder_codesign.train import checkpoint as ckpt


def shipped_root() -> Path:
    """The folder of the policies shipped with the package (``data/base_policies/<name>``)."""
    return Path(str(files("powder_codesign"))) / "data" / "base_policies"


def shipped_names() -> tuple[str, ...]:
    root = shipped_root()
    return tuple(sorted(p.name for p in root.iterdir() if p.is_dir())) if root.is_dir() else ()


def source_folder(value: str) -> Path:
    """The folder *value* names: a shipped policy's name, or a folder of training runs."""
    if value in shipped_names():
        return shipped_root() / value
    folder = Path(value).expanduser()
    if not folder.is_dir():
        raise InputError(f"base_policy: {value!r} is neither a shipped policy ({', '.join(shipped_names())}) nor "
                         f"a folder of training runs (<dir>/<design key>/seed-<n>)")
    return folder


def run_folders(root: Path) -> list[Path]:
    """The training-run folders (``<key>/seed-<n>`` with a checkpoint) below *root*."""
    return sorted(p for p in root.glob("*/seed-*") if (p / ckpt.MANIFEST).exists())


@dataclass(frozen=True)
class BasePolicies:
    """The base policies of a run folder (``<run>/base``): their designs and seeds."""

    root: Path
    runs: tuple[TrainingRun, ...]

    @classmethod
    def read(cls, root: Path) -> BasePolicies | None:
        """The base policies in *root*, or ``None`` if the run has none."""
        folders = run_folders(root) if root.is_dir() else []
        if not folders:
            return None
        return cls(root, tuple(TrainingRun.from_folder(f, "base_policy") for f in folders))

    @property
    def designs(self) -> list[ToolDesign]:
        return list({r.design.key: r.design for r in self.runs}.values())

    def nearest(self, design: ToolDesign, weights: tuple[float, float, float]) -> tuple[str, float]:
        """The key of the base design most similar to *design*, and S."""
        designs = self.designs
        s = similarity_matrix([design], designs, weights)[0]
        best = int(np.argmax(s))
        return designs[best].key, float(s[best])

    def run(self, key: str, i: int) -> TrainingRun:
        """The base run of design *key* that starts the *i*-th learner seed of a trial (its seeds in turn)."""
        runs = [r for r in self.runs if r.design.key == key]
        if not runs:
            raise InputError(f"base_policy: no base policy of {key} in {self.root}")
        return runs[i % len(runs)]


def import_base(value: str, dest: Path, learner: LearnerSettings) -> None:
    """Copy the base policies *value* names into *dest* (once: a run keeps the copy it started with), after
    checking that they can start this learner's networks."""
    if run_folders(dest):
        return
    source = source_folder(value)
    folders = run_folders(source)
    if not folders:
        raise InputError(f"base_policy: {str(source)!r} holds no training runs (<dir>/<design key>/seed-<n> "
                         f"with a {ckpt.MANIFEST})")
    for folder in folders:
        theirs = TrainingRun.from_folder(folder, "base_policy").settings
        changed = [f"{name} {getattr(theirs, name)!r} (the learner has {getattr(learner, name)!r})"
                   for name in learner.shape_differences(theirs)]
        if changed:
            raise InputError(f"base_policy: {folder} was trained with {', '.join(changed)}; a base policy "
                             f"starts the learner's networks, so it needs their shape")
    tmp = dest.with_name(f".{dest.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    for folder in folders:
        shutil.copytree(folder, tmp / folder.relative_to(source))
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)
