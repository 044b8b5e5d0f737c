"""Solver settings and the two fidelity presets (SPEC §2): one simulator, two configurations."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from enum import Enum
from typing import Any

from powder_codesign.errors import InputError
from powder_codesign.sim import kernels as K

GRAVITY = 9810.0  # mm/s²
#: The settings that make a stepping: a powder's angle of repose depends on them (its library records them)
#: and a bed settles differently under them.
STEPPING_FIELDS = ("radius_mm", "dt", "iterations", "sor", "shock", "sleep_speed", "sleep_time", "wake_speed",
                   "wake_angle_deg")


@dataclass(frozen=True)
class SimConfig:
    """Settings of the granular solver and of the bench around the tool.

    :param radius_mm: particle radius (mm).
    :param particle_mass_mg: mass of one particle (mg); at most 0.05 mg so that 15 mg is ≥ 300 particles.
    :param dt: substep (s).
    :param iterations: Jacobi constraint iterations per substep.
    :param sor: over-relaxation factor of the Jacobi averaging.
    :param shock: shock-propagation strength (mass scaling e^(shock·h/d) along effective gravity).
    :param skin: extra neighbour-list radius as a fraction of the radius (lists rebuild on displacement).
    :param max_neighbours: neighbour-list capacity per particle.
    :param rest_speed: the powder is at rest when every particle is slower than this (mm/s)...
    :param rest_time: ...for this long (s).
    :param sleep_speed: a particle slower than this (mm/s; 0: never) in the tool frame...
    :param sleep_time: ...for this long (s), while the tool does not translate, falls asleep: it is not
        solved, and its neighbours treat it as fixed, until the tool translates, has pitched by
        ``wake_angle_deg`` since, or a particle faster than ``wake_speed`` (mm/s) touches it.
    :param wake_speed: see ``sleep_speed``.
    :param wake_angle_deg: see ``sleep_speed``.
    :param remove_margin: a particle this far (mm) below the tool's lowest point has left it.
    :param balance: high fidelity: the balance's settling response and noise (the reading); in low
        fidelity the reading is the mass that reached the vial. Both count what a particle's free flight
        lands in the vial's opening, the rest as spilled.
    :param vial_drop_mm: height of the tool tip above the vial opening (mm).
    :param vial_offset_mm: horizontal distance of the vial's axis ahead of the tip at rest, along the tool
        axis (mm): where the powder's stream lands. Powder leaves the tip at 0.1–0.2 m/s (it slides off
        the tilted bowl and the shake's return pushes it forward at up to 0.12 m/s) and lands 4–12 mm ahead
        of the tip (median 6.7 mm, sand under 10 maximal steps, measured): centred under the tip, a 20 mm
        vial caught only two thirds of it, so the twin, like an operator, puts the vial under the stream.
    :param vial_diameter_mm: inner diameter of the vial (mm).
    :param balance_tau: first-order settling time constant of the balance (s).
    :param readability_mg: balance readability (mg).
    :param noise_mg: standard deviation of the balance noise (mg).
    :param max_balance_wait: longest wait for the balance after the powder rests (s).
    :param bed_mean_limit: the bed check (SPEC §2.2): a brim-full settled bed's mean overlap must stay below
        this (a fraction of the grain diameter; high fidelity 2 %, low fidelity 3 %)...
    :param bed_max_limit: ...and its largest overlap below this (10 %, 20 %). A calibration keeps only the
        parameter sets whose beds pass it.
    """

    radius_mm: float = 0.18
    particle_mass_mg: float = 0.05
    dt: float = 1.0 / 2000.0
    iterations: int = 3
    sor: float = 1.7
    shock: float = 0.0
    skin: float = 0.5
    max_neighbours: int = 32
    rest_speed: float = 5.0
    rest_time: float = 0.02
    sleep_speed: float = 0.0
    sleep_time: float = 0.01
    wake_speed: float = 5.0
    wake_angle_deg: float = 0.5
    remove_margin: float = 1.0
    balance: bool = False
    vial_drop_mm: float = 40.0
    vial_offset_mm: float = 5.0
    vial_diameter_mm: float = 20.0
    balance_tau: float = 0.3
    readability_mg: float = 0.1
    noise_mg: float = 0.05
    max_balance_wait: float = 1.5
    bed_mean_limit: float = 0.02
    bed_max_limit: float = 0.10

    def __post_init__(self) -> None:
        positive = ("radius_mm", "particle_mass_mg", "dt", "sor", "rest_speed", "rest_time", "vial_drop_mm",
                    "vial_diameter_mm", "balance_tau", "readability_mg")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise ValueError(f"{name}: {value!r} must be a positive number")
        if not (isinstance(self.vial_offset_mm, (int, float)) and abs(self.vial_offset_mm) < self.vial_diameter_mm):
            raise ValueError(f"vial_offset_mm: {self.vial_offset_mm!r} must be a number within ±vial_diameter_mm")
        if self.particle_mass_mg > 0.05 + 1e-12:
            raise ValueError(f"particle_mass_mg: {self.particle_mass_mg} exceeds 0.05 mg (milligram resolution)")
        for name in ("sleep_speed", "wake_angle_deg"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: {value!r} must be a finite number ≥ 0")
        for name in ("sleep_time", "wake_speed"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: {value!r} must be a positive number")
        for name in ("bed_mean_limit", "bed_max_limit"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value < 1):
                raise ValueError(f"{name}: {value!r} must be a fraction of the diameter in (0, 1)")
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise ValueError(f"iterations: {self.iterations!r} must be an integer ≥ 1")
        if not 0 < self.sor < 2:
            raise ValueError(f"sor: {self.sor} must be in (0, 2)")
        if self.dt > self.radius_mm / 100.0:
            raise ValueError(f"dt: {self.dt} s is too large for radius {self.radius_mm} mm (≤ radius/100 s)")

    def solver(self) -> K.Solver:
        """The kernels' solver settings."""
        return K.Solver(float(self.dt), int(self.iterations), float(self.sor), float(self.shock),
                        float(self.radius_mm), float(self.skin * self.radius_mm), GRAVITY, float(self.rest_speed),
                        max(1, round(self.rest_time / self.dt)), float(self.sleep_speed),
                        max(1, round(self.sleep_time / self.dt)), float(self.wake_speed),
                        math.radians(self.wake_angle_deg))

    @property
    def stepping(self) -> str:
        """The stepping in words, e.g. ``0.5 ms × 2 iterations, sleeping``."""
        return (f"{1000 * self.dt:g} ms × {self.iterations} iterations" + (", sleeping" if self.sleep_speed > 0 else "")
                + (f", shock {self.shock:g}" if self.shock else ""))

    def with_stepping_of(self, other: SimConfig) -> SimConfig:
        """These settings with *other*'s stepping (:data:`STEPPING_FIELDS`)."""
        return replace(self, **{f: getattr(other, f) for f in STEPPING_FIELDS})

    def bed_passes(self, mean: float, worst: float) -> bool:
        """Whether a bed of mean and largest overlap *mean*, *worst* (fractions of the diameter) passes this
        fidelity's bed check."""
        return mean < self.bed_mean_limit and worst < self.bed_max_limit

    def replace(self, **changes: Any) -> SimConfig:
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# Each fidelity may have its own stepping (SPEC §2.2), with its own calibrated library: PBD friction depends
# on the substep, the iteration count and sleeping, so a material calibrated at one setting flows
# differently at another (measured: the same powder and script dispensed 7.2 mg at 1 ms / 3 iterations and
# 1.7 mg at 0.5 ms / 4 iterations). Today both step alike, at 0.5 ms with 3 iterations, which keeps the
# brim-full beds of the micro-spoon below high fidelity's check of 2 % mean and 10 % max overlap (sand about
# 1.8 % / 9 %); high fidelity waits longer for the powder to rest and adds the balance (settling response
# and noise). Every cheaper low-fidelity stepping measured leaves physics behind (docs/sim.md, "Low
# fidelity's own stepping"; benchmarks/stepping_candidates.py, benchmarks/fidelity_agreement.py): 1 ms
# steps fail low fidelity's check of 3 % / 20 % at 3, 4 and 6 iterations and 0.75 ms at 3 (a bed's
# compression grows as dt² over the iterations); 0.5 ms with 2 iterations packs a silo's column to 0.94 of
# the grains' volume and weakens a full ring's holdback; sleeping particles (1 mm/s, 25 % cheaper) keep a
# tilted spoon's powder past its angle of repose (salt first pours at 39° in one bed of three).
# Shock propagation is off in both: it packed the beds tighter but held a tilted layer's weight off the
# grains at the lip, so the tool kept its powder far past the AoR. "Small steps" (1/3 ms, one iteration)
# packs as well but its single Jacobi pass cannot hold a heap: the AoR test gives 10–16° for any friction.
class Fidelity(str, Enum):
    """The two fidelities (SPEC §2): ``low`` trains, ``high`` is the bench's digital twin. A member is its
    name (``Fidelity.LOW == "low"``), so files and the CLI hold plain names."""

    LOW = "low"
    HIGH = "high"

    def __str__(self) -> str:
        return self.value

    @property
    def config(self) -> SimConfig:
        """The solver settings of this fidelity."""
        return FIDELITIES[self]

    @classmethod
    def parse(cls, name: str | Fidelity, field_name: str = "fidelity") -> Fidelity:
        """The fidelity called *name*; anything else is a ``ValueError`` naming the choices."""
        try:
            return cls(name)
        except ValueError:
            raise InputError(f"{field_name}: {name!r} is not a fidelity; choose one of "
                             f"{', '.join(FIDELITY_NAMES)}") from None


#: The fidelity names, in order (the training fidelity first).
FIDELITY_NAMES: tuple[str, ...] = tuple(f.value for f in Fidelity)

FIDELITIES: dict[str, SimConfig] = {
    Fidelity.LOW: SimConfig(bed_mean_limit=0.03, bed_max_limit=0.20),
    Fidelity.HIGH: SimConfig(balance=True, rest_speed=2.0, rest_time=0.05),
}


def fidelity_config(name: str | Fidelity) -> SimConfig:
    """The preset called *name* (``low`` or ``high``)."""
    return FIDELITIES[Fidelity.parse(name)]
