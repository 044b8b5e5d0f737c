"""Policy registry and history of a run (SPEC §5.3, §5.4), persisted as append-only JSONL.

Each finished trial is one line of ``<run>/trials.jsonl``, written with a single ``write`` and ``fsync``;
a line torn by a crash (the last one, without its newline) is ignored and cut off when the run resumes; a
line that repeats an earlier record exactly is counted once (and dropped on resume); any other line out of
sequence is an error naming it.
A trial that was running when the process died has no line: it is retried, resuming its checkpoint.
A record also says when its trial was asked and told (``ask``, ``told_after``): the order of events a
resumed search replays (:mod:`powder_codesign.search.driver`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.search.layout import TRIALS_FILE
from powder_codesign.utils.io import atomic_write_bytes

KINDS = ("trial", "grid", "warmstart")
STATUSES = ("ok", "crashed")


@dataclass(frozen=True)
class TrialRecord:
    """One finished trial: a design trained with some seeds to a budget, and its evaluation.

    :param index: position in the history (0, 1, …).
    :param kind: ``trial`` (BOHB), ``grid``, or ``warmstart`` (a grid result given to BOHB, no training).
    :param key: design key.
    :param design: the design as a dict.
    :param budget: nominal budget b in episodes (the Hyperband rung).
    :param seeds: learner seeds.
    :param episodes: episodes trained in this trial, per seed (what the trial cost).
    :param total_episodes: episodes each seed's policy has had in all after this trial.
    :param lineage: folder under ``<run>/policies`` holding the live training runs this trial continued.
    :param snapshot: folder (relative to the run, or absolute) holding the policies exactly at ``budget``.
    :param warm_start: key of the design this trial was warm-started from (similarity BOHB), else ``None``.
    :param warm_similarity: S(design, donor).
    :param base: key of the base policy this trial's lineage started from (settings' ``base_policy``), else
        ``None``.
    :param score: mean over seeds of the evaluation error L in mg (the cost); ``None`` if it crashed.
    :param scores: per fidelity, per seed scores.
    :param per_material: per fidelity, material → mean error over seeds and episodes.
    :param status: ``ok`` or ``crashed``.
    :param seconds: wall time.
    :param smac_budget: the budget SMAC asked for (a float such as 333.33).
    :param ask: the trial's number in the search's sequence of asks (1, 2, …); ``None`` in records written
        before it was kept (a one-worker search, where the n-th record is the n-th ask).
    :param told_after: how many asks the search had made when the result was told to SMAC (with several
        workers, asks run ahead of the results).
    :param error: why a crashed trial crashed (the exception's last line, or the lost worker).
    """

    index: int
    kind: str
    key: str
    design: dict[str, Any]
    budget: int
    seeds: list[int]
    episodes: list[int]
    total_episodes: list[int]
    lineage: str | None
    snapshot: str | None
    score: float | None
    warm_start: str | None = None
    warm_similarity: float | None = None
    base: str | None = None
    scores: dict[str, list[float]] = field(default_factory=dict)
    per_material: dict[str, dict[str, float]] = field(default_factory=dict)
    status: str = "ok"
    seconds: float = 0.0
    smac_budget: float | None = None
    ask: int | None = None
    told_after: int | None = None
    error: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InputError(f"kind: {self.kind!r} is not one of {', '.join(KINDS)}")
        if self.status not in STATUSES:
            raise InputError(f"status: {self.status!r} is not one of {', '.join(STATUSES)}")

    @property
    def tool(self) -> ToolDesign:
        return ToolDesign.from_dict(self.design)

    @property
    def episodes_spent(self) -> int:
        """Episodes this trial trained, every seed counted."""
        return int(sum(self.episodes))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class ProgressPoint:
    """After one trial: episodes spent so far (every seed counted), unique configurations explored and the
    best error so far."""

    trial: int
    episodes_spent: int
    unique_configurations: int
    best_error_mg: float | None


class Registry:
    """The history ``H`` and policy registry ``P`` of one run folder.

    :param run_dir: the run folder; its ``trials.jsonl`` is read.
    :param repair: cut a torn last line off the file (what a resuming run does); ``False`` only reads, so
        that a reader (the report) never writes into a run that may still be going on.
    :param records: instead, an in-memory view holding these records: nothing is read or written, records
        join it with :meth:`add` (a search's planning sees only the results told so far).
    """

    FILENAME = TRIALS_FILE

    def __init__(self, run_dir: str | Path, repair: bool = True, records: Iterable[TrialRecord] | None = None):
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / self.FILENAME
        self.persistent = records is None
        self.records: list[TrialRecord] = [] if records is None else list(records)
        self.torn_bytes = 0  # bytes of a torn last line that were ignored
        self.duplicates = 0  # lines that repeat a record already read (ignored)
        if self.persistent:
            self._load(repair)

    def _load(self, repair: bool) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        good, kept = 0, bytearray()
        for number, line in enumerate(data.splitlines(keepends=True), start=1):
            if not line.endswith(b"\n"):
                break  # a torn last line
            good += len(line)
            try:
                record = TrialRecord(**json.loads(line))
            except (json.JSONDecodeError, UnicodeDecodeError, TypeError, ValueError) as exc:
                raise InputError(f"{self.path}: line {number} is not a trial record ({exc})") from None
            if record.index < len(self.records) and self.records[record.index] == record:
                self.duplicates += 1  # the same record written twice: counted once
                continue
            if record.index != len(self.records):
                raise InputError(f"{self.path}: line {number} holds trial index {record.index}, but the next "
                                 f"index is {len(self.records)}; the history is damaged")
            self.records.append(record)
            kept += line
        self.torn_bytes = len(data) - good
        if repair and (self.torn_bytes or self.duplicates):
            atomic_write_bytes(self.path, bytes(kept))

    # ------------------------------------------------------------------------------ writing
    def next_index(self) -> int:
        return len(self.records)

    def append(self, record: TrialRecord) -> TrialRecord:
        """Persist *record* (one line, flushed and synced) and add it to the history."""
        if not self.persistent:
            raise InputError(f"{self.path}: an in-memory view does not write records; use add()")
        if record.index != len(self.records):
            raise InputError(f"index: {record.index} is not the next index {len(self.records)}")
        self.run_dir.mkdir(parents=True, exist_ok=True)
        line = (json.dumps(record.to_dict(), sort_keys=True) + "\n").encode("utf-8")
        with open(self.path, "ab") as fh:
            fh.write(line)
            fh.flush()
            os.fsync(fh.fileno())
        self.records.append(record)
        return record

    def add(self, record: TrialRecord) -> None:
        """Add *record* to an in-memory view."""
        if self.persistent:
            raise InputError(f"{self.path}: add() is for in-memory views; use append() to persist a record")
        self.records.append(record)

    # ------------------------------------------------------------------------------ queries
    def __iter__(self) -> Iterator[TrialRecord]:
        return iter(self.records)

    def __len__(self) -> int:
        return len(self.records)

    def find(self, key: str, budget: int, kinds: tuple[str, ...] = ("trial", "grid")) -> TrialRecord | None:
        """The finished record of *key* at exactly *budget* (the latest if several)."""
        for record in reversed(self.records):
            if record.key == key and record.budget == budget and record.kind in kinds:
                return record
        return None

    def latest_below(self, key: str, budget: int) -> TrialRecord | None:
        """The trained record of *key* with the highest budget below *budget* (what a promotion continues)."""
        below = [r for r in self.records if r.key == key and r.budget < budget and r.kind == "trial"
                 and r.status == "ok" and r.lineage is not None]
        return max(below, key=lambda r: (r.budget, r.index)) if below else None

    def trained_at(self, budget: int) -> list[TrialRecord]:
        """Records whose policies were trained to exactly *budget* and are kept (the donors of §5.3)."""
        return [r for r in self.records if r.budget == budget and r.status == "ok" and r.snapshot is not None]

    def episodes_spent(self, kinds: tuple[str, ...] = ("trial",)) -> int:
        """Training episodes of all records of *kinds*, every seed counted."""
        return sum(r.episodes_spent for r in self.records if r.kind in kinds)

    def unique_configurations(self, kinds: tuple[str, ...] = ("trial",)) -> int:
        return len({r.key for r in self.records if r.kind in kinds})

    def progress(self) -> list[tuple[TrialRecord, ProgressPoint]]:
        """Each trial record in order, with the exploration so far (``progress.csv``, the report's curve)."""
        points, spent, seen, best = [], 0, set(), None
        for r in self.records:
            if r.kind != "trial":
                continue
            spent += r.episodes_spent
            seen.add(r.key)
            if r.score is not None:
                best = r.score if best is None else min(best, r.score)
            points.append((r, ProgressPoint(r.index, spent, len(seen), best)))
        return points

    def best(self, kinds: tuple[str, ...] = ("trial",), n: int = 1) -> list[TrialRecord]:
        """The *n* best designs at the highest budget any of them reached (one record per design)."""
        ok = [r for r in self.records if r.kind in kinds and r.status == "ok" and r.score is not None]
        if not ok:
            return []
        top = max(r.budget for r in ok)
        by_key: dict[str, TrialRecord] = {}
        for r in ok:
            if r.budget == top:
                by_key[r.key] = r
        return sorted(by_key.values(), key=lambda r: r.score)[:n]  # type: ignore[arg-type, return-value]
