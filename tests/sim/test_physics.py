"""Granular physics a scientist would check (SPEC §2.2), on the calibrated powders and feasible motions.

Each test runs the simulator as the task does (the standard micro-spoon filled as a scoop fills it, motions
within the arm's limits) and compares with what granular physics predicts. Rollouts are shared through a
cache, so the module costs a few rollouts per powder.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from powder_codesign import ToolDesign
from powder_codesign.sim import PowderSim, fidelity_config, load_library, motion
from powder_codesign.sim import kernels as K
from powder_codesign.sim.aor import AorSetup, fit_heap_angle, measure_aor, pedestal_grid
from powder_codesign.sim.config import GRAVITY
from powder_codesign.sim.loading import brim_full_particles, scoop
from powder_codesign.sim.materials import ParticleParams
from powder_codesign.sim.particles import ParticleSystem
from tests.sim.conftest import MAX_STEP, powder, scooped_sim

IN_DISTRIBUTION = ("sand", "salt", "sugar", "semolina")
SHAKE_TIME = 0.05  # each way, s


@cache
def max_steps(design: str, material: str, parameter_set: int, fidelity: str) -> tuple[float, float, float]:
    """(in vial, spilled, left the tool) in mg after 10 maximal steps from a 90 % fill."""
    sim = scooped_sim(ToolDesign.preset(design), powder(material, fidelity, parameter_set), fidelity)
    for _ in range(10):
        result = sim.step(*MAX_STEP)
    return result.dispensed_mg, result.spilled_mg, result.dispensed_mg + result.spilled_mg


# ------------------------------------------------------------------------------------------ a plate
def _shaken_layer(wall_friction: float, gamma: float, cycles: int = 2) -> float:
    """Largest mean displacement (mm) relative to a flat PLA plate of a single layer of particles on it,
    during *cycles* horizontal shakes of peak acceleration Γ·g (cycloidal, 0.05 s each way; out and back,
    so a sliding layer slides back and forth)."""
    config = fidelity_config("low")
    r = config.radius_mm
    params = ParticleParams(friction_static=0.3, friction_dynamic=0.24, wall_friction_static=wall_friction,
                            wall_friction_dynamic=0.8 * wall_friction)
    xs = np.arange(-1.0, 1.0 + 1e-9, 2.5 * r)  # apart: no particle touches another
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    layer = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, r)])
    plate = ParticleSystem(pedestal_grid(3.0, 1.0), config, body_a=3.0, body_c=r)
    plate.load(layer, params)
    plate.run(motion.hold(0.0, 0.05, config.dt))  # rests on the plate
    start = plate.pos[:, 0].copy()
    distance = gamma * GRAVITY * SHAKE_TIME**2 / (2 * math.pi)  # peak acceleration 2π·d/T² = Γ·g
    shake = motion.shake(0.0, distance, SHAKE_TIME, SHAKE_TIME, config.dt)
    worst = 0.0
    for _ in range(cycles):
        for k in range(0, len(shake), 5):
            plate.run(shake[k:k + 5])
            worst = max(worst, float(np.mean(np.abs(plate.pos[:, 0] - start))))
    return worst


@pytest.mark.parametrize("wall_friction", [0.36, 0.58])
def test_a_layer_on_a_shaken_plate_stays_put_below_its_wall_friction_and_slides_above(wall_friction):
    assert _shaken_layer(wall_friction, 0.8 * wall_friction) < 0.005  # Γ below μ_wall: it moves with the plate
    assert _shaken_layer(wall_friction, 1.25 * wall_friction) > 0.05  # above: it slides


# ------------------------------------------------------------------------------------------ a heap
def test_a_heap_flattens_under_shaking_and_faster_when_shaken_harder():
    params = powder("salt")
    config = fidelity_config("low")
    setup = AorSetup()
    heap = measure_aor(params, config, seed=1, setup=setup)
    angles = {}
    for gamma in (0.1, 0.4):
        system = ParticleSystem(pedestal_grid(setup.pedestal_radius, setup.pedestal_height, setup.bump_radius),
                                config, body_a=setup.pedestal_radius, body_c=config.radius_mm)
        system.load(heap.positions, params)
        distance = gamma * GRAVITY * SHAKE_TIME**2 / (2 * math.pi)
        for _ in range(4):
            system.run(motion.shake(0.0, distance, SHAKE_TIME, SHAKE_TIME, config.dt))
        system.run(motion.hold(0.0, setup.settle_time, config.dt), settle=True)
        angles[gamma] = fit_heap_angle(system.positions(), setup.pedestal_radius, surface_offset=config.radius_mm,
                                       radial_bins=setup.radial_bins, sectors=setup.sectors,
                                       fit_range=setup.fit_range).angle_deg
    assert angles[0.4] < heap.angle_deg - 3.0  # Γ = 0.4 tilts the effective gravity by 22°: the flanks fail
    assert heap.angle_deg - angles[0.4] > 2.0 * (heap.angle_deg - angles[0.1])


# ------------------------------------------------------------------------------------------ the spoon
@cache
def _tilted(material: str, seed: int, to_deg: float) -> tuple[float, float]:
    """(the pitch at which a brim-full standard tool, tilted 3° at a time to *to_deg* without shaking, first
    loses 1 mg; the fraction of its load lost by then), for bed *seed* of the powder's first parameter set."""
    sim = scooped_sim(ToolDesign(), powder(material), "low", fill=1.0, seed=seed)
    load = sim.n_initial * sim.config.particle_mass_mg
    onset = math.inf
    while math.degrees(sim.pitch) < to_deg - 1e-9:
        result = sim.step(3.0, 0.0)
        if math.isinf(onset) and result.dispensed_mg + result.spilled_mg >= 1.0:
            onset = math.degrees(sim.pitch)
    return onset, (result.dispensed_mg + result.spilled_mg) / load


@pytest.mark.parametrize("material", ["sand", "salt", "sugar"])
def test_without_shaking_a_full_tool_pours_once_the_tilt_exceeds_the_angle_of_repose(material):
    # a brim-full bed's surface is level with the rim, so it fails once the tilt passes the angle at which the
    # powder stands (Coulomb's repose plane; the free-flowing powders, whose heap angle is their friction's):
    # the first 3° step at or past the AoR, median of three beds (measured 30°, 33°, 36° for 28°, 32°, 36°).
    # The walk stops past AoR + 3° (sand's goes on to 45°: the next test reuses it)
    aor = load_library()[material].aor_deg
    to_deg = 45.0 if material == "sand" else aor + 3.0
    onset = float(np.median([_tilted(material, seed, to_deg)[0] for seed in range(3)]))
    assert aor - 3.0 < onset <= aor + 3.0


def test_without_shaking_a_full_tool_tilted_to_45_degrees_pours_most_of_its_sand_and_less_of_semolina():
    # sand is 17° past its angle of repose at 45°: the powder above the repose plane through the lip, about
    # 70 % of a brim-full micro-spoon, avalanches out (measured 70–74 % over three beds); semolina (41°) loses less
    sand = [_tilted("sand", seed, 45.0)[1] for seed in range(3)]
    assert min(sand) > 0.5
    assert _tilted("semolina", 0, 45.0)[1] < min(sand)


@pytest.mark.slow
def test_spikes_at_the_tip_hold_back_powder_that_an_open_tip_releases():
    # the same bowl (1.1 × 1.1); the walled tool even carries more powder (its capacity is larger). The
    # walled tool releases about half as much: 0.47–0.51 of the open tip's over four settled beds (with and
    # without sleeping particles), so the bound leaves room for the beds' scatter
    walled = max_steps("grid-d1.1-w1.1-full", "semolina", 0, "low")[2]
    open_tip = max_steps("grid-d1.1-w1.1-manual", "semolina", 0, "low")[2]
    assert walled < 0.6 * open_tip


def test_lower_angle_of_repose_dispenses_more():
    doses = [max_steps("standard", m, 0, "low")[0] for m in IN_DISTRIBUTION]  # the first parameter sets
    assert doses == sorted(doses, reverse=True), dict(zip(IN_DISTRIBUTION, doses))


@pytest.mark.slow
def test_lower_angle_of_repose_dispenses_more_on_the_mean_of_three_parameter_sets():
    doses = [np.mean([max_steps("standard", m, k, "low")[0] for k in range(3)]) for m in IN_DISTRIBUTION]
    assert doses == sorted(doses, reverse=True), dict(zip(IN_DISTRIBUTION, doses))


@pytest.mark.parametrize("material", IN_DISTRIBUTION)
def test_ten_maximal_steps_dose_15_mg_with_little_spill_and_the_fidelities_agree(material):
    in_vial, spilled, left = max_steps("standard", material, 0, "high")
    assert in_vial >= 15.0
    assert spilled <= 0.1 * left
    low = max_steps("standard", material, 0, "low")[0]
    assert abs(low - in_vial) <= max(0.15 * in_vial, 1.5)


class _Recording(PowderSim):
    """The real simulator, keeping the rows of every schedule the kernel ran (an observer, not a stand-in)."""

    executed: list[np.ndarray]

    def advance(self, schedule: np.ndarray, begin: int, end: int, settle_from: int) -> int:
        done = super().advance(schedule, begin, end, settle_from)
        self.__dict__.setdefault("executed", []).append(np.array(schedule[begin:begin + done]))
        return done


def _derivatives(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Speed, acceleration and jerk of the sampled positions *x* by finite differences."""
    v = np.diff(x) / dt
    a = np.diff(v) / dt
    return v, a, np.diff(a) / dt


def test_no_commanded_motion_exceeds_the_arm_limits():
    design, params = ToolDesign(), powder("salt")
    full = brim_full_particles(design, fidelity_config("low"))
    sim = _Recording(design, fidelity_config("low"), seed=0)
    sim.load(scoop(design, params, full, fidelity_config("low"))[: full // 2], params)
    config = motion.MotionConfig()
    with pytest.raises(motion.MotionLimitError, match="angular acceleration"):
        sim.incline(config.max_incline_deg() + 0.1)
    with pytest.raises(motion.MotionLimitError, match="acceleration"):
        sim.shake(config.max_shake_mm() + 0.1)
    assert sim.substep == 0  # refused before anything moved
    for action in [MAX_STEP, MAX_STEP, (-MAX_STEP[0], MAX_STEP[1]), MAX_STEP]:
        sim.step(*action)
    # the executed motion, measured from the positions the kernel was driven through (the pitch in rad, the
    # shift along the tool axis in mm), not from the peaks the checks computed
    rows = np.concatenate(sim.executed)
    assert len(rows) == sim.substep
    dt = sim.config.dt
    omega, alpha, angular_jerk = _derivatives(rows[:, K.THETA], dt)
    speed, acceleration, jerk = (d / 1000 for d in _derivatives(rows[:, K.SHIFT], dt))
    limits = config.limits
    measured = {"speed_m_s": speed, "acceleration_m_s2": acceleration, "jerk_m_s3": jerk,
                "angular_speed_rad_s": omega, "angular_acceleration_rad_s2": alpha,
                "angular_jerk_rad_s3": angular_jerk}
    for name, values in measured.items():
        peak = float(np.abs(values).max())
        assert 0 < peak <= getattr(limits, f"max_{name}") * (1 + 1e-9), name
        # and the measured peak is the one the check computed (finite differences at 0.5 ms: within 2 %)
        assert peak == pytest.approx(getattr(sim.peaks, name), rel=0.02), name
