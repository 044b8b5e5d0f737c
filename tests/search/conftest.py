"""Shared fixtures of the search tests: tiny settings and a fake (instant) training and evaluation."""

from __future__ import annotations

from dataclasses import replace

import pytest

from powder_codesign.env.task import TaskConfig
from powder_codesign.search import Objective, SearchConfig, preset
from powder_codesign.train import LearnerSettings

SALT = TaskConfig(load_mg=(6.0, 8.0), target_mg=2.0, materials=("salt",))  # a small load: few particles

TINY_LEARNER = LearnerSettings(net_arch=(16, 16), batch_size=16, learning_starts_episodes=1)


#: :func:`small_demo` as the lines of a settings file (tests of the command line append their own).
SMALL_DEMO_YAML = ("preset: demo\nbase_policy: null\nworkers: 1\ncheckpoint_every: 10\ntarget_mg: 2\n"
                   "load_mg: [6, 8]\nmaterials: [salt]\nlearner: {net_arch: [16, 16], batch_size: 16, "
                   "critic_dropout: 0, critic_layer_norm: false, gradient_steps: 1, learning_starts_episodes: 1}\n")


def small_demo(**changes) -> SearchConfig:
    """The demo preset's budgets (rungs 1, 3, 9) on the tiny task and learner, from scratch, trials in this
    process: what the search tests run."""
    settings = {"task": SALT, "learner": TINY_LEARNER, "base_policy": None, "workers": 1, "checkpoint_every": 10,
                "total_episodes": 120}
    return replace(preset("demo"), **{**settings, **changes})


@pytest.fixture(autouse=True)
def _bed_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("POWDER_CODESIGN_CACHE", str(tmp_path / "cache"))


@pytest.fixture
def tiny():
    """Real training and evaluation at the smallest sizes."""
    return small_demo(eval_episodes=1, challengers=200, n_initial=4, min_trials=3)


def fake_score(design) -> float:
    return round(design.depth_scale * design.width_scale + sum(design.spikes) / 14, 6)


def install_fake(setattr=setattr) -> list[tuple[str, int, int]]:
    """Make trials instant: no training, a score that is a function of the design. Returns the list of
    what was trained, (key, start, target), filled as trials run. *setattr*: e.g. ``monkeypatch.setattr``."""
    trained: list[tuple[str, int, int]] = []

    def _train(self, design, seed, i, plan):
        trained.append((design.key, plan.start, plan.target))
        return None

    def _evaluate(self, design, runs):
        return {f: [fake_score(design)] * len(runs) for f in self.fidelities}, {}

    setattr(Objective, "_train", _train)
    setattr(Objective, "_evaluate", _evaluate)
    setattr(Objective, "_snapshot", lambda self, design, budget, plan: f"policies/{plan.lineage}")
    return trained


@pytest.fixture
def fake(monkeypatch):
    """Instant trials (:func:`install_fake`) for this test; records what was trained."""
    return install_fake(monkeypatch.setattr)


def fail_at_call(monkeypatch, method: str, n: int, error: BaseException) -> None:
    """Make ``Objective.<method>`` raise *error* at its *n*-th call (KeyboardInterrupt: a kill of the process;
    another exception: a crash of that trial)."""
    original = getattr(Objective, method)
    calls = {"n": 0}

    def failing(self, *args):
        calls["n"] += 1
        if calls["n"] == n:
            raise error
        return original(self, *args)

    monkeypatch.setattr(Objective, method, failing)
