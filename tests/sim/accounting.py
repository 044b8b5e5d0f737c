"""Mass accounting of a simulator counted from its state arrays, independently of ``PowderSim.result``.

``PowderSim.result`` reports the spilled mass as the rest (loaded − in the tool − in the vial), so summing the
three masses proves nothing. Here each particle's fate is read from ``sim.state`` and its departure from
``sim.removal``, and its landing is recomputed from the bench geometry of ``sim.config``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from powder_codesign.sim import PowderSim
from powder_codesign.sim.kernels import DISPENSED, IN_SCENE, LOST

G_MM_S2 = 9810.0  # standard gravity, mm/s² (written out here, not imported from the code under test)


@dataclass(frozen=True)
class Counts:
    """Particles in the tool, landed inside the vial's opening, and landed outside it."""

    in_tool: int
    in_vial: int
    spilled: int


def landing_inside(sim: PowderSim, rows: np.ndarray) -> np.ndarray:
    """For departure rows [substep, x, y, z, vx, vy, vz] (world, mm and mm/s), whether the free fall from
    there crosses the plane of the vial's opening (``vial_drop_mm`` below the tip) inside its inner circle
    (less one particle radius, so the particle clears the rim)."""
    c = sim.config
    x, y, z, vx, vy, vz = (rows[:, k] for k in range(1, 7))
    height = z + c.vial_drop_mm  # above the opening's plane
    # z(t) = z + vz t − g t²/2 reaches −drop at the positive root
    t = (vz + np.sqrt(np.maximum(vz ** 2 + 2.0 * G_MM_S2 * height, 0.0))) / G_MM_S2
    xl, yl = x + vx * t, y + vy * t
    off_axis = np.sqrt((xl - c.vial_offset_mm) ** 2 + yl ** 2)
    return (height > 0) & (off_axis < c.vial_diameter_mm / 2 - c.radius_mm)


def counted(sim: PowderSim) -> Counts:
    """Count every particle's state from the state arrays, checking that each is accounted consistently:
    a particle in the scene has no departure row; one that left has a complete row, written at a substep
    the clock has passed; it is in the vial exactly when its recomputed fall lands inside the opening."""
    state, removal, in_vial = sim.state, sim.removal, sim.in_vial
    n = sim.n_initial
    assert len(state) == len(removal) == len(in_vial) == n  # no particle dropped from the arrays
    assert set(np.unique(state)) <= {IN_SCENE, DISPENSED, LOST}
    inside = state == IN_SCENE
    left = ~inside
    assert np.isnan(removal[inside]).all()  # still in the tool: never left
    rows = removal[left]
    assert np.isfinite(rows).all(), "a particle is marked as gone without a departure row"
    assert ((rows[:, 0] >= 0) & (rows[:, 0] <= sim.substep)).all()
    landed = landing_inside(sim, rows)
    assert not in_vial[inside].any(), "a particle in the tool is also counted in the vial"
    assert np.array_equal(in_vial[left], landed), "a particle's vial flag disagrees with its fall"
    return Counts(int(inside.sum()), int(landed.sum()), int((~landed).sum()))


def assert_masses_match_counts(sim: PowderSim, in_tool_mg: float, dispensed_mg: float, spilled_mg: float
                               ) -> Counts:
    """The reported masses are the counted particles times the particle mass; returns the counts."""
    counts = counted(sim)
    assert counts.in_tool + counts.in_vial + counts.spilled == sim.n_initial
    m = sim.config.particle_mass_mg
    assert in_tool_mg == counts.in_tool * m
    assert dispensed_mg == counts.in_vial * m
    assert spilled_mg == counts.spilled * m
    return counts
