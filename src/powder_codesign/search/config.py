"""Search configuration (SPEC §5): budgets, seeds, similarity, evaluation, environment and learner settings.

Loaded from YAML or TOML; unknown keys are errors. Presets: ``demo`` (minutes on a laptop), ``paper``
(the paper's settings, §5.2) and ``scaled`` (the paper's protocol with budgets scaled to the learner, §5.4).
Every preset trains the measured best learner (:data:`~powder_codesign.train.named.DEFAULT_LEARNER`).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from powder_codesign.env.task import IN_DISTRIBUTION, TaskConfig
from powder_codesign.errors import InputError
from powder_codesign.morphology.similarity import check_weights
from powder_codesign.sim.config import FIDELITY_NAMES, Fidelity, SimConfig
from powder_codesign.train.named import DROQ_G09, default_learner
from powder_codesign.train.settings import LearnerSettings
from powder_codesign.utils import checks
from powder_codesign.utils.config import read_file

FIDELITIES = FIDELITY_NAMES
#: Keys of files written before the task was one mapping: folded into ``task``.
TASK_KEYS = ("target_mg", "load_mg", "materials")
PRESET_NAMES = ("demo", "paper", "scaled")
# Fields that may change when a run is resumed (they do not change what a trial computes: a resumed training
# run continues the same random streams, so the checkpoint interval does not change its episodes).
RESUMABLE_FIELDS = frozenset({"total_episodes", "workers", "checkpoint_every"})
#: Fields a grid does not use (it never warm-starts from a donor): a grid run resumes whatever they are.
GRID_UNUSED_FIELDS = frozenset({"use_similarity", "sigma", "phi", "donor_buffer"})
#: Fields added since run folders were first written, with the value a run file without them was run with
#: (before ``donor_buffer``, a similarity warm start began with a fresh replay buffer).
RUN_FILE_DEFAULTS: dict[str, Any] = {"donor_buffer": False}
#: The integer fields and their allowed ranges (the upper bounds: :mod:`powder_codesign.utils.checks`' counts;
#: seeds and rungs per trial at most 100, SMAC's random challengers at most a million).
COUNT_BOUNDS: dict[str, tuple[int, int]] = {
    "b_min": (1, checks.MAX_EPISODES), "b_max": (1, checks.MAX_EPISODES), "eta": (2, 100), "n_seeds": (1, 100),
    "total_episodes": (1, checks.MAX_EPISODES), "eval_episodes": (1, checks.MAX_REPEATS),
    "workers": (1, checks.MAX_WORKERS), "checkpoint_every": (1, checks.MAX_EPISODES),
    "min_trials": (1, checks.MAX_REPEATS), "retrain_after": (1, checks.MAX_REPEATS), "challengers": (1, 1_000_000),
    "grid_seeds": (1, 100), "n_initial": (1, checks.MAX_REPEATS), "grid_budget": (1, checks.MAX_EPISODES),
}
#: Integer fields that may be ``None`` (their default is derived).
OPTIONAL_COUNTS = frozenset({"n_initial", "grid_budget"})


def _tuple(value: Any, name: str, kind: type | tuple[type, ...]) -> tuple | None:
    """*value* (a list) as a tuple of *kind* items, ``None`` kept; anything else is a ``ValueError``."""
    if value is None:
        return None
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, kind) and not isinstance(v, bool)
                                                       for v in value):
        what = "numbers" if kind == (int, float) else "names"
        raise InputError(f"{name}: {value!r} must be a list of {what}")
    return tuple(value)


@dataclass(frozen=True)
class SearchConfig:
    """Settings of a grid search and a (similarity-)BOHB search.

    :param b_min: smallest training budget of a Hyperband rung, in episodes.
    :param b_max: largest training budget, in episodes.
    :param eta: successive-halving proportion η.
    :param n_seeds: learner seeds trained per configuration inside one trial (the cost is their mean score).
    :param total_episodes: episodes (every seed counted) after which the search ends.
    :param use_similarity: similarity-accelerated BOHB (paper Algorithm 1).
    :param sigma: similarity threshold σ for a warm start.
    :param phi: fraction φ of the budget trained after a warm start.
    :param similarity_weights: α, β, γ of the similarity (§1.1).
    :param eval_episodes: evaluation episodes per material.
    :param fidelity: fidelity of training and of the search's evaluations (a fidelity name,
        :data:`~powder_codesign.sim.config.FIDELITY_NAMES`; :attr:`sim_config` gives its solver settings).
    :param task: the weighing task every design is trained and evaluated on (:class:`TaskConfig`; in a
        file, a mapping of its fields: ``task: {target_mg: 15, materials: [sand, salt]}``; the older
        top-level ``target_mg``, ``load_mg`` and ``materials`` keys are read into it).
    :param learner: the inner loop's algorithm and hyperparameters (:class:`LearnerSettings`; default the
        measured best, ``droq-g09``; files written before it was named so call it ``sac``).
    :param seed: seed of the optimiser (learner seeds are ``seed … seed + n_seeds − 1``, evaluations use it too).
    :param workers: trials in flight: 1 runs them one after another in this process, N > 1 on N local Dask
        worker processes (one thread each); with a Dask scheduler it must stay 1.
    :param checkpoint_every: episodes between training checkpoints.
    :param min_trials: observations a budget needs before SMAC's surrogate is trained on it.
    :param retrain_after: configurations SMAC proposes before retraining the surrogate.
    :param challengers: random challengers of SMAC's acquisition maximiser.
    :param n_initial: SMAC's initial random design size (``None``: SMAC's default, 10 per hyperparameter).
    :param grid_budget: training budget of each grid design (``None``: ``b_max``).
    :param grid_seeds: seeds per grid design.
    :param grid_fidelities: fidelities the grid is evaluated in.
    :param grid_warm_start: give the grid's results to BOHB as warm-start points.
    :param base_policy: trained policies that start every trial without a similar donor instead of random
        networks (:mod:`~powder_codesign.search.base_policy`): a shipped policy's name or a folder of training
        runs (``<dir>/<design key>/seed-<n>``) of the learner's network shape; ``None``: from scratch.
    :param donor_buffer: a similarity warm start also takes the donor's replay buffer (its transitions, of its
        own design), as a base policy does; ``False``: a fresh buffer, as Algorithm 1 (the default learner's
        ten updates per step on a buffer of a few transitions undo the donor's policy: docs/search.md).
    """

    b_min: int = 330
    b_max: int = 3000
    eta: int = 3
    n_seeds: int = 2
    total_episodes: int = 200_000
    use_similarity: bool = False
    sigma: float = 0.85
    phi: float = 0.33
    similarity_weights: tuple[float, float, float] = (0.5, 0.3, 0.2)
    eval_episodes: int = 10
    fidelity: str = Fidelity.LOW.value
    task: TaskConfig = field(default_factory=TaskConfig)
    learner: LearnerSettings = field(default_factory=default_learner)
    seed: int = 0
    workers: int = 1
    checkpoint_every: int = 5
    min_trials: int = 8
    retrain_after: int = 8
    challengers: int = 10_000
    n_initial: int | None = 16
    grid_budget: int | None = None
    grid_seeds: int = 3
    grid_fidelities: tuple[str, ...] = FIDELITY_NAMES
    grid_warm_start: bool = True
    base_policy: str | None = None
    donor_buffer: bool = True

    def __post_init__(self) -> None:
        if isinstance(self.task, dict):
            object.__setattr__(self, "task", TaskConfig.from_dict(self.task))
        if not isinstance(self.task, TaskConfig):
            raise InputError(f"task: {self.task!r} must be a mapping of the task's fields")
        for name in ("similarity_weights", "grid_fidelities"):
            if getattr(self, name) is None:
                raise InputError(f"{name}: None is not allowed; give a list")
        weights = _tuple(self.similarity_weights, "similarity_weights", (int, float))
        object.__setattr__(self, "similarity_weights", tuple(float(w) for w in weights))  # type: ignore[union-attr]
        object.__setattr__(self, "grid_fidelities", _tuple(self.grid_fidelities, "grid_fidelities", str))
        if isinstance(self.learner, dict):
            object.__setattr__(self, "learner", LearnerSettings.from_dict(self.learner))
        if self.learner.n_envs != 1:
            raise InputError(f"learner.n_envs: {self.learner.n_envs} is not allowed in a search, which runs its "
                             f"trials side by side instead (workers); allowed is 1")
        for name, (low, high) in COUNT_BOUNDS.items():
            if getattr(self, name) is not None or name not in OPTIONAL_COUNTS:
                checks.count(getattr(self, name), name, high, low)
        checks.seed(self.seed, "seed", count=max(self.n_seeds, self.grid_seeds))
        if self.b_max < self.b_min:
            raise InputError(f"b_max: {self.b_max} is below b_min = {self.b_min}; allowed is b_max ≥ b_min")
        for name in ("sigma", "phi"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= 1:
                raise InputError(f"{name}: {value!r} is outside the allowed range (0, 1]")
        for name in ("use_similarity", "grid_warm_start", "donor_buffer"):
            if not isinstance(getattr(self, name), bool):
                raise InputError(f"{name}: {getattr(self, name)!r} is not a boolean; allowed are true, false")
        check_weights(self.similarity_weights, "similarity_weights")
        if self.base_policy is not None and not (isinstance(self.base_policy, str) and self.base_policy.strip()):
            raise InputError(f"base_policy: {self.base_policy!r} must be a shipped policy's name or a folder, "
                             f"or null (none)")
        if self.fidelity not in FIDELITIES:
            raise InputError(f"fidelity: {self.fidelity!r} is not one of {', '.join(FIDELITIES)}")
        bad = [f for f in self.grid_fidelities if f not in FIDELITIES]
        if bad or not self.grid_fidelities:
            raise InputError(f"grid_fidelities: {list(self.grid_fidelities)!r} must be a non-empty subset of "
                             f"{', '.join(FIDELITIES)}")
        if set(self.task.materials) - set(IN_DISTRIBUTION):
            _check_materials(self.task.materials)

    # ------------------------------------------------------------------------------ derived
    @property
    def grid_episodes(self) -> int:
        """Training budget of each grid design."""
        return self.b_max if self.grid_budget is None else self.grid_budget

    @property
    def seeds(self) -> tuple[int, ...]:
        return tuple(range(self.seed, self.seed + self.n_seeds))

    @property
    def rungs(self) -> tuple[int, ...]:
        """Hyperband budgets (whole episodes) from b_min up to b_max."""
        s_max = math.floor(math.log(self.b_max / self.b_min, self.eta) + 1e-9)
        return tuple(round(self.b_max * self.eta ** (k - s_max)) for k in range(s_max + 1))

    @property
    def sim_config(self) -> SimConfig:
        """The solver settings of :attr:`fidelity`."""
        return Fidelity(self.fidelity).config

    # ------------------------------------------------------------------------------ (de)serialisation
    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        return json.loads(json.dumps(d))  # tuples → lists: the form files and run folders hold

    @classmethod
    def from_dict(cls, data: Any, section: str = "search") -> SearchConfig:
        """From a plain mapping (a configuration file); ``preset: demo|paper|scaled`` starts from a preset."""
        if not isinstance(data, dict):
            raise InputError(f"{section}: expected a mapping, got {type(data).__name__}")
        data = dict(data)
        base = preset(data.pop("preset")) if "preset" in data else cls()
        allowed = {f.name for f in fields(cls)}
        if "sac" in data and "learner" not in data:  # its name before other algorithms were offered
            data["learner"] = data.pop("sac")
        unknown = set(data) - allowed - set(TASK_KEYS)
        if unknown:
            raise InputError(f"{section}: unknown key(s) {sorted(unknown)}; allowed are {sorted(allowed | {'preset'})}")
        task = data.pop("task", {})
        if not isinstance(task, dict):
            raise InputError(f"{section}.task: expected a mapping, got {type(task).__name__}")
        task = {**{k: data.pop(k) for k in TASK_KEYS if k in data and data[k] is not None}, **task}
        for k in TASK_KEYS:
            data.pop(k, None)
        if task:
            data["task"] = TaskConfig.from_dict({**base.task.to_dict(), **task}, f"{section}.task")
        if "learner" in data:
            learner = data["learner"]
            if not isinstance(learner, dict):
                raise InputError(f"{section}.learner: expected a mapping, got {type(learner).__name__}")
            data["learner"] = LearnerSettings.from_dict({**asdict(base.learner), **learner}, f"{section}.learner")
        return replace(base, **data)

    @classmethod
    def load(cls, path: str | Path, base: str | None = None) -> SearchConfig:
        """From a YAML (``.yaml``/``.yml``) or TOML (``.toml``) file, on top of preset *base* if given."""
        data = read_file(path)
        if base is not None:
            if "preset" in data and data["preset"] != base:
                raise InputError(f"preset: {path} names preset {data['preset']!r} but {base!r} was asked for")
            data["preset"] = base
        return cls.from_dict(data, section=str(path))

    @classmethod
    def from_run_file(cls, data: Any, section: str = "run.json: config") -> SearchConfig:
        """The settings a run folder was started with: a field its file lacks takes the value it was run with
        (:data:`RUN_FILE_DEFAULTS`), not today's default."""
        return cls.from_dict({**RUN_FILE_DEFAULTS, **data} if isinstance(data, dict) else data, section)

    def differences(self, other: SearchConfig, ignore: frozenset[str] = frozenset()) -> list[str]:
        """Names of the fields in which *other* differs, except those a resume may change and *ignore*."""
        a, b = self.to_dict(), other.to_dict()
        return sorted(k for k in a if a[k] != b[k] and k not in RESUMABLE_FIELDS | ignore)


def _check_materials(materials: tuple[Any, ...]) -> None:
    """Every material must be in the library: otherwise every trial would crash and the search spend its
    budget on nothing."""
    from powder_codesign.sim.materials import load_library

    library = load_library()
    unknown = [m for m in materials if not isinstance(m, str) or m not in library]
    if unknown:
        raise InputError(f"materials: {unknown!r} not in the material library; allowed are {', '.join(library)}")




#: The shipped base policy of the demo and scaled presets (``data/base_policies``): ``droq-g09`` trained 330
#: episodes on the standard tool.
BASE_POLICY = "droq-g09-standard"
#: The learner of the presets that start their trials from :data:`BASE_POLICY`: ``droq-g09``, the shape of the
#: base, without the demonstrations a cold run starts with (every trial starts from the base or a donor instead).
BASED_LEARNER = replace(DROQ_G09, demonstration_episodes=0)
DEMO_LEARNER = BASED_LEARNER  # the name it had
DEMO_BASE_POLICY = BASE_POLICY


def preset(name: str) -> SearchConfig:
    """``demo``: similarity BOHB whose trials fine-tune the shipped base policy 1–9 episodes on the paper's
    task, two trials at a time (about ten minutes on two cores); ``paper``: SPEC §5.2 with the measured best
    learner; ``scaled``: the paper's protocol (η = 3, two seeds, grid warm start, similarity warm starts,
    resume on promotion) with rungs 30/90/270 episodes from the base policy, sized for about 2.5 h on two cores
    but measured longer: its grid alone takes about 2.7 h (docs/search.md, "The scaled preset")."""
    if name == "paper":
        return SearchConfig()
    if name == "demo":
        return SearchConfig(b_min=1, b_max=9, eta=3, n_seeds=1, total_episodes=15, use_similarity=True,
                            eval_episodes=1, learner=BASED_LEARNER, base_policy=BASE_POLICY, workers=2,
                            checkpoint_every=3, min_trials=4, challengers=1000, n_initial=6,
                            grid_seeds=1, grid_fidelities=(Fidelity.LOW.value,), grid_warm_start=False)
    if name == "scaled":
        return SearchConfig(b_min=30, b_max=270, eta=3, n_seeds=2, total_episodes=1260, use_similarity=True,
                            eval_episodes=5, learner=BASED_LEARNER, base_policy=BASE_POLICY, workers=2,
                            checkpoint_every=10, min_trials=4, n_initial=9, grid_budget=30, grid_seeds=1,
                            grid_fidelities=(Fidelity.LOW.value,), grid_warm_start=True)
    raise InputError(f"preset: {name!r} is not a search preset; allowed are {', '.join(PRESET_NAMES)}")
