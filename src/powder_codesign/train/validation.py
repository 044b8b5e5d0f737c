"""Validation during training: every ``validate_every`` episodes the deterministic policy is scored (L, as in
the protocol) on held-out episodes of the training fidelity, the same ones every time, and the policy that
scored best is kept (Stable-Baselines3's ``EvalCallback`` with ``best_model_save_path``). It reads the policy
only, so a validated run trains exactly as one that is not.

The best of many validations on a few episodes is chosen partly for its luck (issue 14: three of four later
picks evaluated worse). With ``revalidate_best`` = k ≥ 2 the run keeps the k best validated policies
(candidates) and, when it reaches its budget, scores each candidate on ``revalidation_episodes`` *fresh*
episodes per material (seed :data:`REVALIDATION_SEED`, the same episodes for every candidate, so their
differences are the policies'); the candidate with the lowest re-validation L is the run's policy. Fresh
episodes remove the selection's luck from the final pick; a candidate keeps its re-validation, so a run
resumed to a larger budget re-validates only its new candidates and picks as one trained there at once.

A run's checkpoint then holds ``validation.csv`` (episode, L), ``best_policy.pt`` (the run's policy: the best
validated, or the re-validated pick; read back with ``torch.load(weights_only=True)``) and, with
``revalidate_best``, ``candidates.pt`` (the candidates' weights) and ``revalidation.csv`` (episode, L).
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
#: Seed of the re-validation episodes: other episodes again than the validations' and the evaluations'.
REVALIDATION_SEED = 97531
CURVE_FILE = "validation.csv"
BEST_POLICY_FILE = "best_policy.pt"
CANDIDATES_FILE = "candidates.pt"
REVALIDATION_FILE = "revalidation.csv"

Weights = dict[str, Any]


def _score(model_or_policy: Any, design: ToolDesign, fidelity: Fidelity, task: TaskConfig, episodes: int,
           seed: int) -> float:
    from powder_codesign.train.evaluate import evaluate

    return evaluate(lambda obs: model_or_policy.predict(obs, deterministic=True)[0], design, fidelity,
                    episodes_per_material=episodes, task=task, seed=seed).score


@dataclass
class Validation:
    """A run's validations so far, its candidates and the weights of its policy.

    :param history: (episodes trained, L in mg) of every validation, in order.
    :param best_weights: the run's policy's ``state_dict``: the best validated (lowest L, the earliest of
        equals), or after a re-validation the candidate it picked.
    :param candidates: episode → weights of the best validated policies kept for re-validation.
    :param revalidated: episode → re-validation L of the candidates re-validated so far.
    """

    history: list[tuple[int, float]] = field(default_factory=list)
    best_weights: Weights | None = None
    candidates: dict[int, Weights] = field(default_factory=dict)
    revalidated: dict[int, float] = field(default_factory=dict)

    @property
    def best(self) -> tuple[int, float] | None:
        """(episodes, L) of the best validation, or ``None`` before the first."""
        return min(self.history, key=lambda point: point[1]) if self.history else None

    @property
    def picked(self) -> tuple[int, float] | None:
        """(episodes, re-validation L) of the candidate the last re-validation picked, or ``None``."""
        if not self.revalidated or set(self.revalidated) != set(self.candidates):
            return None
        return min(sorted(self.revalidated.items()), key=lambda point: point[1])

    def validate(self, model: Any, episodes: int, design: ToolDesign, fidelity: Fidelity, task: TaskConfig,
                 episodes_per_material: int, keep: int = 0) -> float:
        """Score *model*'s deterministic policy after *episodes* episodes; keep its weights if it is the best,
        and among the *keep* best candidates (re-validated at the end) if *keep* ≥ 2."""
        score = _score(model, design, fidelity, task, episodes_per_material, VALIDATION_SEED)
        best = self.best
        self.history.append((episodes, score))
        weights = None
        if best is None or score < best[1]:
            weights = {k: v.detach().clone() for k, v in model.policy.state_dict().items()}
            self.best_weights = weights
        if keep >= 2:
            self.candidates[episodes] = weights or {k: v.detach().clone() for k, v in model.policy.state_dict().items()}
            scores = dict(self.history)
            ranked = sorted(self.candidates, key=lambda e: (scores[e], e))  # the earliest of equals first
            for dropped in ranked[keep:]:
                del self.candidates[dropped]
                self.revalidated.pop(dropped, None)
        return score

    def revalidate(self, policy: Any, design: ToolDesign, fidelity: Fidelity, task: TaskConfig,
                   episodes_per_material: int, log: Any = None) -> tuple[int, float] | None:
        """Score every candidate not re-validated yet on the fresh re-validation episodes, with *policy* (an SB3
        policy of the run's shape, loaded with each candidate's weights in turn), and make the lowest the run's
        policy. Nothing to do with fewer than two candidates. Returns :attr:`picked`."""
        if len(self.candidates) < 2:
            return None
        saved = {k: v.detach().clone() for k, v in policy.state_dict().items()}
        try:
            for episode in sorted(set(self.candidates) - set(self.revalidated)):
                policy.load_state_dict(self.candidates[episode])
                self.revalidated[episode] = _score(policy, design, fidelity, task, episodes_per_material,
                                                   REVALIDATION_SEED)
                if log is not None:
                    log(episode, self.revalidated[episode])
        finally:
            policy.load_state_dict(saved)
        picked = self.picked
        assert picked is not None
        self.best_weights = self.candidates[picked[0]]
        return picked

    def save(self, files: Path) -> None:
        """Write the history, the run's policy and the candidates into a checkpoint's folder *files* (nothing
        before the first validation)."""
        if not self.history:
            return
        import torch

        (files / CURVE_FILE).write_text(_csv(self.history), encoding="utf-8")
        torch.save(self.best_weights, files / BEST_POLICY_FILE)
        if self.candidates:
            torch.save({str(e): w for e, w in self.candidates.items()}, files / CANDIDATES_FILE)
            (files / REVALIDATION_FILE).write_text(_csv(sorted(self.revalidated.items())), encoding="utf-8")

    @classmethod
    def load(cls, files: Path) -> Validation:
        """The validations saved in a checkpoint's folder *files* (none if it has no ``validation.csv``)."""
        history = read_history(files / CURVE_FILE)
        if not history:
            return cls()
        import torch

        def read(name: str) -> Any:
            return torch.load(files / name, weights_only=True, map_location="cpu")

        candidates = {int(e): w for e, w in read(CANDIDATES_FILE).items()} if (files / CANDIDATES_FILE).exists() \
            else {}
        return cls(history, read(BEST_POLICY_FILE), candidates, dict(read_history(files / REVALIDATION_FILE)))


def _csv(rows: list[tuple[int, float]]) -> str:
    text = io.StringIO()
    writer = csv.writer(text)
    writer.writerow(["episode", "score_mg"])
    writer.writerows(rows)  # floats at full precision: a resumed run compares as a never-killed one
    return text.getvalue()


def read_history(path: Path) -> list[tuple[int, float]]:
    """(episodes, L) of a ``validation.csv`` or ``revalidation.csv`` (empty if there is none)."""
    if not Path(path).exists():
        return []
    with open(path, newline="") as fh:
        return [(int(r["episode"]), float(r["score_mg"])) for r in csv.DictReader(fh)]
