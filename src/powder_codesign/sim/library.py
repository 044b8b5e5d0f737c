"""The material library and its file (SPEC §2.1): where it lives, its version, the solver settings its
powders were calibrated at, reading and writing it, and a user's library merged over the shipped one.

A fidelity that steps the solver its own way has its own library (SPEC §2.2): high fidelity's file is
``materials.json``, low fidelity's ``materials-low.json`` once its stepping differs; while it steps as high
fidelity does (today: no cheaper stepping measured keeps the physics), it reads ``materials.json`` too.
Two places, one format::

    {"version": 1, "settings": {…SimConfig…}, "materials": [{…Material…}, …]}

- the *shipped* libraries, ``powder_codesign/data/materials[-low].json``, inside the installed package:
  read only (a reinstall replaces them);
- the *user* libraries, ``<user data dir>/powder-codesign/materials[-low].json`` (platformdirs; or
  ``$POWDER_CODESIGN_DATA/…``): what ``materials calibrate`` writes by default. Their powders are merged
  over the shipped ones (a name in both: the user's), and they survive a reinstall.

A powder's parameters reproduce its angle of repose only at the solver settings it was calibrated at
(substep, iterations, over-relaxation, shock propagation, particle size): :meth:`MaterialLibrary.check`
refuses to run a library at other settings, and two libraries calibrated at different settings are not
merged.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from powder_codesign.errors import InputError
from powder_codesign.sim.config import STEPPING_FIELDS, Fidelity, SimConfig, fidelity_config
from powder_codesign.sim.materials import Material

#: Each fidelity's library file name when its stepping is its own (high fidelity's is every library's that
#: steps as it does).
LIBRARY_FILES = {Fidelity.LOW: "materials-low.json", Fidelity.HIGH: "materials.json"}
LIBRARY_VERSION = 1
APP_NAME = "powder-codesign"


def library_file(fidelity: str | Fidelity = Fidelity.LOW) -> str:
    """The file name of *fidelity*'s library: its own, or high fidelity's while it steps as that one does."""
    fidelity = Fidelity.parse(fidelity)
    return LIBRARY_FILES[Fidelity.HIGH if Fidelity.HIGH in _fidelities_at(fidelity.config) else fidelity]


def shipped_path(fidelity: str | Fidelity = Fidelity.LOW) -> Path:
    """*fidelity*'s library shipped inside the installed package (read only)."""
    return Path(str(resources.files("powder_codesign") / "data" / library_file(fidelity)))


def user_path(fidelity: str | Fidelity = Fidelity.LOW) -> Path:
    """The user's library of *fidelity*: in ``$POWDER_CODESIGN_DATA``, else in the user data directory
    (platformdirs: ``~/.local/share/powder-codesign`` on Linux), outside the installed package."""
    root = os.environ.get("POWDER_CODESIGN_DATA")
    if not root:
        import platformdirs

        root = platformdirs.user_data_dir(APP_NAME, appauthor=False)
    return Path(root) / library_file(fidelity)


def _installed(path: Path) -> bool:
    """Whether *path* lies in an installed package (site-packages; an editable checkout's ``src/`` is not)."""
    return any(part in ("site-packages", "dist-packages") for part in path.resolve().parts)


def calibration_settings(fidelity: str | Fidelity = Fidelity.LOW) -> SimConfig:
    """The solver settings a new library of *fidelity* is calibrated at: the fidelity's own."""
    return fidelity_config(fidelity)


def _fidelities_at(config: SimConfig) -> tuple[Fidelity, ...]:
    """The fidelities that step as *config* does."""
    return tuple(f for f in Fidelity if not _differences(config, f.config))


def _differences(a: SimConfig, b: SimConfig) -> list[str]:
    return [f"{name} {getattr(a, name)!r} ≠ {getattr(b, name)!r}" for name in STEPPING_FIELDS
            if not math.isclose(float(getattr(a, name)), float(getattr(b, name)), rel_tol=1e-9, abs_tol=0.0)]


@dataclass(frozen=True)
class MaterialLibrary(Mapping[str, Material]):
    """Calibrated powders by name, with the solver settings they were calibrated at (a read-only mapping
    name → :class:`Material`).

    :param materials: the powders, in order.
    :param settings: the solver settings of their calibration.
    :param path: the file it was read from (the user's file for a merged library; ``None`` if built).
    :param version: the file format's version.
    :param sources: the file each powder came from.
    """

    materials: tuple[Material, ...] = ()
    settings: SimConfig = field(default_factory=calibration_settings)  # low fidelity's
    path: Path | None = None
    version: int = LIBRARY_VERSION
    sources: Mapping[str, Path] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not all(isinstance(m, Material) for m in self.materials):
            raise InputError(f"materials: {self.materials!r} must be Material objects")
        names = [m.name for m in self.materials]
        if len(set(names)) != len(names):
            twice = next(n for n in names if names.count(n) > 1)
            raise InputError(f"materials: {twice!r} is in {self.path or 'the library'} twice; a library holds each "
                             f"name once (merge or rename them)")

    # ------------------------------------------------------------------------------ mapping
    def __getitem__(self, name: str) -> Material:
        for m in self.materials:
            if m.name == name:
                return m
        raise KeyError(name)

    def __iter__(self) -> Iterator[str]:
        return (m.name for m in self.materials)

    def __len__(self) -> int:
        return len(self.materials)

    def material(self, name: str) -> Material:
        """The powder called *name*; ``ValueError`` lists the choices otherwise."""
        if name not in self:
            raise InputError(f"material: {name!r} is not in the library; choose one of {', '.join(self)}")
        return self[name]

    # ------------------------------------------------------------------------------ files
    @classmethod
    def read(cls, path: str | Path) -> MaterialLibrary:
        """The library in the file *path*; a file that is not one is a ``ValueError`` naming it."""
        from powder_codesign.utils.io import read_json

        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"material library {path} not found; run 'powder-codesign materials "
                                    f"calibrate NAME=AOR' to create one")
        data = read_json(path, "a material library")
        if not isinstance(data, dict) or not isinstance(data.get("materials"), list):
            raise InputError(f"{path}: not a material library (a JSON object with a 'materials' list is required)")
        version = data.get("version", LIBRARY_VERSION)
        if version != LIBRARY_VERSION:
            raise InputError(f"{path}: library version {version!r} is not supported (this version reads "
                             f"{LIBRARY_VERSION})")
        try:
            materials = tuple(Material.from_dict(m) for m in data["materials"])
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise InputError(f"{path}: a material of the library is malformed ({type(exc).__name__}: {exc})") from None
        try:
            settings = SimConfig(**data["settings"]) if data.get("settings") else calibration_settings()
        except (TypeError, ValueError) as exc:
            raise InputError(f"{path}: its solver settings are malformed ({exc})") from None
        return cls(materials, settings, path, int(version), {m.name: path for m in materials})

    def to_dict(self) -> dict[str, Any]:
        return {"version": self.version, "settings": self.settings.to_dict(),
                "materials": [m.to_dict() for m in self.materials]}

    def write(self, path: str | Path | None = None) -> Path:
        """Write the library atomically to *path* (default: the file it was read from). Nothing inside an
        installed package is ever written (an editable checkout's ``data/materials.json`` may be: that is
        how the shipped library is regenerated)."""
        from powder_codesign.utils.io import atomic_write_json

        target = Path(path) if path is not None else self.path
        if target is None:
            raise InputError("path: this library was not read from a file; give the file to write")
        if _installed(target):
            raise InputError(f"path: {target} is inside the installed package, which a reinstall replaces; write "
                             f"to the user library {user_path()} (the default) or another file")
        atomic_write_json(target, self.to_dict())
        return target

    # ------------------------------------------------------------------------------ combining
    @classmethod
    def shipped(cls, fidelity: str | Fidelity = Fidelity.LOW) -> MaterialLibrary:
        return cls.read(shipped_path(fidelity))

    @classmethod
    def load(cls, path: str | Path | None = None, fidelity: str | Fidelity = Fidelity.LOW) -> MaterialLibrary:
        """The library at *path*, or (default) *fidelity*'s shipped library with the user's merged over it."""
        if path is not None:
            return cls.read(path)
        library = cls.shipped(fidelity)
        user = user_path(fidelity)
        return library.merged(cls.read(user)) if user.is_file() else library

    def merged(self, other: MaterialLibrary) -> MaterialLibrary:
        """This library with *other*'s powders over it (a name in both: *other*'s, in place; new ones
        appended); the result is *other*'s file. Libraries calibrated at other settings are not merged."""
        changed = _differences(self.settings, other.settings)
        if changed:
            raise InputError(f"library: {other.path or 'the new library'} was calibrated at other solver settings "
                             f"than {self.path or 'this library'} ({', '.join(changed)}); recalibrate its powders")
        return self.updated(other.materials, other.path, other.sources)

    def updated(self, materials: Sequence[Material], path: Path | None = None,
                sources: Mapping[str, Path] | None = None) -> MaterialLibrary:
        """This library with *materials* replacing their namesakes (in place) or appended."""
        fresh = {m.name: m for m in materials}
        out = tuple(fresh.pop(m.name, m) for m in self.materials) + tuple(fresh.values())
        where = {**self.sources, **(sources or {m.name: path for m in materials if path is not None})}
        return MaterialLibrary(out, self.settings, path if path is not None else self.path, self.version, where)

    def only(self, names: Sequence[str]) -> MaterialLibrary:
        """The powders *names* alone (a file of a user's own powders)."""
        return MaterialLibrary(tuple(self.material(n) for n in names), self.settings, self.path, self.version,
                               {n: self.sources[n] for n in names if n in self.sources})

    # ------------------------------------------------------------------------------ validity
    def solver_config(self, fidelity: str | Fidelity = Fidelity.LOW) -> SimConfig:
        """The *fidelity*'s settings with the solver fields these powders were calibrated at (for a library
        calibrated at other settings than the shipped one's, e.g. to compare solvers)."""
        return fidelity_config(fidelity).with_stepping_of(self.settings)

    @property
    def fidelities(self) -> tuple[Fidelity, ...]:
        """The fidelities whose stepping these powders were calibrated at (none, one or both)."""
        return _fidelities_at(self.settings)

    def check(self, config: SimConfig) -> None:
        """Refuse to run at solver settings *config* other than those the powders were calibrated at."""
        changed = _differences(self.settings, config)
        if changed:
            running = next(iter(_fidelities_at(config)), None)
            fix = (f"use the library calibrated at this stepping ({library_file(running)}) or recalibrate them "
                   f"('powder-codesign materials calibrate --fidelity {running}')" if running is not None
                   else "recalibrate them ('powder-codesign materials calibrate')")
            raise InputError(f"library: {self.path or 'the material library'} was calibrated at other solver "
                             f"settings ({', '.join(changed)}; library ≠ running); its powders would not have "
                             f"their angles of repose: {fix}")


def load_library(path: str | Path | None = None, fidelity: str | Fidelity = Fidelity.LOW) -> MaterialLibrary:
    """The materials of the file *path*, or (default) *fidelity*'s shipped library with the user's merged
    over it."""
    return MaterialLibrary.load(path, fidelity)
