"""Where a search's trials run: in this process (one worker), or on Dask workers (:mod:`.parallel`).

A pool takes :class:`~powder_codesign.search.trial.TrialTask` objects and hands back their outcomes as they
finish; the search's driver decides how many run at once (:meth:`Pool.capacity`).
"""

from __future__ import annotations

from collections.abc import Hashable, Iterator
from contextlib import contextmanager
from itertools import count
from pathlib import Path
from typing import Protocol

from powder_codesign.errors import InputError
from powder_codesign.search.objective import Outcome
from powder_codesign.search.parallel import check_address
from powder_codesign.search.trial import TrialTask, run_trial
from powder_codesign.utils.log import Log


class Pool(Protocol):
    """Runs trial tasks; ``submit`` returns a handle, ``wait`` some finished handles with their outcomes."""

    description: str

    def capacity(self) -> int:
        """How many trials should be in flight now."""

    def submit(self, task: TrialTask, name: str) -> Hashable:
        """Start *task* (*name*: a label unique in the run, e.g. ``trial-7``)."""

    def wait(self, handles: list[Hashable]) -> list[tuple[Hashable, Outcome]]:
        """Block until at least one of *handles* has finished; return the finished ones."""


class SerialPool:
    """Each trial runs at once, in this process: the search is exactly the one-worker search, reproducible."""

    description = "1 worker (this process)"

    def __init__(self) -> None:
        self._ids = count()
        self._done: dict[int, Outcome] = {}

    def capacity(self) -> int:
        return 1

    def submit(self, task: TrialTask, name: str) -> int:
        handle = next(self._ids)
        self._done[handle] = run_trial(task)
        return handle

    def wait(self, handles: list[Hashable]) -> list[tuple[Hashable, Outcome]]:
        return [(h, self._done.pop(h)) for h in handles if h in self._done]  # type: ignore[index]


def check_pool(workers: int, scheduler: str | None) -> None:
    """Refuse *workers* > 1 beside a *scheduler* (the cluster's worker threads set the trials in flight) and a
    malformed scheduler address, before a run folder is touched."""
    if scheduler is None:
        return
    if workers != 1:
        raise InputError(f"workers: {workers} with a scheduler; the cluster's worker threads set the "
                         f"trials in flight, so give either workers > 1 (a local cluster) or a scheduler")
    check_address(scheduler)


@contextmanager
def open_pool(workers: int, scheduler: str | None, run_dir: Path, log: Log) -> Iterator[Pool]:
    """This process for one worker; else a Dask pool of *workers* local processes, or on *scheduler*'s
    cluster (see :func:`powder_codesign.search.parallel.open_dask`)."""
    if scheduler is None and workers == 1:
        yield SerialPool()
        return
    from powder_codesign.search.parallel import open_dask

    with open_dask(workers, scheduler, run_dir, log) as pool:
        yield pool
