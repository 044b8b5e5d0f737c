"""The scripted baseline's gains tuned per design by a small search in low fidelity (issue 14), as Kadokawa
et al. tuned their PID baseline.

The search is deterministic and small: candidate 0 is the hand-chosen defaults of
:class:`~powder_codesign.train.baseline.ScriptedController`, the others the first points of a scrambled Sobol
sequence over :data:`~powder_codesign.train.baseline.GAIN_BOUNDS` (seeded, rounded to three decimals). Every
candidate is scored by :func:`~powder_codesign.train.evaluate.evaluate` on the *same* episodes (common random
numbers: differences between candidates are the gains', not the draws'), and the lowest score wins (a tie:
the earlier candidate, so the defaults keep a tie).

Held-out episodes: the search's episodes are drawn from a stream derived from its *seed*
(:func:`episode_seed`, never the stream of an evaluation seed), so ``evaluate(..., seed=0)`` — the CLI's
default protocol — scores the tuned controller on episodes the search never saw.

No local refinement: a candidate's score rests on a few episodes (eight by default), so points close around
the best would mostly fit those episodes' noise; a larger *candidates* (the Sobol sequence extends: a file
resumes to more) or more episodes per material is the better use of the same time.

Resumable: with ``checkpoint=PATH`` the partial result is written (atomically) after every candidate, and a
tuning started again with the same settings skips the candidates the file already holds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from powder_codesign.env.task import TaskConfig
from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim.config import Fidelity
from powder_codesign.train.baseline import GAIN_BOUNDS, ScriptedController
from powder_codesign.train.evaluate import evaluate
from powder_codesign.utils import checks
from powder_codesign.utils.io import atomic_write_json, read_json

#: The search's size by default: candidates (the defaults included) and episodes per material for each.
DEFAULT_CANDIDATES = 24
DEFAULT_EPISODES_PER_MATERIAL = 2
#: Decimals the sampled gains are rounded to (a file and ``--gains`` pairs then read as they are).
DECIMALS = 3
#: The sampler, recorded in every file (a file from another sampler is not resumed).
SAMPLER = "sobol-scrambled"


def _streams(seed: int) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    """The search's two independent streams: the Sobol scramble's and the episodes'."""
    sample, episodes = np.random.SeedSequence(seed).spawn(2)
    return sample, episodes


def episode_seed(seed: int) -> int:
    """The ``evaluate(seed=...)`` of a tuning with *seed*: a number drawn from a child stream of *seed*, not
    *seed* itself, so no tuning scores its candidates on the episodes of an evaluation with a small seed
    (0 by default)."""
    return int(_streams(seed)[1].generate_state(1)[0])


def candidate_gains(n: int, seed: int = 0) -> list[dict[str, float]]:
    """The first *n* candidates of a tuning with *seed*: the default gains, then the scrambled Sobol points
    over :data:`GAIN_BOUNDS` (the first *n* are the same whatever larger *n* is asked for)."""
    from scipy.stats import qmc

    gains = [ScriptedController().gains][:n]
    if n > 1:
        names = list(GAIN_BOUNDS)
        sampler = qmc.Sobol(len(names), scramble=True, seed=np.random.default_rng(_streams(seed)[0]))
        points = sampler.random_base2(int(np.ceil(np.log2(n - 1))))[: n - 1]  # a power of two: no warning
        low, high = np.array([GAIN_BOUNDS[k] for k in names]).T
        for point in qmc.scale(points, low, high):
            gains.append({k: round(float(v), DECIMALS) for k, v in zip(names, point)})
    return gains


@dataclass(frozen=True)
class ScoredCandidate:
    """One candidate's gains and its final errors (mg) per material and episode on the tuning's episodes."""

    gains: dict[str, float]
    score_mg: float
    errors: dict[str, list[float]]

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class BaselineTuning:
    """A tuning of the scripted baseline for one design: its settings and every candidate scored so far.

    :param design: the design's key.
    :param task: the task's plain form (:meth:`TaskConfig.to_dict`).
    :param candidates: how many candidates the search scores (the defaults included).
    :param episodes_per_material: episodes per material scoring each candidate.
    :param seed: the search's seed (the Sobol scramble and the episodes).
    :param episode_seed: the ``evaluate`` seed of the episodes (:func:`episode_seed` of *seed*).
    :param bounds: the search box (:data:`GAIN_BOUNDS` when it ran).
    :param scored: the candidates scored, in order (all of them once :attr:`complete`).
    """

    design: str
    fidelity: str
    task: dict[str, Any]
    candidates: int
    episodes_per_material: int
    seed: int
    episode_seed: int
    bounds: dict[str, list[float]]
    sampler: str = SAMPLER
    scored: tuple[ScoredCandidate, ...] = ()

    @property
    def complete(self) -> bool:
        return len(self.scored) >= self.candidates

    @property
    def episodes_per_candidate(self) -> int:
        return self.episodes_per_material * len(self.task["materials"])

    @property
    def episodes(self) -> int:
        """Episodes the whole search takes."""
        return self.candidates * self.episodes_per_candidate

    @property
    def best_index(self) -> int | None:
        """The candidate with the lowest score (the first of equal ones); ``None`` before any is scored."""
        if not self.scored:
            return None
        return int(np.argmin([c.score_mg for c in self.scored]))  # argmin: the first minimum

    @property
    def best_gains(self) -> dict[str, float] | None:
        return None if self.best_index is None else dict(self.scored[self.best_index].gains)

    @property
    def best_score_mg(self) -> float | None:
        return None if self.best_index is None else self.scored[self.best_index].score_mg

    @property
    def default_score_mg(self) -> float | None:
        """The untuned (default) gains' score on the same episodes: candidate 0's."""
        return self.scored[0].score_mg if self.scored else None

    def settings(self) -> dict[str, Any]:
        """What must agree for a file to be resumed (all but :attr:`candidates`, which may grow, and what
        follows from the seed)."""
        return {"design": self.design, "fidelity": self.fidelity, "task": self.task,
                "episodes_per_material": self.episodes_per_material, "seed": self.seed, "bounds": self.bounds,
                "sampler": self.sampler}

    def controller(self) -> ScriptedController:
        """The tuned controller (the best candidate's gains); the search must be complete."""
        if not self.complete:
            raise InputError(f"tuning of {self.design}: only {len(self.scored)} of {self.candidates} candidates "
                             "are scored; finish it first (tune_baseline with the same settings and checkpoint, or "
                             "'powder-codesign tune-baseline' again)")
        return ScriptedController.from_dict(self.best_gains or {})

    # ---------------------------------------------------------------------------------- files
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types; the derived summary (``best_*``, ``default_score_mg``, ``complete``) too."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["scored"] = [c.to_dict() for c in self.scored]
        d.update(best_index=self.best_index, best_gains=self.best_gains, best_score_mg=self.best_score_mg,
                 default_score_mg=self.default_score_mg, complete=self.complete)
        return d

    @classmethod
    def from_dict(cls, data: Any, section: str = "tuning") -> BaselineTuning:
        """From :meth:`to_dict`'s form (the derived summary is recomputed, not read)."""
        if not isinstance(data, Mapping):
            raise InputError(f"{section}: expected a mapping, got {type(data).__name__}")
        fields = {f.name for f in dataclasses.fields(cls)}
        derived = {"best_index", "best_gains", "best_score_mg", "default_score_mg", "complete"}
        unknown = set(data) - fields - derived
        missing = fields - {"sampler", "scored"} - set(data)
        if unknown or missing:
            raise InputError(f"{section}: not a baseline tuning (unknown field(s) {sorted(unknown)}, missing "
                             f"field(s) {sorted(missing)})")
        values = {k: v for k, v in data.items() if k in fields}
        try:
            scored = []
            for i, c in enumerate(values.get("scored", [])):
                gains = ScriptedController.from_dict(c["gains"], f"{section}: scored[{i}].gains").gains
                errors = {str(m): [float(e) for e in v] for m, v in c["errors"].items()}
                scored.append(ScoredCandidate(gains, float(c["score_mg"]), errors))
            values["scored"] = tuple(scored)
            values["task"] = TaskConfig.from_dict(values["task"], f"{section}: task").to_dict()
            for name in ("candidates", "episodes_per_material", "seed", "episode_seed"):
                if isinstance(values[name], bool) or not isinstance(values[name], int) or values[name] < 0:
                    raise InputError(f"{section}: {name}: {values[name]!r} must be an integer ≥ 0")
            values["fidelity"] = Fidelity.parse(values["fidelity"], f"{section}: fidelity").value
        except (KeyError, TypeError, AttributeError) as exc:
            raise InputError(f"{section}: not a baseline tuning ({type(exc).__name__}: {exc})") from None
        return cls(**values)

    def save(self, path: str | Path) -> Path:
        """Write the tuning as JSON, atomically (a crash leaves the previous file whole)."""
        return atomic_write_json(Path(path), self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> BaselineTuning:
        """Read a file :meth:`save` wrote; a missing, unreadable or malformed file is an :class:`InputError`
        naming it."""
        return cls.from_dict(read_json(path, "a baseline tuning"), str(path))


def _differences(old: Mapping[str, Any], new: Mapping[str, Any], prefix: str = "") -> list[str]:
    """``name old -> new`` for every setting that differs (a task's fields one by one)."""
    found = []
    for name in sorted(set(old) | set(new)):
        a, b = old.get(name), new.get(name)
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            found += _differences(a, b, f"{prefix}{name}.")
        elif a != b:
            found.append(f"{prefix}{name} {a!r} -> {b!r}")
    return found


def _resume(planned: BaselineTuning, path: Path) -> BaselineTuning:
    """*planned* with the candidates the file at *path* already scored; an :class:`InputError` if the file's
    settings are not *planned*'s."""
    found = BaselineTuning.load(path)
    differ = _differences(found.settings(), planned.settings())
    if differ:
        raise InputError(f"{path}: a tuning with other settings ({'; '.join(differ)}); give the same settings "
                         "or another output")
    if len(found.scored) > planned.candidates:
        raise InputError(f"{path}: candidates: the file holds {len(found.scored)} scored, more than the "
                         f"{planned.candidates} asked for; ask for at least {len(found.scored)}")
    if (found.episode_seed != planned.episode_seed
            or [c.gains for c in found.scored] != candidate_gains(len(found.scored), planned.seed)):
        raise InputError(f"{path}: its candidates are not this search's (another sampler version?); start a "
                         "fresh file")
    return dataclasses.replace(planned, scored=found.scored)


def tune_baseline(design: ToolDesign | str, *, task: TaskConfig | None = None,
                  fidelity: str | Fidelity = Fidelity.LOW, candidates: int = DEFAULT_CANDIDATES,
                  episodes_per_material: int = DEFAULT_EPISODES_PER_MATERIAL, seed: int = 0,
                  progress: Callable[[int], None] | None = None,
                  checkpoint: str | Path | None = None) -> BaselineTuning:
    """Tune the scripted controller's three gains for *design* (see the module's description).

    It costs ``candidates × episodes_per_material × len(task.materials)`` episodes (192 by default).

    :param task: the task (default: the default :class:`TaskConfig`).
    :param candidates: candidates scored, the defaults included (the Sobol points: ``candidates − 1``).
    :param episodes_per_material: episodes per material scoring each candidate.
    :param seed: the search's seed: the Sobol scramble and, through :func:`episode_seed`, the episodes.
    :param progress: called with the number of episodes done (resumed ones included) after each episode.
    :param checkpoint: a JSON file written after every candidate; one there already is resumed (its settings
        must be these; *candidates* may be larger than its).
    """
    checks.count(candidates, "candidates", checks.MAX_REPEATS)
    checks.count(episodes_per_material, "episodes_per_material", checks.MAX_REPEATS)
    checks.seed(seed)
    design = ToolDesign.preset(design) if isinstance(design, str) else design
    task = task or TaskConfig()
    tuning = BaselineTuning(design.key, Fidelity.parse(fidelity).value, task.to_dict(), int(candidates),
                            int(episodes_per_material), int(seed), episode_seed(int(seed)),
                            {k: list(v) for k, v in GAIN_BOUNDS.items()})
    if checkpoint is not None and Path(checkpoint).exists():
        tuning = _resume(tuning, Path(checkpoint))
    done = len(tuning.scored) * tuning.episodes_per_candidate
    if progress is not None and done:
        progress(done)
    for gains in candidate_gains(tuning.candidates, tuning.seed)[len(tuning.scored):]:
        on_episode = None if progress is None else (lambda n, before=done: progress(before + n))
        result = evaluate(ScriptedController.from_dict(gains), design, tuning.fidelity,
                          episodes_per_material=tuning.episodes_per_material, task=task, seed=tuning.episode_seed,
                          progress=on_episode)
        scored = ScoredCandidate(gains, result.score, result.errors)
        tuning = dataclasses.replace(tuning, scored=(*tuning.scored, scored))
        done += tuning.episodes_per_candidate
        if checkpoint is not None:
            tuning.save(checkpoint)
    return tuning
