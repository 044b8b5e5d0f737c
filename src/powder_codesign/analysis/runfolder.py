"""Reading a run folder (docs/search.md) for analysis, without writing to it.

A run may still be going on or may have been killed: what exists is read (``run.json`` is required),
and :attr:`RunData.partial` lists why the picture is incomplete.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from powder_codesign.errors import InputError
from powder_codesign.search.config import SearchConfig
from powder_codesign.search.grid import grid_fidelities
from powder_codesign.search.layout import JOBS, RUN_FILE, SUMMARY_FILES
from powder_codesign.search.registry import ProgressPoint, Registry, TrialRecord
from powder_codesign.search.run import policy_path
from powder_codesign.sim.config import FIDELITY_NAMES
from powder_codesign.utils.io import read_json


@dataclass
class RunData:
    """What a run folder holds.

    :param path: the folder.
    :param job: ``grid`` or ``search``.
    :param config: the run's settings.
    :param registry: the run's history, read only (every finished record, all kinds, in order).
    :param summary: ``summary.json`` (search) or ``results.json`` (grid), if written.
    :param partial: reasons the run is incomplete (empty for a finished run).
    """

    path: Path
    job: str
    config: SearchConfig
    registry: Registry
    summary: dict[str, Any] | None
    partial: list[str] = field(default_factory=list)

    @property
    def own_kind(self) -> str:
        """The kind of record this job trains (``trial`` or ``grid``)."""
        return "trial" if self.job == "search" else "grid"

    @property
    def fidelity(self) -> str:
        """The fidelity the run scores designs in."""
        return self.config.fidelity

    @property
    def fidelities(self) -> tuple[str, ...]:
        """The fidelities some record was evaluated in, the run's own first."""
        seen = {f for r in self.ok for f in r.scores}
        order = (*grid_fidelities(self.config), *FIDELITY_NAMES)
        return tuple(dict.fromkeys(f for f in order if f in seen))

    @property
    def records(self) -> list[TrialRecord]:
        return self.registry.records

    @property
    def ok(self) -> list[TrialRecord]:
        """Finished records with a score."""
        return [r for r in self.records if r.status == "ok" and r.score is not None]

    @property
    def label(self) -> str:
        if self.job == "grid":
            return f"{self.path.name} (grid)"
        return f"{self.path.name} ({'similarity BOHB' if self.config.use_similarity else 'BOHB'})"

    def resolve(self, path: str) -> Path:
        """A path a record holds (relative to the run, or absolute), confined to the run folder and its grid
        (:func:`powder_codesign.search.run.policy_path`)."""
        return policy_path(self.path, path)

    def best(self, n: int) -> list[TrialRecord]:
        """The *n* best designs of the job's own kind at the highest budget they reached (as ``summary.json``)."""
        return self.registry.best(kinds=(self.own_kind,), n=n)

    def progress(self) -> list[ProgressPoint]:
        """Unique configurations against episodes spent, derived from the records (``progress.csv`` is
        written from them, and may be behind them in a run killed between a trial and its progress line)."""
        return [point for _, point in self.registry.progress()]


def load_run(run_dir: str | Path, name: str = "run_dir") -> RunData:
    """Read the run in *run_dir* (a grid or search run folder); nothing in it is changed.

    :param name: what the folder is called in error messages."""
    path = Path(run_dir)
    if not path.is_dir():
        raise InputError(f"{name}: {str(path)!r} is not a folder; give a run folder made by "
                         f"'powder-codesign grid' or 'powder-codesign search'")
    if not (path / RUN_FILE).exists():
        raise InputError(f"{name}: {str(path)!r} is not a run folder (it has no {RUN_FILE}); give a folder made "
                         f"by 'powder-codesign grid' or 'powder-codesign search'")
    saved = read_json(path / RUN_FILE)
    job = saved.get("job") if isinstance(saved, dict) else None
    if job not in JOBS:
        raise InputError(f"{path / RUN_FILE}: job {job!r} is not one of {', '.join(JOBS)}")
    config = SearchConfig.from_run_file(saved.get("config", {}), section=f"{path / RUN_FILE}: config")
    registry = Registry(path, repair=False)
    partial = []
    if not registry.path.exists():
        partial.append(f"no {Registry.FILENAME} yet: no trial has finished")
    if registry.torn_bytes:
        partial.append(f"{Registry.FILENAME} ends in a torn line ({registry.torn_bytes} bytes, ignored): the run "
                       f"was interrupted while writing a record")
    summary_path = path / SUMMARY_FILES[job]
    summary = read_json(summary_path) if summary_path.exists() else None
    records = list(registry)
    if summary is None:
        partial.append(f"no {summary_path.name}: the run is in progress or was interrupted")
    else:
        partial += _stale(job, summary, saved, records)
    return RunData(path, job, config, registry, summary, partial)


def _stale(job: str, summary: dict[str, Any], saved: dict[str, Any], records: list[TrialRecord]) -> list[str]:
    """Reasons a written summary does not cover the records (a resumed run in progress)."""
    if job == "search":
        trials = sum(1 for r in records if r.kind == "trial")
        if summary.get("trials") != trials:
            return [f"summary.json counts {summary.get('trials')} trials but trials.jsonl holds {trials}: a resumed "
                    f"run is in progress or was interrupted"]
        return []
    designs = saved.get("extra", {}).get("designs") or []
    done = {r.key for r in records if r.kind == "grid"}
    missing = [k for k in designs if k not in done]
    if missing:
        return [f"{len(designs) - len(missing)} of {len(designs)} grid designs have finished"]
    if len(summary.get("results", [])) != sum(1 for r in records if r.kind == "grid"):
        return ["results.json does not cover every grid record: the run is in progress or was interrupted"]
    return []
