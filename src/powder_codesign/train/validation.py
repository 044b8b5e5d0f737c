"""Validation during training: every ``validate_every`` episodes the deterministic policy is scored (L, as in
the protocol) on held-out episodes of the training fidelity, the same ones every time, and the policy that
scored best is kept (Stable-Baselines3's ``EvalCallback`` with ``best_model_save_path``). It reads the policy
only, so a validated run trains exactly as one that is not.

A run's checkpoint then holds ``validation.csv`` (episode, L) and ``best_policy.pt`` (the best policy's
weights, read back with ``torch.load(weights_only=True)``).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from powder_codesign.env.task import TaskConfig
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim.config import Fidelity

#: Seed of the validation episodes: neither the protocol's default (0) nor the learning experiment's (12345),
#: so a policy is chosen on other episodes than it is evaluated on.
VALIDATION_SEED = 54321
CURVE_FILE = "validation.csv"
BEST_POLICY_FILE = "best_policy.pt"


@dataclass
class Validation:
    """A run's validations so far and the weights of the best policy.

    :param history: (episodes trained, L in mg) of every validation, in order.
    :param best_weights: the policy's ``state_dict`` at the best (lowest, the earliest of equals) validation.
    """

    history: list[tuple[int, float]] = field(default_factory=list)
    best_weights: dict[str, Any] | None = None

    @property
    def best(self) -> tuple[int, float] | None:
        """(episodes, L) of the best validation, or ``None`` before the first."""
        return min(self.history, key=lambda point: point[1]) if self.history else None

    def validate(self, model: Any, episodes: int, design: ToolDesign, fidelity: Fidelity, task: TaskConfig,
                 episodes_per_material: int) -> float:
        """Score *model*'s deterministic policy after *episodes* episodes; keep its weights if it is the best."""
        from powder_codesign.train.evaluate import evaluate

        score = evaluate(lambda obs: model.predict(obs, deterministic=True)[0], design, fidelity,
                         episodes_per_material=episodes_per_material, task=task, seed=VALIDATION_SEED).score
        best = self.best
        self.history.append((episodes, score))
        if best is None or score < best[1]:
            self.best_weights = {k: v.detach().clone() for k, v in model.policy.state_dict().items()}
        return score

    def save(self, files: Path) -> None:
        """Write the history and the best weights into a checkpoint's folder *files* (nothing before the first
        validation)."""
        if not self.history:
            return
        import torch

        text = io.StringIO()
        writer = csv.writer(text)
        writer.writerow(["episode", "score_mg"])
        writer.writerows(self.history)  # floats at full precision: a resumed run compares as a never-killed one
        (files / CURVE_FILE).write_text(text.getvalue(), encoding="utf-8")
        torch.save(self.best_weights, files / BEST_POLICY_FILE)

    @classmethod
    def load(cls, files: Path) -> Validation:
        """The validations saved in a checkpoint's folder *files* (none if it has no ``validation.csv``)."""
        history = read_history(files / CURVE_FILE)
        if not history:
            return cls()
        import torch

        return cls(history, torch.load(files / BEST_POLICY_FILE, weights_only=True, map_location="cpu"))


def read_history(path: Path) -> list[tuple[int, float]]:
    """(episodes, L) of a ``validation.csv`` (empty if there is none)."""
    if not Path(path).exists():
        return []
    with open(path, newline="") as fh:
        return [(int(r["episode"]), float(r["score_mg"])) for r in csv.DictReader(fh)]
