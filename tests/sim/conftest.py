"""Fixtures for simulator tests: small settled beds, cached in a per-session folder."""

from __future__ import annotations

import numpy as np
import pytest

from powder_codesign import ToolDesign
from powder_codesign.sim import ParticleParams, PowderSim, fidelity_config
from powder_codesign.sim.loading import brim_full_particles, scoop, settled_bed
from tests.conftest import fresh_bed_cache

FREE = ParticleParams(friction_static=0.1, friction_dynamic=0.08, wall_friction_static=0.1,
                      wall_friction_dynamic=0.08)
STICKY = ParticleParams(friction_static=0.5, friction_dynamic=0.4, cohesion=0.1, wall_friction_static=0.5,
                        wall_friction_dynamic=0.4)


@pytest.fixture(autouse=True, scope="session")
def _bed_cache(tmp_path_factory):
    yield from fresh_bed_cache(tmp_path_factory)


def loaded_sim(design: ToolDesign | str = "standard", params: ParticleParams = FREE, n: int = 600,
               fidelity: str = "low", seed: int = 0) -> PowderSim:
    """A simulator with *n* settled particles in the level tool."""
    design = ToolDesign.preset(design) if isinstance(design, str) else design
    config = fidelity_config(fidelity)
    sim = PowderSim(design, config, seed=seed)
    sim.load(settled_bed(design, params, n, fidelity_config("low"), seed=seed), params)
    return sim


#: The task's largest action: 5° of incline, a 3 mm shake.
MAX_STEP = (5.0, 3.0)


def scooped_sim(design: ToolDesign, params: ParticleParams, fidelity: str, fill: float = 0.9, seed: int = 0
                ) -> PowderSim:
    """A simulator whose *design* is loaded as the task loads it: the lowest *fill* of its brim-full
    (capacity) bed, settled at the load's settings, bed *seed*."""
    low = fidelity_config("low")
    full = brim_full_particles(design, low)
    sim = PowderSim(design, fidelity_config(fidelity), seed=0)
    sim.load(scoop(design, params, full, low, seed=seed)[:round(fill * full)], params)
    return sim


def run_actions(sim: PowderSim, actions: list[tuple[float, float]]) -> list:
    return [sim.step(incline, shake) for incline, shake in actions]


#: The incline per move the tests use: within the arm's limit (MotionConfig().max_incline_deg()) and the task's.
TILT_STEP_DEG = 3.0


def tilt_to(sim: PowderSim, pitch_deg: float, step_deg: float = TILT_STEP_DEG) -> int:
    """Incline *sim* to *pitch_deg* in moves of at most *step_deg* (a single larger move is beyond the arm's
    limits and raises MotionLimitError), without settling in between; returns the substeps run."""
    if not 0.0 <= pitch_deg <= 45.0:
        raise ValueError(f"pitch_deg: {pitch_deg!r} must be within the simulator's [0°, 45°]")
    substeps = 0
    while abs(remaining := pitch_deg - float(np.degrees(sim.pitch))) > 1e-9:
        substeps += sim.incline(float(np.clip(remaining, -step_deg, step_deg)))
    return substeps
