"""Evaluation protocol (SPEC §4): E episodes per material with a deterministic controller; the score L is
the mean over materials of |w_target − w_T| in mg."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from powder_codesign.env import ENV_ID
from powder_codesign.env.task import TaskConfig
from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim.config import Fidelity
from powder_codesign.utils import checks

Controller = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class EvaluationResult:
    """Final errors (mg) per material and episode, and their summaries."""

    design: str
    fidelity: str
    errors: dict[str, list[float]]
    spilled: dict[str, list[float]] = field(default_factory=dict)

    @property
    def per_material(self) -> dict[str, dict[str, float]]:
        return {m: {"mean_mg": float(np.mean(e)), "std_mg": float(np.std(e))} for m, e in self.errors.items()}

    @property
    def score(self) -> float:
        """L: mean over materials of the mean final error (mg)."""
        return float(np.mean([np.mean(e) for e in self.errors.values()]))

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.update(score_mg=self.score, per_material=self.per_material)
        return d


def evaluate(controller: Controller, design: ToolDesign | str, fidelity: str | Fidelity = Fidelity.LOW,
             materials: Sequence[str] | None = None, episodes_per_material: int = 10, *,
             task: TaskConfig | None = None, seed: int = 0, progress: Callable[[int], None] | None = None,
             **env_kwargs: Any) -> EvaluationResult:
    """Run *controller* for E episodes per material and collect the final errors.

    :param controller: observation → action (e.g. ``lambda o: model.predict(o, deterministic=True)[0]``).
    :param task: the task (:class:`TaskConfig`); or, instead, its fields in *materials* and *env_kwargs*
        (``target_mg``, ``fill``, ``load_mg``), passed to ``gymnasium.make``.
    :param progress: called with the number of episodes finished after each episode.
    """
    checks.count(episodes_per_material, "episodes_per_material", checks.MAX_REPEATS)
    checks.seed(seed)
    if not callable(controller):
        raise InputError(f"controller: {controller!r} must be a function of the observation")
    design = ToolDesign.preset(design) if isinstance(design, str) else design
    if not isinstance(design, ToolDesign):
        raise InputError(f"design: {design!r} must be a ToolDesign or a preset name")
    if materials is not None:
        env_kwargs["materials"] = list(materials)
    env = gym.make(ENV_ID, design=design, fidelity=fidelity, task=task, **env_kwargs)
    names = env.unwrapped.task.materials
    errors: dict[str, list[float]] = {m: [] for m in names}
    spilled: dict[str, list[float]] = {m: [] for m in names}
    rng = np.random.default_rng(seed)
    for material in names:
        for _ in range(episodes_per_material):
            obs, info = env.reset(seed=int(rng.integers(2**31)), options={"material": material})
            done = False
            while not done:
                obs, _, terminated, truncated, info = env.step(controller(obs))
                done = terminated or truncated
            errors[material].append(float(info["error_mg"]))
            spilled[material].append(float(info["spilled_mg"]))
            if progress is not None:
                progress(sum(len(e) for e in errors.values()))
    env.close()
    return EvaluationResult(design.key, Fidelity.parse(fidelity).value, errors, spilled)
