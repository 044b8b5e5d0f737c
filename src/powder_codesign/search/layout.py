"""The layout of a run folder (SPEC §5.4): the one place its files and folders are named. The search and
the grid write through it; analysis reads through it.

::

    <run>/run.json                        the job and its configuration (a resume must match it)
    <run>/run.lock                        held by the job that runs in the folder (a second one is refused)
    <run>/trials.jsonl                    every finished trial (the registry, append-only)
    <run>/summary.json | results.json     a search's summary | a grid's results (and results.csv)
    <run>/progress.csv                    unique configurations against episodes spent (search)
    <run>/best/<rank>-<key>.stl           the best designs, printable
    <run>/policies/<lineage>/<key>/seed-<n>/   training runs (:class:`~powder_codesign.train.TrainingRun`)
    <run>/policies/snapshots/b<budget>/   policies kept at exactly a budget (donors of warm starts)
    <run>/locks/<lineage>/<key>.lock      held while a lineage of a design trains
    <run>/smac/                           SMAC's own state (search)
    <run>/grid/                           the grid a search was warm-started from (a grid run folder)
    <run>/base/<key>/seed-<n>/            the base policies cold trials start from (a copy; settings' base_policy)
    <run>/comparison.json                 the best design against the standard tool (``demo``)
    <run>/comparison/<key>/seed-<n>/      the standard tool's training runs of that comparison
    <run>/final.json                      the final protocol's result (``final``, SPEC §5.5)
    <run>/final/<key>/seed-<n>/           its training runs (more seeds; the standard tool under b<budget>/)
    <run>/final/evaluations/              each seed's evaluation; final/chosen/: the chosen STL and ONNX policy
    <run>/report/                         the report (index.html, report.json, figures, tables)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

RUN_FILE = "run.json"
TRIALS_FILE = "trials.jsonl"
JOBS = ("grid", "search")
SUMMARY_FILES = {"search": "summary.json", "grid": "results.json"}


@dataclass(frozen=True)
class RunLayout:
    """The paths of the run folder *path*."""

    path: Path

    def __init__(self, path: str | Path) -> None:
        object.__setattr__(self, "path", Path(path))

    @property
    def run_file(self) -> Path:
        return self.path / RUN_FILE

    @property
    def trials(self) -> Path:
        return self.path / TRIALS_FILE

    def summary(self, job: str) -> Path:
        """``summary.json`` of a search, ``results.json`` of a grid."""
        return self.path / SUMMARY_FILES[job]

    @property
    def grid_csv(self) -> Path:
        return self.path / "results.csv"

    @property
    def progress(self) -> Path:
        return self.path / "progress.csv"

    def best_stl(self, rank: int, key: str) -> Path:
        return self.path / "best" / f"{rank}-{key}.stl"

    @property
    def policies(self) -> Path:
        return self.path / "policies"

    def lineage(self, name: str) -> Path:
        """The root of a lineage's training runs (``<root>/<key>/seed-<n>`` below it)."""
        return self.policies / name

    def snapshot(self, budget: int) -> Path:
        """The root of the policies kept at exactly *budget*."""
        return self.policies / "snapshots" / f"b{budget}"

    def lock(self, lineage: str, key: str) -> Path:
        return self.path / "locks" / lineage / f"{key}.lock"

    @property
    def smac(self) -> Path:
        return self.path / "smac"

    @property
    def grid(self) -> Path:
        """The grid run a search is warm-started from."""
        return self.path / "grid"

    @property
    def base(self) -> Path:
        """The run's copy of its base policies (training runs below it)."""
        return self.path / "base"

    @property
    def comparison(self) -> Path:
        """The best design against the standard tool (:mod:`~powder_codesign.search.comparison`)."""
        return self.path / "comparison.json"

    @property
    def comparison_policies(self) -> Path:
        return self.path / "comparison"

    @property
    def final(self) -> Path:
        """The final protocol's result (:mod:`~powder_codesign.search.final`)."""
        return self.path / "final.json"

    @property
    def final_policies(self) -> Path:
        return self.path / "final"

    @property
    def final_evaluations(self) -> Path:
        return self.path / "final" / "evaluations"

    @property
    def final_chosen(self) -> Path:
        return self.path / "final" / "chosen"

    @property
    def report(self) -> Path:
        return self.path / "report"
