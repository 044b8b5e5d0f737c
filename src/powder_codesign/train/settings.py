"""The learner's settings: which off-policy algorithm trains the policy and its hyperparameters (SPEC §4)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from powder_codesign.errors import InputError
from powder_codesign.utils.config import from_mapping, read_file

#: The algorithms a run can train with: SAC (Stable-Baselines3, the paper's), TQC and CrossQ (sb3-contrib).
ALGORITHMS = ("sac", "tqc", "crossq")
#: Settings that fix the networks' shape: a warm start copies networks across runs that share them.
SHAPE_FIELDS = ("algorithm", "net_arch", "n_critics", "n_quantiles", "critic_dropout", "critic_layer_norm")

#: The largest values the settings may take: beyond them a run diverges (a learning rate above 1 turns the
#: networks to NaN within a few updates) or cannot be held in memory; they are input errors, not runs.
UPPER_BOUNDS: dict[str, float] = {"learning_rate": 1.0, "ent_coef": 100.0, "net_arch": 4096, "batch_size": 65536,
                                  "gradient_steps": 1000, "n_critics": 100, "n_quantiles": 1000, "n_envs": 64,
                                  "torch_threads": 256}


@dataclass(frozen=True)
class LearnerSettings:
    """The learning algorithm and its hyperparameters (Stable-Baselines3 names; defaults are SB3's except where
    noted: the entropy coefficient and the random-action start).

    :param algorithm: ``sac`` (the paper's), ``tqc`` (truncated quantile critics, Kuznetsov et al. 2020) or
        ``crossq`` (batch-normalised critics without target networks, Bhatt et al. 2024); SAC with
        ``critic_dropout`` and ``critic_layer_norm`` is DroQ (Hiraoka et al. 2022).
    :param net_arch: hidden layers of actor and critics.
    :param learning_rate: Adam step size.
    :param batch_size: minibatch size.
    :param gradient_steps: gradient steps per environment step (per step of all environments together).
    :param learning_starts_episodes: random-action episodes before learning starts (SB3: 100 steps).
    :param gamma: discount.
    :param tau: target-network averaging (not used by CrossQ, which has no target networks).
    :param ent_coef: entropy coefficient α: a number (fixed) or ``"auto"`` (learnt; ``"auto_0.1"`` starts
        it at 0.1), as in SB3. Default 0.01, not SB3's ``"auto"``: with a learnt α the returns (at most 1
        per episode) are dwarfed by the entropy bonus, and the policy learns to stay level, where its
        pitch actions are clipped and cost nothing, and dispense nothing (measured: Q ≈ 6.7 at the start
        state after 100 episodes; with α = 0.01, Q ≈ 0.9 and the policy doses; scripts/learning_run.py).
    :param target_entropy: the entropy the learnt α aims at: ``"auto"`` (−2, SB3's −dim(A)) or a number.
    :param critic_dropout: dropout after each hidden layer of the critics (SAC only; DroQ uses 0.01).
    :param critic_layer_norm: layer normalisation after each hidden layer of the critics (SAC only; DroQ).
    :param n_quantiles: quantiles per critic (TQC only).
    :param top_quantiles_to_drop: quantiles dropped per critic from the target (TQC only).
    :param n_critics: critic networks (SB3's 2; TQC's paper uses 5).
    :param demonstration_episodes: episodes of the scripted baseline that fill a fresh run's replay buffer
        before it learns (:mod:`~powder_codesign.train.demonstrations`: on the twin random actions never dose);
        they count towards the budget. A multiple of ``n_envs``.
    :param demonstration_noise: standard deviation of the Gaussian noise on the demonstrations' actions.
    :param n_envs: environments stepped together, each in its own process when more than one (SB3's
        ``SubprocVecEnv``; a run is reproducible for a given count, but runs with different counts differ).
        The checkpoint interval and the budget must be multiples of it.
    :param torch_threads: PyTorch CPU threads (1: reproducible and, at these sizes, fastest).
    :param validate_every: episodes between validations of the deterministic policy on held-out episodes of
        the training fidelity (:mod:`~powder_codesign.train.validation`; 0: none). The run then keeps the best
        validated policy, and its controller, export and warm starts use that one; training is unchanged.
        A multiple of ``n_envs``.
    :param validation_episodes: validation episodes per material (the same episodes at every validation).
    :param revalidate_best: k ≥ 2: keep the k best validated policies and, when the run reaches its budget,
        re-validate them on fresh episodes; the best of those is the run's policy
        (:mod:`~powder_codesign.train.validation`). 0 or 1: the best validated policy, as validated.
    :param revalidation_episodes: re-validation episodes per material (the same for every candidate).
    """

    algorithm: str = "sac"
    net_arch: tuple[int, ...] = (256, 256)
    learning_rate: float = 3e-4
    batch_size: int = 256
    gradient_steps: int = 1
    learning_starts_episodes: int = 10
    gamma: float = 0.99
    tau: float = 0.005
    ent_coef: float | str = 0.01
    target_entropy: float | str = "auto"
    critic_dropout: float = 0.0
    critic_layer_norm: bool = False
    n_quantiles: int = 25
    top_quantiles_to_drop: int = 2
    n_critics: int = 2
    demonstration_episodes: int = 0
    demonstration_noise: float = 0.2
    n_envs: int = 1
    torch_threads: int = 1
    validate_every: int = 0
    validation_episodes: int = 2
    revalidate_best: int = 0
    revalidation_episodes: int = 5

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise InputError(f"algorithm: {self.algorithm!r} is not known; allowed are {', '.join(ALGORITHMS)}")
        widest = UPPER_BOUNDS["net_arch"]
        if isinstance(self.net_arch, (str, bytes)) or not isinstance(self.net_arch, (list, tuple)) \
                or not self.net_arch or not all(_is_int(n) and 1 <= n <= widest for n in self.net_arch):
            raise InputError(f"net_arch: {self.net_arch!r} must be integer layer widths in [1, {widest}], e.g. "
                             "(256, 256)")
        object.__setattr__(self, "net_arch", tuple(int(n) for n in self.net_arch))
        for name in ("batch_size", "gradient_steps", "torch_threads", "learning_starts_episodes", "n_quantiles",
                     "top_quantiles_to_drop", "n_critics", "n_envs", "demonstration_episodes", "validate_every",
                     "validation_episodes", "revalidate_best", "revalidation_episodes"):
            value = getattr(self, name)
            low = 0 if name in ("learning_starts_episodes", "top_quantiles_to_drop", "demonstration_episodes",
                                "validate_every", "revalidate_best") else 1
            high = UPPER_BOUNDS.get(name, math.inf)
            if not (_is_int(value) and low <= value <= high):
                raise InputError(f"{name}: {value!r} must be an integer ≥ {low}"
                                 + ("" if high == math.inf else f" and ≤ {high}"))
        if self.top_quantiles_to_drop >= self.n_quantiles:
            raise InputError(f"top_quantiles_to_drop: {self.top_quantiles_to_drop} must be below n_quantiles "
                             f"({self.n_quantiles})")
        for name, low, high in (("learning_rate", 0.0, UPPER_BOUNDS["learning_rate"]), ("gamma", 0.0, 1.0),
                                ("tau", 0.0, 1.0)):
            value = getattr(self, name)
            if not (_is_number(value) and low < value <= high and math.isfinite(value)):
                raise InputError(f"{name}: {value!r} must be a number in ({low:g}, {high:g}]")
        if self.demonstration_episodes % self.n_envs:
            raise InputError(f"demonstration_episodes: {self.demonstration_episodes} must be a multiple of n_envs "
                             f"({self.n_envs})")
        if self.validate_every % self.n_envs:
            raise InputError(f"validate_every: {self.validate_every} must be a multiple of n_envs ({self.n_envs})")
        if not (_is_number(self.demonstration_noise) and 0.0 <= self.demonstration_noise < math.inf):
            raise InputError(f"demonstration_noise: {self.demonstration_noise!r} must be a finite number ≥ 0")
        if not (_is_number(self.critic_dropout) and 0.0 <= self.critic_dropout < 1.0):
            raise InputError(f"critic_dropout: {self.critic_dropout!r} must be a number in [0, 1)")
        if not isinstance(self.critic_layer_norm, (bool, np.bool_)):
            raise InputError(f"critic_layer_norm: {self.critic_layer_norm!r} must be true or false")
        if self.algorithm != "sac" and (self.critic_dropout > 0 or self.critic_layer_norm):
            raise InputError(f"critic_dropout, critic_layer_norm: only for algorithm 'sac' (DroQ), not "
                             f"{self.algorithm!r}")
        if isinstance(self.ent_coef, str):
            head, _, start = self.ent_coef.partition("_")
            if head != "auto" or (start and not _is_positive_number(start)):
                raise InputError(f"ent_coef: {self.ent_coef!r} must be a positive number, 'auto' or 'auto_<start>'")
        elif not (_is_number(self.ent_coef) and 0 < self.ent_coef <= UPPER_BOUNDS["ent_coef"]):
            raise InputError(f"ent_coef: {self.ent_coef!r} must be a positive number ≤ {UPPER_BOUNDS['ent_coef']:g}, "
                             f"'auto' or 'auto_<start>'")
        if isinstance(self.target_entropy, str):
            if self.target_entropy != "auto":
                raise InputError(f"target_entropy: {self.target_entropy!r} must be a finite number or 'auto'")
        elif not (_is_number(self.target_entropy) and math.isfinite(self.target_entropy)):
            raise InputError(f"target_entropy: {self.target_entropy!r} must be a finite number or 'auto'")

    def shape_differences(self, other: LearnerSettings) -> list[str]:
        """The settings (of :data:`SHAPE_FIELDS`) in which *other*'s networks differ from these: a warm start
        copies networks, so it needs none."""
        return [name for name in SHAPE_FIELDS if getattr(other, name) != getattr(self, name)]

    @property
    def label(self) -> str:
        """A short name for tables and plots: the algorithm (``droq`` for SAC with DroQ's critics), the
        widths, the gradient steps and the demonstrations, e.g. ``tqc 256x256 g4 d10``."""
        name = "droq" if self.algorithm == "sac" and (self.critic_dropout > 0 or self.critic_layer_norm) \
            else self.algorithm
        demos = f" d{self.demonstration_episodes}" if self.demonstration_episodes else ""
        return f"{name} {'x'.join(map(str, self.net_arch))} g{self.gradient_steps}{demos}"

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None, section: str = "learner") -> LearnerSettings:
        """From a plain mapping (a configuration file's section; lists become tuples, unknown names are errors)."""
        data = dict(data or {})
        if isinstance(data.get("net_arch"), list):
            data["net_arch"] = tuple(data["net_arch"])
        return from_mapping(cls, data, section)

    @classmethod
    def load(cls, path: str | Path) -> LearnerSettings:
        """From a YAML or TOML file: its fields at the top level, or under a ``learner`` section."""
        data = read_file(path)
        if set(data) == {"learner"}:
            data = data["learner"]
        return cls.from_dict(data, str(path))


def field_names() -> tuple[str, ...]:
    """The settings' names, in order (for help texts)."""
    return tuple(f.name for f in fields(LearnerSettings))


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)


def _is_positive_number(text: str) -> bool:
    try:
        return 0 < float(text) < math.inf
    except ValueError:
        return False
