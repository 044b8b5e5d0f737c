"""A training run killed with SIGKILL at random moments, each time resumed in a new process, ends with the
episodes (materials, errors, every transition) of a run never killed: the checkpoint keeps every random
stream, and commits atomically (issue #15)."""

from __future__ import annotations

import os
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from powder_codesign.train import TrainingRun, checkpoint
from tests.killing import kill_at_random_moments

ROOT = Path(__file__).resolve().parents[2]
TRAIN = """
import sys
from powder_codesign.train import LearnerSettings, TrainingRun
run = TrainingRun(sys.argv[1], "standard", 3, checkpoint_every=1,
                  env_kwargs={"materials": ["salt", "sand", "sugar"], "target_mg": 2.0, "load_mg": (6.0, 8.0)},
                  settings=LearnerSettings(net_arch=(16, 16), batch_size=16, learning_starts_episodes=2))
run.train(int(sys.argv[2]), progress=False)
"""
EPISODES = 9
KILLS = 3


def _train(root: Path, episodes: int = EPISODES) -> subprocess.Popen:
    env = {**os.environ, "POWDER_CODESIGN_CACHE": str(root.parent / "cache")}
    return subprocess.Popen([sys.executable, "-c", TRAIN, str(root), str(episodes)], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _finish(proc: subprocess.Popen) -> None:
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err[-3000:]


def _run(root: Path) -> TrainingRun:
    return TrainingRun.from_folder(next(root.glob("*/seed-3")))


def _episodes(root: Path) -> int:
    folders = list(root.glob("*/seed-3"))
    state = checkpoint.read(folders[0]) if folders else None
    return 0 if state is None else int(state["episodes"])


def _buffer(run: TrainingRun) -> dict[str, np.ndarray]:
    with np.load(checkpoint.file(run.folder, "replay_buffer.npz")) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume_repeats_the_uninterrupted_episodes(tmp_path):
    reference_root = tmp_path / "reference"
    _finish(_train(reference_root))
    reference = _run(reference_root)
    curve = reference._read_curve()
    assert len(curve) == EPISODES and len({m for _, m, _ in curve}) > 1

    root = tmp_path / "killed"
    kills = kill_at_random_moments(lambda attempt: _train(root), lambda: _episodes(root), _finish, KILLS,
                                   random.Random(0), ahead=(1, 2), delay_s=0.3, timeout_s=300)
    _finish(_train(root))
    assert kills >= 2
    resumed = _run(root)
    assert resumed._read_curve() == curve  # the same materials and final errors, episode by episode
    ours, theirs = _buffer(resumed), _buffer(reference)
    assert ours.keys() == theirs.keys() and all(np.array_equal(ours[k], theirs[k]) for k in ours)
    assert len(list((resumed.folder / checkpoint.STORE).iterdir())) <= 2  # old checkpoints are cleaned up
