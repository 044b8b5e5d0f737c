"""Angle-of-repose test in the simulator (SPEC §2.1): the fixed-base cone (pedestal) method.

Particles are poured in small batches from just above the centre of a circular pedestal whose top is
the plane z = 0; powder that rolls off the edge falls past z = −(body_c + remove_margin) and is removed
by the kernel. Once the heap is full (the last batches no longer add to it) it settles, and the heap
angle is fitted to its free surface:

- the surface is the highest particle in each cell of a polar grid (radial bins × azimuthal sectors);
- the angle is atan of the negated slope of a Theil–Sen line z(ρ) through those points, over the flank
  ρ ∈ [0.3 R, 0.9 R] (the rounded apex and the ragged base rim left out).

A robust line fit of the whole flank was chosen over atan(h/R): h is set by the few top particles and R
by the pedestal's edge, where the powder overhangs by a particle or two, so atan(h/R) is a two-point
estimate that moves by degrees with a single particle; the flank fit uses a few hundred surface points
and ignores outliers. atan(h/R) is kept in the result as a cross-check.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy import stats
from scipy.spatial import cKDTree

from powder_codesign.errors import InputError
from powder_codesign.sim import motion
from powder_codesign.sim.config import Fidelity, SimConfig, fidelity_config
from powder_codesign.sim.materials import ParticleParams
from powder_codesign.sim.particles import ParticleSystem
from powder_codesign.sim.sdf_grid import SdfGrid
from powder_codesign.utils import checks


@dataclass(frozen=True)
class AorSetup:
    """Geometry and pouring schedule of the pedestal test.

    :param pedestal_radius: radius R of the pedestal (mm).
    :param pedestal_height: height of the tabulated pedestal below its top at z = 0 (mm).
    :param bump_radius: radius of the hemispheres glued on the top to roughen it (mm; 0: a flat top).
    :param batch: particles per pour batch.
    :param batch_time: simulated time between batches (s).
    :param drop_height: height of a batch's lowest layer above the current heap top (mm).
    :param pour_radius: radius of the disc above the centre the batch is placed in (mm).
    :param max_particles: most particles poured in one test.
    :param full_window: the heap is full once the last *full_window* batches added...
    :param full_gain: ...fewer than this fraction of their particles to it.
    :param settle_time: longest final settling time (s).
    :param radial_bins: radial bins of the surface grid over [0, R].
    :param sectors: azimuthal sectors of the surface grid.
    :param fit_range: flank used by the fit, as fractions of R.
    """

    pedestal_radius: float = 2.5
    pedestal_height: float = 1.0
    bump_radius: float = 0.18
    batch: int = 50
    batch_time: float = 0.05
    drop_height: float = 0.6
    pour_radius: float = 0.7
    max_particles: int = 1800
    full_window: int = 3
    full_gain: float = 0.2
    settle_time: float = 0.4
    radial_bins: int = 14
    sectors: int = 16
    fit_range: tuple[float, float] = (0.3, 0.9)

    def __post_init__(self) -> None:
        for name in ("pedestal_radius", "pedestal_height", "batch_time", "drop_height", "pour_radius",
                     "settle_time"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise InputError(f"{name}: {value!r} must be a positive number")
        for name in ("batch", "max_particles", "full_window", "radial_bins", "sectors"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise InputError(f"{name}: {value!r} must be an integer ≥ 1")
        lo, hi = self.fit_range
        if not 0.0 <= lo < hi <= 1.0:
            raise InputError(f"fit_range: {self.fit_range!r} must be (lo, hi) with 0 ≤ lo < hi ≤ 1")


@dataclass(frozen=True)
class AorFit:
    """The heap-angle fit: the angle atan(h/R) from the apex height h, and the flank's surface points (ρ, z)
    with the Theil–Sen line z = intercept + slope·ρ through them (its angle is the cross-check)."""

    angle_deg: float
    height_mm: float
    flank_angle_deg: float
    slope: float
    intercept: float
    surface: np.ndarray = field(compare=False, repr=False)  # (m, 2) ρ, z of the flank's surface points


@dataclass(frozen=True)
class AorResult:
    """Outcome of one angle-of-repose test (angle in degrees, positions in mm)."""

    angle_deg: float
    fit: AorFit
    positions: np.ndarray = field(compare=False, repr=False)
    poured: int = 0
    substeps: int = 0
    seed: int = 0
    pedestal_radius: float = 2.5
    wall_s: float = field(default=0.0, compare=False)


def bump_centres(radius: float, bump_radius: float, seed: int = 12345) -> np.ndarray:
    """Centres (x, y) of the glued hemispheres that roughen the pedestal top: random sequential placement,
    at least 2.2 bump radii apart, inside the pedestal (a fixed seed: every test has the same pedestal)."""
    rng = np.random.default_rng(seed)
    gap = 2.2 * bump_radius
    reach = radius - bump_radius
    tries = rng.uniform(-reach, reach, size=(int(40 * (reach / gap) ** 2) + 100, 2))
    tries = tries[np.hypot(tries[:, 0], tries[:, 1]) <= reach]
    kept: list[np.ndarray] = []
    for c in tries:
        if not kept or np.min(np.hypot(*(np.asarray(kept) - c).T)) >= gap:
            kept.append(c)
    return np.asarray(kept)


@lru_cache(maxsize=4)
def pedestal_grid(radius: float, height: float, bump_radius: float = 0.0, spacing: float = 0.05,
                  margin: float = 0.8) -> SdfGrid:
    """A solid cylinder of *radius* with its top at z = 0 and its bottom at z = −*height*, its top roughened
    with hemispheres of *bump_radius* (0: flat), tabulated with *spacing* and *margin* (mm)."""
    lo = np.array([-radius - margin, -radius - margin, -height - margin])
    hi = np.array([radius + margin, radius + margin, margin + bump_radius])
    shape = np.ceil((hi - lo) / spacing).astype(int) + 1
    axes = [lo[i] + spacing * np.arange(shape[i]) for i in range(3)]
    gx, gy, gz = np.meshgrid(*axes, indexing="ij")
    dr = np.hypot(gx, gy) - radius
    dz = np.maximum(gz, -height - gz)
    outside = np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0))
    inside = np.minimum(np.maximum(dr, dz), 0.0)
    values = outside + inside
    if bump_radius > 0:
        centres = bump_centres(radius, bump_radius)
        tree = cKDTree(np.column_stack([centres, np.zeros(len(centres))]))
        dist, _ = tree.query(np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()]))
        values = np.minimum(values, dist.reshape(values.shape) - bump_radius)
    return SdfGrid(values.astype(np.float32), lo.astype(np.float64), float(spacing))


def _batch_positions(n: int, radius: float, pour_radius: float, z0: float, rng: np.random.Generator) -> np.ndarray:
    """*n* non-overlapping centres in layers of a jittered hexagonal disc of *pour_radius* from z = z0 up."""
    pitch = 2.0 * radius * 1.05
    ring = []
    rows = int(pour_radius / (pitch * math.sqrt(3) / 2)) + 1
    for j in range(-rows, rows + 1):
        y = j * pitch * math.sqrt(3) / 2
        shift = 0.5 * pitch * (j % 2)
        for i in range(-rows - 1, rows + 2):
            x = i * pitch + shift
            if x * x + y * y <= pour_radius * pour_radius:
                ring.append((x, y))
    layer = np.array(ring)
    layers = -(-n // len(layer))
    points = np.concatenate([np.column_stack([layer, np.full(len(layer), z0 + k * pitch)]) for k in range(layers)])
    points = points[:n].copy()
    angle = rng.uniform(0.0, 2.0 * math.pi)  # a random rotation and jitter per batch: the seed's effect
    c, s = math.cos(angle), math.sin(angle)
    points[:, :2] = points[:, :2] @ np.array([[c, s], [-s, c]])
    points += rng.uniform(-0.02, 0.02, size=points.shape) * radius
    return points


def fit_heap_angle(positions: np.ndarray, pedestal_radius: float, surface_offset: float = 0.0, apex_points: int = 10,
                   apex_range: float = 0.3, radial_bins: int = 14, sectors: int = 16,
                   fit_range: tuple[float, float] = (0.3, 0.9)) -> AorFit:
    """Fit the heap angle of particles on a pedestal of *pedestal_radius* centred on the z axis (see the
    module docstring): atan(h/R) with h the mean height of the *apex_points* highest points within
    *apex_range*·R of the axis plus *surface_offset* (the particle radius: centres lie that far below the
    surface), and a Theil–Sen line through the surface points of the flank as a cross-check. Raises
    ``ValueError`` if there are too few particles on the pedestal for a fit."""
    p = np.asarray(positions, dtype=np.float64)
    rho = np.hypot(p[:, 0], p[:, 1])
    on = (rho <= pedestal_radius) & (p[:, 2] >= 0.0)
    rho, z, phi = rho[on], p[on, 2], np.arctan2(p[on, 1], p[on, 0])
    if len(z) == 0:
        raise InputError("positions: no particle lies on the pedestal; there is no heap to fit")
    central = np.sort(z[rho <= apex_range * pedestal_radius])
    h = float(central[-apex_points:].mean()) + surface_offset if len(central) else 0.0
    rb = np.minimum((rho / pedestal_radius * radial_bins).astype(int), radial_bins - 1)
    sb = np.minimum(((phi + math.pi) / (2 * math.pi) * sectors).astype(int), sectors - 1)
    cell = rb * sectors + sb
    order = np.lexsort((z, cell))  # by cell, then by height: the last of each cell is its top
    last = np.r_[cell[order][1:] != cell[order][:-1], True]
    top = order[last]
    lo, hi = fit_range[0] * pedestal_radius, fit_range[1] * pedestal_radius
    use = top[(rho[top] >= lo) & (rho[top] <= hi)]
    if len(use) >= 8:
        slope, intercept, _, _ = stats.theilslopes(z[use], rho[use])
    else:
        slope = intercept = float("nan")
    return AorFit(angle_deg=math.degrees(math.atan2(h, pedestal_radius)), height_mm=h,
                  flank_angle_deg=math.degrees(math.atan(max(-slope, 0.0))) if np.isfinite(slope) else float("nan"),
                  slope=float(slope), intercept=float(intercept), surface=np.column_stack([rho[use], z[use]]))


def measure_aor(params: ParticleParams, config: SimConfig | None = None, seed: int = 0,
                setup: AorSetup | None = None) -> AorResult:
    """Pour a heap of *params* powder on the pedestal at the solver settings *config* (default
    ``fidelity_config('low')``, the production settings) and fit its angle of repose."""
    checks.seed(seed)
    config = config or fidelity_config(Fidelity.LOW)
    setup = setup or AorSetup()
    start = time.perf_counter()
    rng = np.random.default_rng(seed)
    r = config.radius_mm
    grid = pedestal_grid(setup.pedestal_radius, setup.pedestal_height, setup.bump_radius)
    # particles are removed once they are body_c + remove_margin below the top: just past the edge
    system = ParticleSystem(grid, config, body_a=setup.pedestal_radius, body_c=r)
    pos = np.zeros((0, 3))
    vel = np.zeros((0, 3))
    poured = substeps = 0
    gains: list[float] = []
    step = motion.hold(0.0, setup.batch_time, config.dt)
    while poured < setup.max_particles:
        n = min(setup.batch, setup.max_particles - poured)
        top = float(pos[:, 2].max()) if len(pos) else 0.0
        new = _batch_positions(n, r, setup.pour_radius, max(top, 0.0) + r + setup.drop_height, rng)
        before = len(pos)
        system.load(np.concatenate([pos, new]), params)
        system.vel[:before] = vel
        substeps += system.run(step)
        poured += n
        keep = system.in_scene
        pos, vel = system.pos[keep].copy(), system.vel[keep].copy()
        gains.append((len(pos) - before) / n)
        if len(gains) >= setup.full_window + 3 and np.mean(gains[-setup.full_window:]) < setup.full_gain:
            break
    system.load(pos, params)
    system.vel[:] = vel
    substeps += system.run(motion.hold(0.0, setup.settle_time, config.dt), settle=True)
    pos = system.positions()
    fit = fit_heap_angle(pos, setup.pedestal_radius, surface_offset=r, radial_bins=setup.radial_bins,
                         sectors=setup.sectors, fit_range=setup.fit_range)
    return AorResult(angle_deg=fit.angle_deg, fit=fit, positions=pos, poured=poured, substeps=substeps, seed=seed,
                     pedestal_radius=setup.pedestal_radius, wall_s=time.perf_counter() - start)
