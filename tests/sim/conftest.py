"""Fixtures for simulator tests: small settled beds, cached in a per-session folder."""

from __future__ import annotations

import numpy as np
import pytest

from powder_codesign import ToolDesign
from powder_codesign.sim import ParticleParams, PowderSim, fidelity_config
from powder_codesign.sim.loading import settled_bed

FREE = ParticleParams(friction_static=0.1, friction_dynamic=0.08, wall_friction_static=0.1,
                      wall_friction_dynamic=0.08)
STICKY = ParticleParams(friction_static=0.5, friction_dynamic=0.4, cohesion=0.1, wall_friction_static=0.5,
                        wall_friction_dynamic=0.4)


@pytest.fixture(autouse=True, scope="session")
def _bed_cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("POWDER_CODESIGN_CACHE", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


def loaded_sim(design: ToolDesign | str = "standard", params: ParticleParams = FREE, n: int = 600,
               fidelity: str = "low", seed: int = 0) -> PowderSim:
    """A simulator with *n* settled particles in the level tool."""
    design = ToolDesign.preset(design) if isinstance(design, str) else design
    config = fidelity_config(fidelity)
    sim = PowderSim(design, config, seed=seed)
    sim.load(settled_bed(design, params, n, fidelity_config("low"), seed=seed), params)
    return sim


def run_actions(sim: PowderSim, actions: list[tuple[float, float]]) -> list:
    return [sim.step(incline, shake) for incline, shake in actions]


def overlap_stats(positions: np.ndarray, radius: float) -> tuple[float, float]:
    """Mean and max overlap of touching pairs, as fractions of the diameter."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(positions).query_pairs(2 * radius, output_type="ndarray")
    if len(pairs) == 0:
        return 0.0, 0.0
    gap = np.linalg.norm(positions[pairs[:, 0]] - positions[pairs[:, 1]], axis=1)
    overlap = (2 * radius - gap) / (2 * radius)
    return float(overlap.mean()), float(overlap.max())
