"""The initial load: particles settled in the bowl at the dispensing pose, cached per design, material
parameters and size, so that episodes start from a ready bed."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim.config import Fidelity, SimConfig, fidelity_config
from powder_codesign.sim.materials import ParticleParams
from powder_codesign.utils import checks
from powder_codesign.utils.io import atomic_write_bytes

#: The initial load as a fraction of the tool's measured capacity: a scoop fills it 80–100 % (SPEC §3).
DEFAULT_FILL: tuple[float, float] = (0.8, 1.0)
#: Every load is counted and settled at the training fidelity's settings (with the running fidelity's stepping
#: where it has its own: :func:`settle_settings`): a load is the same count of particles in both fidelities.
LOAD_FIDELITY = Fidelity.LOW

BED_VERSION = 4  # bump when the solver's physics or the geometry changes: older cached beds are stale
SETTLE_SECONDS = 1.0


def overlap_stats(positions: np.ndarray, radius: float) -> tuple[float, float]:
    """Mean and max overlap of the touching pairs of equal spheres at *positions*, as fractions of the
    diameter (0, 0 if none touch)."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(positions).query_pairs(2 * radius, output_type="ndarray")
    if len(pairs) == 0:
        return 0.0, 0.0
    gap = np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1)
    overlap = (2 * radius - gap) / (2 * radius)
    return float(overlap.mean()), float(overlap.max())


def cache_dir() -> Path:
    """Folder of cached beds: ``$POWDER_CODESIGN_CACHE`` or ``~/.cache/powder-codesign``."""
    root = os.environ.get("POWDER_CODESIGN_CACHE") or Path.home() / ".cache" / "powder-codesign"
    return Path(root) / "beds"


def lattice_fill(design: ToolDesign, n: int, radius: float, rng: np.random.Generator) -> np.ndarray:
    """*n* non-overlapping particle centres filling the bowl cavity from the bottom up."""
    a, b, c = design.semi_axes
    spacing = 2.0 * radius * 1.02
    xs = np.arange(-a, a, spacing)
    ys = np.arange(-b, b, spacing)
    zs = np.arange(-c, 3 * c, spacing) + radius
    gx, gy, gz = np.meshgrid(xs, ys, zs, indexing="ij")
    points = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    # inside the inner ellipsoid shrunk by the radius (or above the rim, within the rim ellipse)
    scaled = points / np.array([a - radius, b - radius, c - radius])
    below = (points[:, 2] <= 0) & ((scaled**2).sum(axis=1) <= 1.0)
    above = (points[:, 2] > 0) & ((scaled[:, :2] ** 2).sum(axis=1) <= 1.0)
    points = points[below | above]
    if len(points) < n:
        raise InputError(f"n_particles: {n} do not fit in the tool {design.key} (room for {len(points)})")
    points = points[np.lexsort((points[:, 0], points[:, 1], points[:, 2]))][:n]
    return points + rng.uniform(-0.01, 0.01, size=points.shape) * radius


def _bed_key(design: ToolDesign, params: ParticleParams, n: int, config: SimConfig, seed: int) -> str:
    blob = json.dumps([BED_VERSION, design.key, params.key, n, config.radius_mm, config.dt, config.iterations,
                       config.sor, config.shock, config.sleep_speed, config.sleep_time, config.wake_speed,
                       config.wake_angle_deg, seed])
    return hashlib.sha1(blob.encode()).hexdigest()[:16]


#: The powder whose settled bed measures a tool's capacity in particles (a mid-range, cohesionless one).
REFERENCE_POWDER = ParticleParams(friction_static=0.3, friction_dynamic=0.24, wall_friction_static=0.3,
                                  wall_friction_dynamic=0.24)


def brim_full_particles(design: ToolDesign, config: SimConfig) -> int:
    """The particles a scoop-filled *design* holds: those a settled brim-full bed of the standard tool holds
    below its rim (measured once per particle size and stepping, with :data:`REFERENCE_POWDER`, and
    cached), scaled by capacity(design) / capacity(standard) (SPEC §3)."""
    standard = ToolDesign()
    key = _bed_key(standard, REFERENCE_POWDER, 0, config, 0)
    path = cache_dir() / "capacity" / f"{key}.json"
    count = None
    if path.exists():
        try:
            count = int(json.loads(path.read_text())["particles"])
        except (OSError, ValueError, KeyError, TypeError):
            path.unlink(missing_ok=True)
    if count is None:
        volume = 4.0 / 3.0 * np.pi * config.radius_mm**3
        overfill = round(1.3 * 0.64 * standard.capacity() / volume)  # well above a random close packing
        bed = settled_bed(standard, REFERENCE_POWDER, overfill, config, use_cache=False)
        count = int(np.sum(bed[:, 2] < 0.0))
        atomic_write_bytes(path, json.dumps({"particles": count, "overfill": overfill}).encode())
    return max(1, round(count * design.capacity() / standard.capacity()))


#: How a design's load scales from the standard tool's (SPEC §3): with its capacity (the bowl and the region
#: the spike walls enclose, filled to their tops: what an overfilled tool keeps below its walls' tops, measured
#: in docs/sim.md) or with its bowl alone (a bench whose scoop is tuned to the bowl's share).
LOAD_MODELS = ("capacity", "bowl")


def load_particles(design: ToolDesign, model: str = "capacity", config: SimConfig | None = None) -> int:
    """The particles of a 100 % load of *design* under the load *model* (:data:`LOAD_MODELS`): the standard
    tool's brim-full bed below its rim, scaled by the model's ratio of *design* to the standard tool."""
    config = config or load_settings()
    if model not in LOAD_MODELS:
        raise InputError(f"load_model: {model!r} is not one of {', '.join(LOAD_MODELS)}")
    if model == "capacity":
        return brim_full_particles(design, config)
    standard = ToolDesign()
    full = brim_full_particles(standard, config)
    (a, b, c), (a0, b0, c0) = design.semi_axes, standard.semi_axes
    return max(1, round(full * (a * b * c) / (a0 * b0 * c0)))


def load_settings() -> SimConfig:
    """The solver settings every initial load is counted and settled at (:data:`LOAD_FIDELITY`'s)."""
    return fidelity_config(LOAD_FIDELITY)


def settle_settings(config: SimConfig) -> SimConfig:
    """The settings a bed to be run at *config* settles at: the load's, with *config*'s stepping (the same
    bed in both fidelities while they step alike)."""
    return load_settings().with_stepping_of(config)


def load_range(design: ToolDesign, fill: tuple[float, float] = DEFAULT_FILL,
               load_mg: tuple[float, float] | None = None) -> tuple[int, int]:
    """The (fewest, most) particles of *design*'s initial load: a *fill* of its measured capacity, or, with
    *load_mg*, the standard tool's load in mg scaled by capacity(design) / capacity(standard) (SPEC §3).
    The one place that rule is computed."""
    config = load_settings()
    if load_mg is None:
        full = brim_full_particles(design, config)
        return max(1, round(fill[0] * full)), max(1, round(fill[1] * full))
    scale = design.capacity() / ToolDesign().capacity()
    return (max(1, round(load_mg[0] * scale / config.particle_mass_mg)),
            max(1, round(load_mg[1] * scale / config.particle_mass_mg)))


def middle_load(design: ToolDesign, fill: tuple[float, float] = DEFAULT_FILL,
                load_mg: tuple[float, float] | None = None) -> int:
    """The middle of :func:`load_range` (a fill of 90 % by default): the load of a single scripted run."""
    if load_mg is None:
        return load_range(design, ((fill[0] + fill[1]) / 2,) * 2)[0]
    return load_range(design, load_mg=((load_mg[0] + load_mg[1]) / 2,) * 2)[0]


def settled_bed(design: ToolDesign, params: ParticleParams, n: int, config: SimConfig, seed: int = 0,
                use_cache: bool = True) -> np.ndarray:
    """Positions (n, 3) of *n* particles at rest in the level tool, from the cache or freshly settled."""
    from powder_codesign.sim.simulator import PowderSim

    seed = checks.seed(seed)
    path = cache_dir() / f"{design.key}" / f"{_bed_key(design, params, n, config, seed)}.npy"
    if use_cache and path.exists():
        try:
            return np.load(path)
        except (OSError, ValueError):
            path.unlink(missing_ok=True)  # a damaged cache entry is rebuilt
    rng = np.random.default_rng(seed)
    sim = PowderSim(design, config)
    sim.load(lattice_fill(design, n, config.radius_mm, rng), params)
    sim.hold(SETTLE_SECONDS, settle=True)
    positions = sim.positions()
    if use_cache:
        from io import BytesIO

        buf = BytesIO()
        np.save(buf, positions)
        atomic_write_bytes(path, buf.getvalue())
    return positions


#: A scooped bed is settled with this many more particles than its largest load (a settled bed may lose one
#: or two over the rim: the lowest loads of a slightly larger bed are all still in the tool).
SCOOP_SPARE = 0.03


def scoop(design: ToolDesign, params: ParticleParams, most: int, config: SimConfig | None = None,
          seed: int = 0) -> np.ndarray:
    """A scoop for loads of up to *most* particles: a bed of *most* plus :data:`SCOOP_SPARE` particles
    settled in the level tool (cached), its rows sorted from the lowest particle up. Its first *n* rows are
    a load of *n* particles at rest (the rest of the bed lay above them), so one bed serves every load of
    an episode's range: ``scoop(design, params, most)[:n]``."""
    most = int(checks.number(most, "most", 1, integer=True))
    bed = settled_bed(design, params, most + max(1, round(SCOOP_SPARE * most)), config or load_settings(),
                      seed=seed)
    return bed[np.argsort(bed[:, 2], kind="stable")]


def scooped_sim(design: ToolDesign, params: ParticleParams, config: SimConfig, fill: float = 0.9, seed: int = 0,
                motion_config=None):
    """A :class:`~powder_codesign.sim.simulator.PowderSim` at *config* (and *motion_config*, default
    ``MotionConfig()``) whose *design* is loaded as the task loads it: the lowest *fill* of its brim-full
    (capacity) bed, counted at the load's settings and settled at them with *config*'s stepping, bed *seed*."""
    from powder_codesign.sim.simulator import PowderSim

    full = brim_full_particles(design, load_settings())
    sim = PowderSim(design, config, motion_config, seed=0)
    sim.load(scoop(design, params, full, settle_settings(config), seed=seed)[:round(fill * full)], params)
    return sim
