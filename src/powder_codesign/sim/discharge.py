"""Discharge of a flat-bottomed silo through a circular orifice: the classical check granular solvers are
validated on (SPEC §2.2), independent of any tool.

Beverloo's law (Beverloo, Leniger & van de Velde 1961; Nedderman 1992) gives the steady mass flow rate
through an orifice of diameter D in the flat bottom of a silo wider than about 2.5 D as

    W = C · ρ_b · √g · (D − k·d)^(5/2),

with ρ_b the bulk density, d the grain diameter, C ≈ 0.5–0.7 and k ≈ 1.3–2 (spheres ≈ 1.5). The rate does
not depend on the fill height above about one silo diameter. Orifices narrower than about 4–5 grain
diameters clog: arches span them and the flow stops for good (To, Lai & Pak 2001; Zuriguel et al. 2005).
:func:`discharge` measures W at the solver's production settings; :func:`fit_beverloo` fits C and k to
several orifices the way the literature does, by a straight line through W^(2/5) against D.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from powder_codesign.errors import InputError
from powder_codesign.sim import motion
from powder_codesign.sim.config import GRAVITY, SimConfig
from powder_codesign.sim.materials import ParticleParams
from powder_codesign.sim.particles import ParticleSystem
from powder_codesign.sim.sdf_grid import SdfGrid, sample_sdf
from powder_codesign.utils import checks


@dataclass(frozen=True)
class Silo:
    """A cylindrical silo (mm): inner *radius*, a flat bottom plate of *plate* thickness (its top at z = 0)
    and a side wall of *wall* thickness up to *height*, filled to *fill_height* (before it settles). The
    default is 6 mm wide, wider than 2.4 orifices of up to 7 grains, and filled about as high as wide."""

    radius: float = 3.0
    height: float = 9.0
    fill_height: float = 6.0
    plate: float = 0.5
    wall: float = 1.0

    def __post_init__(self) -> None:
        for name in ("radius", "height", "fill_height", "plate", "wall"):
            checks.number(getattr(self, name), name, 0.0, 1e3, low_open=True, high_open=True)
        if self.fill_height > self.height:
            raise InputError(f"fill_height: {self.fill_height} must not exceed height {self.height}")


@lru_cache(maxsize=8)
def silo_grid(silo: Silo, orifice_mm: float, spacing: float = 0.1, margin: float = 0.8) -> SdfGrid:
    """The silo's signed distance (negative inside the solid) with a centred orifice of *orifice_mm*
    diameter (0: closed), tabulated like a tool's."""
    outer = silo.radius + silo.wall

    def distance(points: np.ndarray) -> np.ndarray:
        rho, z = np.hypot(points[..., 0], points[..., 1]), points[..., 2]

        def ring(r0: float, r1: float, z0: float, z1: float) -> np.ndarray:
            """Exact signed distance of the solid of revolution r0 ≤ ρ ≤ r1, z0 ≤ z ≤ z1 (a box in (ρ, z))."""
            dr = np.maximum(r0 - rho, rho - r1)
            dz = np.maximum(z0 - z, z - z1)
            return np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0)) + np.minimum(np.maximum(dr, dz), 0.0)

        return np.minimum(ring(orifice_mm / 2.0, outer, -silo.plate, 0.0),
                          ring(silo.radius, outer, -silo.plate, silo.height))

    return SdfGrid.tabulate(distance, [-outer - margin, -outer - margin, -silo.plate - margin],
                            [outer + margin, outer + margin, silo.height + margin], spacing)


@dataclass(frozen=True)
class Discharge:
    """One discharge: what left the orifice and when."""

    orifice_mm: float
    grain_mm: float
    loaded: int  # particles settled in the silo before the orifice opened
    bulk_density_mg_mm3: float  # of the settled fill, in its middle
    exit_times_s: np.ndarray  # when each particle that left passed the orifice, sorted, from the opening
    duration_s: float
    particle_mass_mg: float
    wall_s: float

    @property
    def ratio(self) -> float:
        """The orifice's diameter in grain diameters, D/d."""
        return self.orifice_mm / self.grain_mm

    def rate_mg_s(self, window: tuple[float, float] = (0.05, 0.3)) -> float:
        """The steady mass flow rate (mg/s): a line through the cumulative discharge between the *window*
        fractions of the load (after the start-up transient, before the fill runs low); 0 if fewer than
        window[1] of the load left (a clog)."""
        t = self.exit_times_s
        lo, hi = (round(f * self.loaded) for f in window)
        if len(t) < hi or hi - lo < 10:
            return 0.0
        slope = np.polyfit(t[lo:hi], np.arange(lo, hi), 1)[0]
        return float(slope * self.particle_mass_mg)

    def flowing_at_end(self, tail_s: float = 0.1) -> bool:
        """Whether any particle left in the last *tail_s* of the run (a clogged orifice passes none)."""
        return bool(len(self.exit_times_s)) and bool(self.exit_times_s[-1] > self.duration_s - tail_s)

    @property
    def discharged_fraction(self) -> float:
        return len(self.exit_times_s) / self.loaded


def _fill(silo: Silo, grid: SdfGrid, radius: float, rng: np.random.Generator) -> np.ndarray:
    """Centres filling the silo to its fill height in loose hexagonal layers, each layer in the hollows of
    the one below (ABC stacking), so that the column does not collapse when released (a simple cubic stack
    of a tall column does, and pops its top out of the silo), each clear of the walls by more than its
    radius."""
    a = 2.0 * radius * 1.1  # in-plane spacing
    dz = math.sqrt(max(4.0 * radius**2 - a * a / 3.0, 0.0)) * 1.01  # layer spacing: resting in the hollows
    rows = int(silo.radius / (a * math.sqrt(3) / 2)) + 2
    j, i = np.meshgrid(np.arange(-rows, rows + 1), np.arange(-rows - 1, rows + 2), indexing="ij")
    base = np.column_stack([(i + 0.5 * (j % 2)).ravel() * a, j.ravel() * a * math.sqrt(3) / 2])
    shifts = np.array([[0.0, 0.0], [a / 2, a / (2 * math.sqrt(3))], [a, a / math.sqrt(3)]])
    layers = [np.column_stack([base + shifts[k % 3], np.full(len(base), 1.05 * radius + k * dz)])
              for k in range(int((silo.fill_height - radius) / dz) + 1)]
    points = np.concatenate(layers)
    points = points + rng.uniform(-0.01, 0.01, size=points.shape) * radius
    clear = np.array([sample_sdf(grid.values, grid.origin, grid.spacing, *q)[0] for q in points])
    inside = np.hypot(points[:, 0], points[:, 1]) < silo.radius
    return points[inside & (clear > 1.1 * radius)]


def discharge(params: ParticleParams, config: SimConfig, orifice_mm: float, silo: Silo | None = None,
              duration_s: float = 0.6, settle_s: float = 0.3, seed: int = 0) -> Discharge:
    """Settle *params* powder in the closed *silo* at the solver settings *config*, open a centred orifice of
    *orifice_mm* and let it flow for *duration_s*; the time each particle passed the orifice is recorded."""
    silo = silo or Silo()
    d = 2.0 * config.radius_mm
    checks.number(orifice_mm, "orifice_mm", 0.0, 2.0 * silo.radius - 2.0 * d, low_open=True, high_open=True)
    start = time.perf_counter()
    body = {"body_a": silo.radius + silo.wall, "body_c": silo.plate}
    closed = ParticleSystem(silo_grid(silo, 0.0), config, **body)
    closed.load(_fill(silo, closed.grid, config.radius_mm, np.random.default_rng(seed)), params)
    closed.run(motion.hold(0.0, settle_s, config.dt), settle=True)
    bed = closed.positions()
    rho = np.hypot(bed[:, 0], bed[:, 1])
    bed, rho = bed[rho < silo.radius], rho[rho < silo.radius]  # not the odd grain that came to rest on the wall's top
    top = float(np.median(bed[:, 2])) * 2.0  # the fill's height (robust to a grain resting higher)
    middle = (rho < silo.radius - 2 * d) & (bed[:, 2] > 2 * d) & (bed[:, 2] < top - 2 * d)
    volume = math.pi * (silo.radius - 2 * d) ** 2 * (top - 4 * d)
    bulk = float(middle.sum() * config.particle_mass_mg / volume)
    system = ParticleSystem(silo_grid(silo, float(orifice_mm)), config, **body)
    system.load(bed, params)
    system.run(motion.hold(0.0, duration_s, config.dt))
    left = ~system.in_scene
    # a particle is removed a little below the plate: its crossing of z = −plate is the exit time
    rows = system.removal[left]
    z, vz = rows[:, 3], rows[:, 6]
    back = np.where(vz < 0, (-silo.plate - z) / np.minimum(vz, -1e-9), 0.0)  # time since it passed the plate
    times = np.sort(np.clip(rows[:, 0] * config.dt - np.clip(back, 0.0, None), 0.0, None))
    return Discharge(float(orifice_mm), d, len(bed), bulk, times, duration_s, config.particle_mass_mg,
                     time.perf_counter() - start)


@dataclass(frozen=True)
class BeverlooFit:
    """C and k of Beverloo's law fitted to several discharges, and the fit's coefficient of determination."""

    C: float
    k: float
    r2: float


def fit_beverloo(runs: list[Discharge]) -> BeverlooFit:
    """Fit W^(2/5) = (C ρ_b √g)^(2/5) (D − k d) by least squares over *runs* that flowed (rate > 0)."""
    flowing = [r for r in runs if r.rate_mg_s() > 0]
    if len(flowing) < 3:
        raise InputError(f"runs: {len(flowing)} flowing discharges; a Beverloo fit needs at least 3")
    D = np.array([r.orifice_mm for r in flowing])
    y = np.array([r.rate_mg_s() for r in flowing]) ** 0.4
    slope, intercept = np.polyfit(D, y, 1)
    residual = y - (slope * D + intercept)
    r2 = 1.0 - float(residual @ residual) / float(((y - y.mean()) ** 2).sum())
    bulk = float(np.mean([r.bulk_density_mg_mm3 for r in flowing]))
    d = flowing[0].grain_mm
    return BeverlooFit(C=float(slope**2.5 / (bulk * math.sqrt(GRAVITY))), k=float(-intercept / (slope * d)), r2=r2)
