"""Fixtures for simulator tests: small settled beds, cached in a per-session folder."""

from __future__ import annotations

import numpy as np
import pytest

from powder_codesign import ToolDesign
from powder_codesign.sim import ParticleParams, PowderSim, fidelity_config, loading
from powder_codesign.sim.loading import settle_settings, settled_bed
from powder_codesign.sim.materials import load_library
from powder_codesign.sim.motion import MotionConfig
from tests.conftest import fresh_bed_cache

FREE = ParticleParams(friction_static=0.1, friction_dynamic=0.08, wall_friction_static=0.1,
                      wall_friction_dynamic=0.08)
STICKY = ParticleParams(friction_static=0.5, friction_dynamic=0.4, cohesion=0.1, wall_friction_static=0.5,
                        wall_friction_dynamic=0.4)


@pytest.fixture(autouse=True, scope="session")
def _bed_cache(tmp_path_factory):
    yield from fresh_bed_cache(tmp_path_factory)


def powder(material: str, fidelity: str = "low", parameter_set: int = 0) -> ParticleParams:
    """A shipped powder's parameter set, calibrated at *fidelity*'s stepping."""
    return load_library(fidelity=fidelity)[material].parameter_sets[parameter_set]


def loaded_sim(design: ToolDesign | str = "standard", params: ParticleParams = FREE, n: int = 600,
               fidelity: str = "low", seed: int = 0) -> PowderSim:
    """A simulator with *n* particles settled in the level tool (at the load's settings, with *fidelity*'s
    stepping)."""
    design = ToolDesign.preset(design) if isinstance(design, str) else design
    config = fidelity_config(fidelity)
    sim = PowderSim(design, config, seed=seed)
    sim.load(settled_bed(design, params, n, settle_settings(config), seed=seed), params)
    return sim


#: The task's largest action: 5° of incline, a 3 mm shake.
MAX_STEP = (5.0, 3.0)


def scooped_sim(design: ToolDesign, params: ParticleParams, fidelity: str, fill: float = 0.9, seed: int = 0,
                shake_time: float | None = None) -> PowderSim:
    """A simulator whose *design* is loaded as the task loads it: the lowest *fill* of its brim-full
    (capacity) bed, counted at the load's settings and settled at them with *fidelity*'s stepping, bed
    *seed*; its shake out and back in *shake_time* each (default ``MotionConfig``'s). *params*: the
    fidelity's (:func:`powder`)."""
    timing = None if shake_time is None else MotionConfig(retract_time=shake_time, return_time=shake_time)
    return loading.scooped_sim(design, params, fidelity_config(fidelity), fill, seed, timing)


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
