"""The objective of a trial: train n seeds of a design to a budget, evaluate, return the mean error.

Planning (:meth:`Objective.plan`, which reads the registry) and running (:meth:`Objective.execute`, which
does not) are separate, so that the run can happen in another process (:mod:`powder_codesign.search.trial`).
Policies live in ``<run>/policies/<lineage>/<key>/seed-<n>`` (:class:`~powder_codesign.train.TrainingRun`;
:mod:`powder_codesign.search.layout` names every path).
A promotion to a higher budget continues the design's lineage from its checkpoint, so a configuration
promoted to b_max has trained b_max episodes per seed in all. With similarity (paper Algorithm 1, SPEC
§5.3) a design with a donor — another design trained to exactly the same budget b with S ≥ σ — starts a
new lineage from the donor's policy (and its replay buffer, ``donor_buffer``) and trains only ⌈φ·b⌉
episodes. Policies exactly at a budget are kept as snapshots (``<run>/policies/snapshots/b<b>/``) so that
donors stay at b after their own promotion.
While a trial trains a lineage's folders of a design it holds ``<run>/locks/<lineage>/<key>.lock``, so
two processes never train the same checkpoint folder at once.
"""

from __future__ import annotations

import math
import shutil
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.morphology.similarity import similarity_matrix
from powder_codesign.search.base_policy import BasePolicies
from powder_codesign.search.config import SearchConfig
from powder_codesign.search.layout import RunLayout
from powder_codesign.search.registry import Registry, TrialRecord
from powder_codesign.search.run import policy_path
from powder_codesign.train import TrainingRun, evaluate
from powder_codesign.train import checkpoint as ckpt
from powder_codesign.train.evaluate import EvaluationResult
from powder_codesign.utils.lock import exclusive
from powder_codesign.utils.log import Log, quiet, stderr_log  # noqa: F401  (re-exported for older callers)


@dataclass(frozen=True)
class Plan:
    """How a trial will train: which lineage, from how many episodes to how many, from which donor."""

    lineage: str
    start: int
    target: int
    donor: TrialRecord | None = None
    donor_similarity: float | None = None
    base: str | None = None
    base_similarity: float | None = None

    @property
    def episodes_per_seed(self) -> int:
        return self.target - self.start

    def describe(self) -> str:
        if self.donor is not None:
            return f"warm start from {self.donor.key} (S = {self.donor_similarity:.3f})"
        if self.base is not None:
            return f"episodes 0 → {self.target} from the base policy of {self.base} (S = {self.base_similarity:.3f})"
        return f"episodes {self.start} → {self.target}"


@dataclass(frozen=True)
class Outcome:
    """What running a trial gave: scores (``ok``), or why it crashed (``crashed``)."""

    status: str
    scores: dict[str, list[float]] = field(default_factory=dict)
    per_material: dict[str, dict[str, float]] = field(default_factory=dict)
    snapshot: str | None = None
    seconds: float = 0.0
    error: str | None = None
    detail: str | None = None

    @classmethod
    def crashed(cls, error: str, detail: str | None = None, seconds: float = 0.0) -> Outcome:
        """A crash; *error* is one line, *detail* (a traceback) what the log shows."""
        return cls("crashed", error=error, detail=detail, seconds=seconds)


def training_run(config: SearchConfig, root: Path, design: ToolDesign, seed: int) -> TrainingRun:
    """The training run of *design* and *seed* under *root* with the search's fidelity, task and learner."""
    return TrainingRun(root, design, seed, fidelity=config.fidelity, task=config.task, settings=config.learner,
                       checkpoint_every=config.checkpoint_every)


def evaluate_runs(runs: Sequence[TrainingRun], design: ToolDesign, config: SearchConfig, fidelity: str,
                  episodes_per_material: int, seed: int) -> list[EvaluationResult]:
    """Each run's deterministic policy on the search's task in *fidelity*, all on the episodes of *seed*."""
    return [evaluate(run.controller(), design, fidelity, episodes_per_material=episodes_per_material, task=config.task,
                     seed=seed) for run in runs]


class Objective:
    """Trains and evaluates designs for one run folder, recording every trial in its registry.

    :param config: the search settings.
    :param run_dir: the run folder.
    :param registry: the run's history; a new one on *run_dir* if ``None``.
    :param kind: the kind of record written (``trial`` or ``grid``).
    :param seeds: learner seeds (default ``config.seeds``).
    :param fidelities: evaluation fidelities; the first gives the score (default ``(config.fidelity,)``).
    :param use_similarity: warm starts per Algorithm 1 (default ``config.use_similarity``).
    :param log: progress sink (stderr by default).
    """

    def __init__(self, config: SearchConfig, run_dir: str | Path, registry: Registry | None = None, *,
                 kind: str = "trial", seeds: Sequence[int] | None = None, fidelities: Sequence[str] | None = None,
                 use_similarity: bool | None = None, log: Log = stderr_log):
        self.config = config
        self.run_dir = Path(run_dir)
        self.registry = registry if registry is not None else Registry(self.run_dir)
        self.kind = kind
        self.seeds = tuple(config.seeds if seeds is None else seeds)
        self.fidelities = tuple(fidelities or (config.fidelity,))
        self.use_similarity = config.use_similarity if use_similarity is None else use_similarity
        self.log = log
        self.layout = RunLayout(self.run_dir)
        self.policies = self.layout.policies
        self.base = BasePolicies.read(self.layout.base) if config.base_policy is not None else None

    # ------------------------------------------------------------------------------ planning
    def donor(self, design: ToolDesign, budget: int) -> tuple[TrialRecord | None, float | None]:
        """The most similar other design trained to exactly *budget* with S ≥ σ, and S (Algorithm 1 l. 10–12)."""
        candidates = [r for r in self.registry.trained_at(budget) if r.key != design.key]
        if not candidates:
            return None, None
        s = similarity_matrix([design], [r.tool for r in candidates], self.config.similarity_weights)[0]
        best = int(np.argmax(s))
        if s[best] < self.config.sigma:
            return None, None
        return candidates[best], float(s[best])

    def plan(self, design: ToolDesign, budget: int) -> Plan:
        """The training this trial needs (nothing is trained)."""
        if self.use_similarity:
            donor, s = self.donor(design, budget)
            if donor is not None:
                target = math.ceil(self.config.phi * budget)
                return Plan(self._free_lineage(f"warm-b{budget}", design, target), 0, target, donor, s)
        prev = self.registry.latest_below(design.key, budget)
        if prev is not None and prev.lineage is not None:
            start = max(prev.total_episodes)
            return Plan(prev.lineage, start, start + budget - prev.budget)
        if self.base is not None:
            key, s = self.base.nearest(design, self.config.similarity_weights)
            return Plan(self._free_lineage("base", design, budget), 0, budget, base=key, base_similarity=s)
        return Plan(self._free_lineage("scratch", design, budget), 0, budget)

    def _free_lineage(self, base: str, design: ToolDesign, target: int) -> str:
        """*base*, or *base*-2, … : the first lineage whose runs of *design* are not beyond *target*.

        A run below *target* is a trial interrupted by a kill: it is resumed, not restarted."""
        for n in range(1, 1000):
            name = base if n == 1 else f"{base}-{n}"
            states = [ckpt.read(self.policies / name / design.key / f"seed-{seed}") for seed in self.seeds]
            if all(state is None or int(state["episodes"]) <= target for state in states):
                return name
        raise RuntimeError(f"{self.policies}: no free lineage for {design.key}")

    # ------------------------------------------------------------------------------ running
    def cached(self, design: ToolDesign, budget: int) -> TrialRecord | None:
        return self.registry.find(design.key, budget, kinds=(self.kind,))

    def __call__(self, design: ToolDesign, budget: int, smac_budget: float | None = None) -> TrialRecord:
        """The record of *design* trained to *budget* (cached if this run has it already)."""
        budget = int(budget)
        record = self.cached(design, budget)
        if record is not None:
            return record
        plan = self.plan(design, budget)
        label = f"{self.kind} {self.registry.next_index()}"
        self.log(f"[{label}] {design.key} budget {budget}: {plan.describe()}, seeds {list(self.seeds)}")
        outcome = self.execute(design, budget, plan)
        record = self.registry.append(self.make_record(design, budget, plan, outcome, self.registry.next_index(),
                                                       smac_budget=smac_budget))
        self.report(label, record, outcome)
        return record

    def execute(self, design: ToolDesign, budget: int, plan: Plan) -> Outcome:
        """Train the seeds as *plan* says, evaluate, keep the snapshot; an exception gives a crashed outcome.

        Reads nothing from the registry, so any process that sees the run folder can run it."""
        started = time.monotonic()
        try:
            with exclusive(self.layout.lock(plan.lineage, design.key)):
                runs = [self._train(design, seed, i, plan) for i, seed in enumerate(self.seeds)]
                scores, per_material = self._evaluate(design, runs)
                snapshot = self._snapshot(design, budget, plan)
        except Exception as exc:  # a crashed trial is recorded (SMAC gets CRASHED) and the search goes on
            return Outcome.crashed(f"{type(exc).__name__}: {exc}".splitlines()[0], traceback.format_exc(),
                                   round(time.monotonic() - started, 3))
        return Outcome("ok", scores, per_material, snapshot, round(time.monotonic() - started, 3))

    def make_record(self, design: ToolDesign, budget: int, plan: Plan, outcome: Outcome, index: int,
                    **extra: Any) -> TrialRecord:
        """The registry record of a trial that ran *plan* with *outcome* (``extra``: more record fields)."""
        ok = outcome.status == "ok"
        score = float(np.mean(outcome.scores[self.fidelities[0]])) if ok else None
        return TrialRecord(
            index=index, kind=self.kind, key=design.key, design=design.to_dict(), budget=budget,
            seeds=list(self.seeds), episodes=[plan.episodes_per_seed] * len(self.seeds),
            total_episodes=[plan.target] * len(self.seeds), lineage=plan.lineage if ok else None,
            snapshot=outcome.snapshot, score=score, warm_start=plan.donor.key if plan.donor else None,
            warm_similarity=plan.donor_similarity, base=plan.base, scores=outcome.scores,
            per_material=outcome.per_material, status=outcome.status, seconds=outcome.seconds, error=outcome.error,
            **extra)

    def report(self, label: str, record: TrialRecord, outcome: Outcome) -> None:
        """Log a finished trial: its error, or why it crashed."""
        if record.score is not None:
            self.log(f"[{label}] {record.key} budget {record.budget}: error {record.score:.3f} mg "
                     f"({record.episodes_spent} episodes, {record.seconds:.1f} s)")
        else:
            self.log(f"[{label}] {record.key} budget {record.budget} crashed: {outcome.detail or outcome.error}")

    def training_run(self, root: Path, design: ToolDesign, seed: int) -> TrainingRun:
        return training_run(self.config, root, design, seed)

    def _train(self, design: ToolDesign, seed: int, i: int, plan: Plan) -> TrainingRun:
        run = self.training_run(self.policies / plan.lineage, design, seed)
        warm = None
        if plan.donor is not None:
            donor_seed = plan.donor.seeds[i % len(plan.donor.seeds)]
            warm = self.training_run(self._resolve(plan.donor.snapshot), plan.donor.tool, donor_seed)
        elif plan.base is not None:
            if self.base is None:  # never train from scratch what was planned (and will be recorded) from a base
                raise InputError(f"base_policy: {self.layout.base} holds no base policies; this trial was planned "
                                 f"from {plan.base}'s")
            warm = self.base.run(plan.base, i)
        # a base goes on training on the new design, its replay buffer with it; a donor's too (donor_buffer)
        buffer = plan.base is not None or (plan.donor is not None and self.config.donor_buffer)
        run.train(plan.target, warm_start=warm, progress=False, warm_start_buffer=buffer)
        return run

    def _evaluate(self, design: ToolDesign, runs: list[TrainingRun]
                  ) -> tuple[dict[str, list[float]], dict[str, dict[str, float]]]:
        scores: dict[str, list[float]] = {}
        per_material: dict[str, dict[str, float]] = {}
        for fidelity in self.fidelities:
            results = evaluate_runs(runs, design, self.config, fidelity, self.config.eval_episodes, self.config.seed)
            scores[fidelity] = [r.score for r in results]
            per_material[fidelity] = {m: float(np.mean([np.mean(r.errors[m]) for r in results]))
                                      for m in results[0].errors}
        return scores, per_material

    # ------------------------------------------------------------------------------ snapshots
    def _resolve(self, path: str | None) -> Path:
        assert path is not None
        return policy_path(self.run_dir, path)

    def _snapshot(self, design: ToolDesign, budget: int, plan: Plan) -> str | None:
        """Keep the policies at exactly *budget* (the lineage folder itself when it never moves on)."""
        live = self.policies / plan.lineage
        if self.kind == "grid" or budget >= self.config.b_max:
            return str(live.relative_to(self.run_dir))
        if not self.use_similarity:
            return None
        root = self.layout.snapshot(budget)
        target = root / design.key
        tmp = root / f".{design.key}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(live / design.key, tmp)
        shutil.rmtree(target, ignore_errors=True)
        tmp.rename(target)
        return str(root.relative_to(self.run_dir))
