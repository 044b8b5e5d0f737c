"""Atomic, verified checkpoints: files are written to temporaries and renamed, and a manifest with their
SHA-256 is written last, so a crash leaves either the old checkpoint or the new one, and a damaged or
partial one is detected."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

from powder_codesign.utils.io import atomic_write_json

MANIFEST = "checkpoint.json"


class CheckpointError(RuntimeError, ValueError):
    """A checkpoint is missing a file, or a file does not match the manifest. It is also a ``ValueError``:
    the folder given is not a usable checkpoint (the CLI reports it in one line, exit code 2)."""


def sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def temporary(path: Path) -> Path:
    """A temporary sibling of *path* for an atomic write (same folder, same suffix)."""
    return path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")


def commit(folder: Path, files: dict[str, Path], state: dict[str, Any]) -> None:
    """Rename the written temporaries into place and write the manifest (the commit point).

    :param files: final name → the temporary it was written to.
    """
    hashes = {}
    for name, tmp in files.items():
        hashes[name] = sha256(tmp)
        os.replace(tmp, folder / name)
    atomic_write_json(folder / MANIFEST, {"files": hashes, "state": state})


def read(folder: Path) -> dict[str, Any] | None:
    """The verified state of the checkpoint in *folder*, or ``None`` if there is none."""
    manifest = folder / MANIFEST
    if not manifest.exists():
        return None
    try:
        data = json.loads(manifest.read_text())
        files = data["files"]
        state = data["state"]
    except (ValueError, KeyError, TypeError) as exc:
        raise CheckpointError(f"{manifest}: unreadable checkpoint manifest ({exc})") from None
    for name, expected in files.items():
        path = folder / name
        if not path.exists():
            raise CheckpointError(f"{path}: missing; the checkpoint in {folder} is partial")
        if sha256(path) != expected:
            raise CheckpointError(f"{path}: contents do not match the checkpoint manifest (corrupt or partial)")
    return state
