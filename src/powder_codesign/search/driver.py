"""The ask/tell loop of a BOHB search: up to N trials in flight, results told as they finish, and the replay
of a run's history when it resumes (SPEC §5.2, §5.4).

- **Asks ahead.** While fewer trials are in flight than the pool's capacity, SMAC is asked again (as SMAC's
  own ``DaskParallelRunner`` does). SMAC 2.4's Hyperband yields each (configuration, budget) once and never
  one that is running; when it cannot promote (a rung's results are not all in) it opens the next bracket
  with new configurations, so it always has a trial to give. It promotes a configuration only after its
  lower rung finished, so one design is never asked at two budgets at once; the loop still holds a trial
  back until no other trial of its design is in flight (no two processes train one checkpoint folder).
- **Planning** happens in the main process when a trial is submitted: the promotion's lineage, and the
  similarity donors among the trials finished (told) by then; a design still in flight is no donor.
- **Episode budget.** A trial is submitted only if the episodes of all recorded trials (finished or
  crashed) and of those in flight, every seed counted, plus its own stay within ``total_episodes``. One
  that does not fit is held back (never trained, never told) and SMAC is asked for another: Hyperband, which
  cannot promote past a result it lacks, then gives a lower rung or a new configuration. The asking stops
  when what is left is below the cheapest trial (:meth:`Driver.cheapest`) or :data:`MAX_SKIPS` asks in a
  row did not fit; the trials in flight finish, and the search ends. A replay holds back what the
  recorded run held back: it counts every record as spent, so a trial that did not fit then does not now,
  and it never stops while records are left to tell.
- **Records.** The main process is the only writer of the registry: one record per finished trial, with
  its ask number and how many asks had been made when it was told (``ask``, ``told_after``).
- **Replay.** A resumed search asks a newly seeded SMAC again and tells every recorded trial at the point
  where it was told before (after ``told_after`` asks), so SMAC goes through the same states as before the
  kill, whatever the number of workers was; recorded trials are never trained again. A trial that was in
  flight at the kill has no record: it is asked again at its place and runs (resuming its checkpoint).
  Records written before ``ask`` was kept are one-worker records: the n-th was the n-th ask, told at once.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

from powder_codesign.morphology import ToolDesign
from powder_codesign.search.config import SearchConfig
from powder_codesign.search.objective import Objective, Outcome, Plan
from powder_codesign.search.pool import Pool
from powder_codesign.search.registry import Registry, TrialRecord
from powder_codesign.search.trial import TrialTask
from powder_codesign.utils.log import Log

MAX_ASKS = 1_000_000  # a guard only: the episode budget ends the search
MAX_SKIPS = 100  # asks in a row whose trial did not fit the budget before the search gives up asking


@dataclass(frozen=True)
class _Asked:
    number: int
    info: Any  # smac TrialInfo
    design: ToolDesign
    budget: int


@dataclass(frozen=True)
class _Running:
    asked: _Asked
    plan: Plan
    cost: int


def recorded_order(records: list[TrialRecord]) -> list[tuple[TrialRecord, int, int]]:
    """The search's trial records with their ask number and ``told_after`` (one-worker defaults for old ones)."""
    trials = [r for r in records if r.kind == "trial"]
    return [(r, n if r.ask is None else r.ask, n if r.told_after is None else r.told_after)
            for n, r in enumerate(trials, 1)]


class Driver:
    """Runs the ask/tell loop of *smac* with trials of *objective* on *pool*.

    :param registry: the run's (persistent) registry; the driver appends the records.
    :param objective: plans against its own registry, an in-memory view that the driver fills with the
        records told so far (so that a replay plans as the interrupted run did).
    :param warm: grid results told to SMAC after its first ask.
    :param on_record: called after each new record (``progress.csv``).
    """

    def __init__(self, smac: Any, objective: Objective, registry: Registry, pool: Pool, config: SearchConfig,
                 warm: list[TrialRecord], log: Log, on_record: Callable[[], Any] = lambda: None):
        self.smac, self.objective, self.registry, self.pool = smac, objective, registry, pool
        self.config, self.warm, self.log, self.on_record = config, warm, log, on_record
        self.view = objective.registry
        order = recorded_order(list(registry))
        self.pending = deque((r, told) for r, _, told in order)  # recorded, not told yet in this session
        self.recorded = {(r.key, r.budget) for r, _, _ in order}
        self.waiting: dict[tuple[str, int], _Asked] = {}  # recorded trials asked again, told at their place
        self.running: dict[Hashable, _Running] = {}
        self.asks = 0
        self.seed: int | None = None  # SMAC's seed of its trials (that of the first ask)
        self.stop: str | None = None
        self.replayed = 0
        self.diverged = 0
        self.skipped = 0  # asks held back because their trial did not fit the budget
        self._skips_in_a_row = 0

    # ------------------------------------------------------------------------------ the loop
    def run(self) -> str:
        """Ask, run and tell until the episode budget stops the search; the reason it stopped."""
        while True:
            self._tell_due()
            replaying = bool(self.pending)  # then ask: the recorded run asked here
            if replaying or (self.stop is None and len(self.running) < self.pool.capacity()):
                self._ask()
            elif self.running:
                self._collect()
            else:
                assert self.stop is not None  # nothing in flight and no ask: the search was stopped
                return self.stop

    def _ask(self) -> None:
        if self.asks >= MAX_ASKS:
            self.stop = self.stop or "ask limit"
            self.pending.clear()
            return
        try:
            info = self.smac.ask()
        except StopIteration:
            self.stop = self.stop or "SMAC proposes no more trials"
            self.pending.clear()
            return
        self.asks += 1
        if self.asks == 1:
            self.seed = info.seed
            self._tell_warm_starts()
        design = ToolDesign.from_configuration(info.config)
        asked = _Asked(self.asks, info, design, max(1, round(info.budget)))
        key = (design.key, asked.budget)
        if key in self.recorded:
            self.waiting[key] = asked
            self._skips_in_a_row = 0  # the recorded run submitted it here
            return
        record = self.objective.cached(design, asked.budget)
        if record is not None:  # told already (never seen from SMAC 2.4): told again, never trained again
            self._tell(info, record)
            return
        if self.stop is None:
            self._submit(asked)

    def _submit(self, asked: _Asked) -> None:
        self._free(asked.design.key)
        plan = self.objective.plan(asked.design, asked.budget)
        cost = plan.episodes_per_seed * len(self.objective.seeds)
        committed = self._committed()
        if committed + cost > self.config.total_episodes:
            self._hold_back(asked, committed, cost)
            return
        self._skips_in_a_row = 0
        self.log(f"[trial {asked.number}] {asked.design.key} budget {asked.budget}: {plan.describe()}, "
                 f"seeds {list(self.objective.seeds)}")
        task = TrialTask.of(self.objective, asked.design, asked.budget, plan)
        handle = self.pool.submit(task, f"trial-{asked.number}")
        self.running[handle] = _Running(asked, plan, cost)

    def cheapest(self) -> int:
        """Episodes (every seed) of the cheapest trial a search can ask: b_min, or a warm start's ⌈φ·b_min⌉."""
        c = self.config
        per_seed = min(c.b_min, math.ceil(c.phi * c.b_min)) if c.use_similarity else c.b_min
        return per_seed * len(self.objective.seeds)

    def _hold_back(self, asked: _Asked, committed: int, cost: int) -> None:
        """A trial that does not fit the budget: ask for another unless nothing can fit any more."""
        total = self.config.total_episodes
        spent = "spent or in flight" if self.running else "spent"
        left = total - committed
        self._skips_in_a_row += 1
        if not self.pending and left < self.cheapest():
            self.stop = (f"episode budget: {committed} of {total} {spent}, {left} left, below the cheapest trial "
                         f"({self.cheapest()})")
        elif not self.pending and self._skips_in_a_row >= MAX_SKIPS:
            self.stop = (f"episode budget: {committed} of {total} {spent}; {MAX_SKIPS} trials in a row did not "
                         f"fit the {left} left")
        else:
            self.skipped += 1
            self.log(f"[ask {asked.number}] {asked.design.key} budget {asked.budget} needs {cost} episodes, "
                     f"{left} left: asking for another trial")

    def _collect(self) -> None:
        done = self.pool.wait(list(self.running))
        for handle, outcome in sorted(done, key=lambda d: self.running[d[0]].asked.number):
            self._finish(self.running.pop(handle), outcome)

    def _finish(self, run: _Running, outcome: Outcome) -> None:
        a = run.asked
        record = self.objective.make_record(a.design, a.budget, run.plan, outcome, self.registry.next_index(),
                                            smac_budget=float(a.info.budget), ask=a.number, told_after=self.asks)
        self.registry.append(record)
        self.view.add(record)
        self._tell(a.info, record)
        self.objective.report(f"trial {a.number}", record, outcome)
        self.on_record()

    # ------------------------------------------------------------------------------ replay
    def _tell_due(self) -> None:
        while self.pending and self.pending[0][1] <= self.asks:
            self._tell_recorded()

    def _tell_recorded(self) -> None:
        record, _ = self.pending.popleft()
        key = (record.key, record.budget)
        self.recorded.discard(key)
        asked = self.waiting.pop(key, None)
        if asked is None:  # SMAC did not ask it again: the replay left the recorded path
            self.diverged += 1
            info = self._trial_info(record.tool, record.smac_budget or float(record.budget))
        else:
            info = asked.info
        self.view.add(record)
        self._tell(info, record)
        self.replayed += 1

    def _free(self, key: str) -> None:
        """Wait until no trial of design *key* is in flight or waiting for its recorded result."""
        while True:
            if any(r.asked.design.key == key for r in self.running.values()):
                self._collect()
            elif any(a.design.key == key for a in self.waiting.values()):
                self._tell_due()
                if any(a.design.key == key for a in self.waiting.values()):
                    self._tell_recorded()  # not due: the replay left the recorded path
            else:
                return

    # ------------------------------------------------------------------------------ SMAC and budget
    def _committed(self) -> int:
        """Episodes of every recorded trial and of those in flight.

        A resumed run counts all its records, also those asked after the current ask: together with the
        trials in flight at the kill they fitted the budget when the last of them was submitted, so a
        replay that follows the recorded path is never refused a trial, and one that leaves it (SMAC asks
        something new) cannot spend the budget twice."""
        recorded = sum(r.episodes_spent for r in self.registry if r.kind == "trial")
        return recorded + sum(r.cost for r in self.running.values())

    def _tell(self, info: Any, record: TrialRecord) -> None:
        from smac.runhistory.dataclasses import TrialValue
        from smac.runhistory.enumerations import StatusType

        if record.status == "ok" and record.score is not None:
            self.smac.tell(info, TrialValue(cost=record.score))
        else:
            self.smac.tell(info, TrialValue(cost=math.inf, status=StatusType.CRASHED))

    def _trial_info(self, design: ToolDesign, budget: float) -> Any:
        from ConfigSpace import Configuration
        from smac.runhistory.dataclasses import TrialInfo

        config = Configuration(self.smac.scenario.configspace, values=design.to_configuration_values())
        return TrialInfo(config, budget=budget, seed=self.seed)

    def _tell_warm_starts(self) -> None:
        """The grid's results, after the first ask: SMAC's surrogate sees them, its intensifier does not
        queue them again at b_min."""
        from smac.runhistory.dataclasses import TrialValue

        for w in self.warm:
            if w.score is not None:
                self.smac.tell(self._trial_info(w.tool, float(w.budget)), TrialValue(cost=w.score))
