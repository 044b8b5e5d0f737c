"""Powders: particle parameters and materials characterised by their angle of repose (SPEC §2.1); their
library and its file are :mod:`powder_codesign.sim.library`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from powder_codesign.errors import InputError
from powder_codesign.sim import kernels as K
from powder_codesign.utils import checks

DYNAMIC_RATIO = 0.8  # friction_dynamic = 0.8 · friction_static (and the same for the wall), as calibrated
IN_DISTRIBUTION_NAMES = ("sand", "salt", "sugar", "semolina")  # assigned to these AoR in order (SPEC §2.1)
IN_DISTRIBUTION_AOR = (28.0, 32.0, 36.0, 41.0)


@dataclass(frozen=True)
class ParticleParams:
    """Contact parameters of one powder model.

    :param friction_static: static friction coefficient between particles.
    :param friction_dynamic: dynamic friction coefficient between particles.
    :param cohesion: stiffness (0–1 per iteration) of the short-range attraction between particles.
    :param cohesion_range: gap (mm) over which cohesion acts.
    :param wall_friction_static: static friction against the tool.
    :param wall_friction_dynamic: dynamic friction against the tool.
    :param damping: velocity damping (1/s).
    """

    friction_static: float = 0.6
    friction_dynamic: float = 0.5
    cohesion: float = 0.0
    cohesion_range: float = 0.05
    wall_friction_static: float = 0.5
    wall_friction_dynamic: float = 0.4
    damping: float = 1.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not (checks.is_number(value) and np.isfinite(value) and value >= 0):
                raise InputError(f"{name}: {value!r} must be a finite number ≥ 0")
        if self.cohesion > 1:
            raise InputError(f"cohesion: {self.cohesion} must be in [0, 1]")

    def kernel_material(self) -> K.Material:
        """The kernels' material parameters (dynamic friction never above static)."""
        return K.Material(float(self.friction_static), float(min(self.friction_dynamic, self.friction_static)),
                          float(self.cohesion), float(self.cohesion_range), float(self.wall_friction_static),
                          float(min(self.wall_friction_dynamic, self.wall_friction_static)), float(self.damping))

    @classmethod
    def from_friction(cls, friction: float | None = None, cohesion: float | None = None,
                      wall_friction: float | None = None) -> ParticleParams:
        """Parameters from static frictions as the calibration ties them: *friction* between particles and
        *wall_friction* against the tool, each with its dynamic friction :data:`DYNAMIC_RATIO` × static;
        what is not given keeps its default."""
        changes: dict[str, float] = {}
        if friction is not None:
            changes.update(friction_static=friction, friction_dynamic=DYNAMIC_RATIO * friction)
        if wall_friction is not None:
            changes.update(wall_friction_static=wall_friction, wall_friction_dynamic=DYNAMIC_RATIO * wall_friction)
        if cohesion is not None:
            changes["cohesion"] = cohesion
        return cls(**changes)

    @property
    def key(self) -> str:
        """Short stable identifier of the parameter values (for caches)."""
        return "-".join(f"{v:.4g}" for v in asdict(self).values())


@dataclass(frozen=True)
class Material:
    """A powder: its target angle of repose and its calibrated parameter sets.

    :param name: identifier, e.g. ``sand``.
    :param aor_deg: target (measured, real) angle of repose in degrees.
    :param parameter_sets: calibrated particle parameters (K per material; an episode draws one).
    :param measured_aor_deg: the simulator's AoR for each parameter set.
    :param in_distribution: part of the training range F_r = [28°, 41°].
    :param note: where the target AoR comes from.
    """

    name: str
    aor_deg: float
    parameter_sets: tuple[ParticleParams, ...] = field(default_factory=tuple)
    measured_aor_deg: tuple[float, ...] = field(default_factory=tuple)
    in_distribution: bool = True
    note: str = ""

    def __post_init__(self) -> None:
        checks.identifier(self.name, "name")
        if not (checks.is_number(self.aor_deg) and 10.0 <= float(self.aor_deg) <= 70.0):
            raise InputError(f"aor_deg: {self.aor_deg!r} for {self.name!r} is outside the supported 10–70°")
        for aor in self.measured_aor_deg:
            checks.number(aor, f"measured_aor_deg of {self.name!r}", 0.0, 90.0)
        if not isinstance(self.in_distribution, bool):
            raise InputError(f"in_distribution: {self.in_distribution!r} for {self.name!r} must be true or false")
        if not isinstance(self.note, str):
            raise InputError(f"note: {self.note!r} for {self.name!r} must be a string")
        if len(self.measured_aor_deg) not in (0, len(self.parameter_sets)):
            raise InputError(f"measured_aor_deg: {len(self.measured_aor_deg)} values for "
                             f"{len(self.parameter_sets)} parameter sets")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["parameter_sets"] = [asdict(p) for p in self.parameter_sets]
        d["measured_aor_deg"] = list(self.measured_aor_deg)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Material:
        return cls(
            name=d["name"],
            aor_deg=d["aor_deg"],
            parameter_sets=tuple(ParticleParams(**p) for p in d.get("parameter_sets", [])),
            measured_aor_deg=tuple(d.get("measured_aor_deg", [])),
            in_distribution=d.get("in_distribution", True),
            note=d.get("note", ""),
        )


def load_library(path: str | Path | None = None, fidelity: str | None = None):
    """The :class:`~powder_codesign.sim.library.MaterialLibrary` at *path*, or (default) *fidelity*'s shipped
    library with the user's merged over it (default: the training fidelity's)."""
    from powder_codesign.sim.library import MaterialLibrary

    return MaterialLibrary.load(path) if fidelity is None else MaterialLibrary.load(path, fidelity)


def get_material(name: str, library: Mapping[str, Material] | None = None) -> Material:
    """The material called *name*; ``ValueError`` lists the choices otherwise."""
    library = library if library is not None else load_library()
    if name not in library:
        raise InputError(f"material: {name!r} is not in the library; choose one of {', '.join(library)}")
    return library[name]
