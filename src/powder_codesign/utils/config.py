"""Frozen configuration dataclasses from plain mappings (configuration files), with clear errors."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any, TypeVar

import yaml

from powder_codesign.errors import InputError

T = TypeVar("T")


def from_mapping(cls: type[T], data: Any, section: str, required: Iterable[str] = ()) -> T:
    """``cls(**data)`` after checking that *data* is a mapping with only known fields and the *required* ones.

    :param section: the name used in error messages (e.g. ``"balance"``).
    """
    if not isinstance(data, Mapping):
        raise InputError(f"{section}: expected a mapping, got {type(data).__name__}")
    allowed = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    unknown = set(data) - allowed
    if unknown:
        raise InputError(f"{section}: unknown field(s) {sorted(unknown)}; allowed are {sorted(allowed)}")
    missing = [name for name in required if name not in data]
    if missing:
        raise InputError(f"{section}: missing field(s) {missing}")
    return cls(**data)


def read_file(path: str | Path) -> dict[str, Any]:
    """The mapping a YAML or TOML settings file holds."""
    path = Path(path)
    text = path.read_text()
    if path.suffix == ".toml":
        try:
            import tomllib  # Python ≥ 3.11
        except ImportError:  # pragma: no cover
            raise InputError(f"{path}: TOML needs Python ≥ 3.11 here; use YAML instead") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"{path}: not valid TOML ({exc})") from None
    elif path.suffix in (".yaml", ".yml"):
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise InputError(f"{path}: not valid YAML ({exc})".replace("\n", " ")) from None
        data = {} if data is None else data
    else:
        raise InputError(f"config: {str(path)!r} has suffix {path.suffix!r}; allowed are .yaml, .yml, .toml")
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping of settings, got {type(data).__name__}")
    return data
