"""Evaluation protocol (SPEC §4): E episodes per material with a deterministic controller; the score L is
the mean over materials of |w_target − w_T| in mg."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from powder_codesign.env import ENV_ID
from powder_codesign.morphology import ToolDesign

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


def evaluate(controller: Controller, design: ToolDesign | str, fidelity: str = "low",
             materials: Sequence[str] | None = None, episodes_per_material: int = 10, target_mg: float = 15.0,
             seed: int = 0, **env_kwargs: Any) -> EvaluationResult:
    """Run *controller* for E episodes per material and collect the final errors.

    :param controller: observation → action (e.g. ``lambda o: model.predict(o, deterministic=True)[0]``).
    :param env_kwargs: passed to ``gymnasium.make`` (e.g. ``load_mg``).
    """
    if episodes_per_material < 1:
        raise ValueError(f"episodes_per_material: {episodes_per_material} must be ≥ 1")
    design = ToolDesign.preset(design) if isinstance(design, str) else design
    env = gym.make(ENV_ID, design=design, fidelity=fidelity, target_mg=target_mg, **env_kwargs,
                   **({} if materials is None else {"materials": list(materials)}))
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
    env.close()
    return EvaluationResult(design.key, fidelity, errors, spilled)
