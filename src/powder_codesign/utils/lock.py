"""Exclusive locks on files (POSIX ``flock``) that the kernel releases when their holder dies.

The holder writes ``<host> <pid>`` into the file while it holds it (for people, for the refusal of a second
command, and for tests, to see who holds what). Two uses:

- :func:`exclusive`: a second process asking for the same lock *waits* until the first releases it or dies
  (a lineage of a design that trains, inside a search);
- :func:`run_folder`: a job that owns a whole folder (a search, a grid, a training run); a second job on the
  same folder is *refused at once* (:class:`FolderBusyError`, naming the folder and the holder's pid). A job
  killed with SIGKILL leaves no stale lock: the next one takes the folder over.
"""

from __future__ import annotations

import fcntl
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from powder_codesign.errors import InputError

#: The lock file of a folder a job owns (a run folder, a training run's folder).
LOCK_FILE = "run.lock"


class FolderBusyError(InputError):
    """Another process holds the folder (exit code 2 on the command line: run it later or elsewhere)."""


def _acquire(path: Path, wait: bool) -> int | None:
    """A descriptor of *path* holding its exclusive lock, with this process written into it; ``None`` when
    another process holds it and *wait* is false."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            os.close(fd)
            return None
        try:  # a holder that gave up removes its file: then lock the file that is there now
            current = os.stat(path).st_ino
        except FileNotFoundError:
            current = None
        if current == os.fstat(fd).st_ino:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{socket.gethostname()} {os.getpid()}\n".encode(), 0)
            return fd
        os.close(fd)


def _release(fd: int) -> None:
    try:
        os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # closing the last descriptor releases the lock


@contextmanager
def exclusive(path: str | Path) -> Iterator[None]:
    """Hold the lock file *path* (created if needed) for the ``with`` block, waiting for it if it is held."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = _acquire(path, wait=True)
    assert fd is not None
    try:
        yield
    finally:
        _release(fd)


def holder(path: str | Path) -> tuple[str, int] | None:
    """``(host, pid)`` of the process holding the lock file *path*, or ``None`` if it is free."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            text = os.pread(fd, 256, 0).decode(errors="replace").split()
            return (text[0], int(text[1])) if len(text) == 2 and text[1].isdigit() else None
        return None
    finally:
        os.close(fd)


def _missing_ancestor(folder: Path) -> Path | None:
    """The outermost folder of *folder* and its parents that does not exist yet (``None``: it exists)."""
    missing = None
    for p in (folder, *folder.parents):
        if p.exists():
            break
        missing = p
    return missing


def _remove_empty(folder: Path, top: Path) -> None:
    """Remove *folder* and its parents up to *top*, as long as they are empty."""
    for p in (folder, *folder.parents):
        try:
            p.rmdir()
        except OSError:
            return
        if p == top:
            return


@contextmanager
def run_folder(folder: str | Path, name: str = "out") -> Iterator[Path]:
    """Own *folder* (created if needed) for the ``with`` block: a second job on it, in any process, gets a
    :class:`FolderBusyError` at once, naming the folder (as option *name*) and the holder's pid.

    A block that fails in a folder this call created, and that left nothing in it, removes the folder
    again: a refused job leaves no empty run folder behind."""
    folder = Path(folder)
    created = _missing_ancestor(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / LOCK_FILE
    fd = _acquire(path, wait=False)
    if fd is None:
        who = holder(path)
        by = f"pid {who[1]} on {who[0]}" if who else "a process that is ending"
        raise FolderBusyError(f"{name}: {str(folder)!r} is in use by another powder-codesign job ({by}); wait for "
                              "it to end or choose another folder")
    try:
        yield folder
    except BaseException:
        if created is not None and [p.name for p in folder.iterdir()] == [LOCK_FILE]:
            path.unlink()  # still held: a process waiting on the old file takes the next one
            _release(fd)
            fd = -1
            _remove_empty(folder, created)
        raise
    finally:
        if fd >= 0:
            _release(fd)
