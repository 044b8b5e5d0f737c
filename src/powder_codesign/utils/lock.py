"""An exclusive lock on a file (POSIX ``flock``) that the kernel releases when its holder dies.

The holder writes ``<host> <pid>`` into the file while it holds it (for people, and for tests, to see who
trains what); a second process asking for the same lock waits until the first one releases it or dies.
"""

from __future__ import annotations

import fcntl
import os
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def exclusive(path: str | Path) -> Iterator[None]:
    """Hold the lock file *path* (created if needed) for the ``with`` block, waiting for it if it is held."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{socket.gethostname()} {os.getpid()}\n".encode(), 0)
        try:
            yield
        finally:
            os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # closing the last descriptor releases the lock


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
