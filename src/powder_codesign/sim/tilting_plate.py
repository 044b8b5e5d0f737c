"""The tilting-plate test of wall friction: a check of the solver that a lab can repeat on its own bench.

A thin layer of powder on a flat plate of the tool's material starts to slide when the plate's tilt θ
passes the wall friction angle, tan θ = μ_w (the tilting-table test; a Jenike wall-friction cell, ASTM
D6128, measures the same coefficient). The friction of a powder against printed PLA is a bench parameter
of the twin (SPEC §2.1: 0.36–0.58, :data:`~powder_codesign.sim.calibrate.WALL_FRICTION`), so this test is
how a lab measures it, and how the twin shows that its contact model means what the parameter says.

:func:`slide_onset` tilts the plate in stairs (a short incline, then a hold) and reports the first stair
at which the layer's centre moved down the plate by more than a grain radius during the hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from powder_codesign.sim import motion
from powder_codesign.sim.config import SimConfig
from powder_codesign.sim.materials import ParticleParams
from powder_codesign.sim.particles import ParticleSystem
from powder_codesign.sim.sdf_grid import SdfGrid, box_distance
from powder_codesign.utils import checks

PLATE_HALF_MM = (8.0, 5.0)  # half length (down the slope) and half width of the plate
PLATE_THICKNESS_MM = 0.5


@lru_cache(maxsize=2)
def plate_grid(spacing: float = 0.1, margin: float = 0.8, headroom: float = 4.0) -> SdfGrid:
    """The signed distance of a flat plate (top face at z = 0), tabulated like a tool's."""
    (hx, hy), t = PLATE_HALF_MM, PLATE_THICKNESS_MM
    return SdfGrid.tabulate(lambda p: box_distance(p, [-hx, -hy, -t], [hx, hy, 0.0]),
                            [-hx - margin, -hy - margin, -t - margin], [hx + margin, hy + margin, headroom], spacing)


def layer(radius: float, layers: int, side: int = 13, seed: int = 0) -> np.ndarray:
    """Centres of *layers* square layers of *side* × *side* grains in the plate's middle, each layer in the
    hollows of the one below, slightly jittered."""
    a = 2.0 * radius * 1.02
    offsets = (np.arange(side) - (side - 1) / 2) * a
    points = [[x + (k % 2) * a / 2, y + (k % 2) * a / 2, 1.02 * radius + k * 0.75 * a]
              for k in range(layers) for x in offsets for y in offsets]
    return np.array(points) + np.random.default_rng(seed).uniform(-0.01, 0.01, (len(points), 3)) * radius


@dataclass(frozen=True)
class SlideOnset:
    """Where a layer started to slide: the tilt (degrees), or ``None`` if it held up to the last stair."""

    angle_deg: float | None
    wall_friction_static: float
    wall_friction_dynamic: float
    layers: int

    @property
    def static_angle_deg(self) -> float:
        """atan μ_s: where an ideal Coulomb contact starts to slide."""
        return math.degrees(math.atan(self.wall_friction_static))

    @property
    def dynamic_angle_deg(self) -> float:
        """atan μ_k: below it, a sliding layer stops."""
        return math.degrees(math.atan(self.wall_friction_dynamic))


def slide_onset(params: ParticleParams, config: SimConfig, layers: int = 2, start_deg: float = 4.0,
                stop_deg: float = 60.0, stair_deg: float = 2.0, hold_s: float = 0.3, seed: int = 0) -> SlideOnset:
    """Tilt a plate under *layers* layers of *params* powder in stairs of *stair_deg* from *start_deg* to
    *stop_deg* (each a 0.05 s incline, then *hold_s* of holding) and return the first tilt at which the
    layer's centre moved more than a grain radius down the plate during the hold (or lost a tenth of its
    grains over the edge)."""
    seed = checks.seed(seed)
    layers = checks.number(layers, "layers", 1, 8, integer=True)
    checks.number(stair_deg, "stair_deg", 0.0, 10.0, low_open=True)
    checks.number(start_deg, "start_deg", 0.0, 90.0)
    checks.number(stop_deg, "stop_deg", start_deg, 90.0)
    system = ParticleSystem(plate_grid(), config, body_a=PLATE_HALF_MM[0], body_b=PLATE_HALF_MM[1],
                            body_c=PLATE_THICKNESS_MM)
    start = layer(config.radius_mm, layers, seed=seed)
    system.load(start, params)
    system.run(motion.hold(0.0, 0.2, config.dt))
    found, theta = None, 0.0
    for deg in np.arange(start_deg, stop_deg + 1e-9, stair_deg):
        target = math.radians(float(deg))
        system.run(motion.incline(theta, target, 0.05, config.dt))
        theta = target
        before = system.positions()[:, 0].mean()
        system.run(motion.hold(theta, hold_s, config.dt))
        now = system.positions()
        if len(now) < 0.9 * len(start) or now[:, 0].mean() - before > config.radius_mm:
            found = float(deg)
            break
    static = params.wall_friction_static
    return SlideOnset(found, static, min(params.wall_friction_dynamic, static), int(layers))
