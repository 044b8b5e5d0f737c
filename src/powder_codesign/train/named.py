"""Learners by name: the measured best (:data:`DEFAULT_LEARNER`, the default of ``train`` and of every search
preset) and the paper's SAC, one name away (SPEC §4)."""

from __future__ import annotations

from powder_codesign.errors import InputError
from powder_codesign.train.settings import LearnerSettings

#: DroQ (SAC with dropout and layer-norm critics, 10 updates per step, 10 demonstrations) at discount 0.9,
#: validated every 30 episodes and keeping its best policy, its 3 best validations re-validated on 5 fresh
#: episodes per powder at the end (``configs/learners/droq-g09.yaml``; measured in docs/train.md).
DROQ_G09 = LearnerSettings(critic_dropout=0.01, critic_layer_norm=True, gradient_steps=10, gamma=0.9,
                           demonstration_episodes=10, learning_starts_episodes=0, validate_every=30,
                           validation_episodes=2, revalidate_best=3, revalidation_episodes=5)
#: The learners a name selects: ``droq-g09`` (the default) and ``sac`` (the paper's: SB3's SAC, α = 0.01).
LEARNERS: dict[str, LearnerSettings] = {"droq-g09": DROQ_G09, "sac": LearnerSettings()}
DEFAULT_LEARNER = "droq-g09"


def learner(name: str) -> LearnerSettings:
    """The settings of the learner called *name* (:data:`LEARNERS`)."""
    try:
        return LEARNERS[name]
    except (KeyError, TypeError):
        raise InputError(f"learner: {name!r} is not a named learner; allowed are {', '.join(LEARNERS)}") from None


def default_learner() -> LearnerSettings:
    """The measured best learner (:data:`DEFAULT_LEARNER`)."""
    return LEARNERS[DEFAULT_LEARNER]
