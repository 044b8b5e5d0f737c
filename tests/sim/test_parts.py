"""Motion schedules, the balance model and the tabulated collider."""

from __future__ import annotations

import numpy as np
import pytest

from powder_codesign import ToolDesign
from powder_codesign.env.task import TaskConfig
from powder_codesign.sim import kernels as K
from powder_codesign.sim import motion
from powder_codesign.sim.balance import BalanceModel
from powder_codesign.sim.sdf_grid import SdfGrid, sample_sdf


def test_incline_ramp_hits_its_target_with_consistent_derivatives():
    dt = 1e-3
    sched = motion.incline(0.0, np.radians(3.0), 0.1, dt)
    assert sched[-1, K.THETA] == pytest.approx(np.radians(3.0))
    assert sched[-1, K.OMEGA] == pytest.approx(0.0, abs=1e-9)
    # the rate integrates to the angle, the acceleration to the rate
    assert np.sum(sched[:, K.OMEGA]) * dt == pytest.approx(np.radians(3.0), rel=1e-2)
    assert np.allclose(np.gradient(sched[:, K.OMEGA], dt)[5:-5], sched[5:-5, K.ALPHA], rtol=0.02, atol=1e-3)


def test_shake_retracts_then_returns_home():
    sched = motion.shake(0.2, 3.0, 0.05, 0.03, 1e-3)
    assert sched[:, K.SHIFT].min() == pytest.approx(-3.0)
    assert sched[-1, K.SHIFT] == pytest.approx(0.0, abs=1e-12)
    assert np.all(sched[:, K.THETA] == 0.2)
    # the return is quicker than the retraction: larger peak acceleration
    assert np.abs(sched[50:, K.SHIFT_A]).max() > 2 * np.abs(sched[:50, K.SHIFT_A]).max()


def test_moves_are_cycloidal_with_finite_jerk_and_the_checked_peaks():
    # SPEC §2.2: acceleration zero at both ends and continuous (a half-cosine's jumps there), and the
    # schedule's peaks are the analytic ones the limits are checked against
    config = motion.MotionConfig()
    dt, duration, change = 5e-4, config.incline_time, np.radians(3.0)
    sched = motion.incline(0.0, change, duration, dt)
    alpha = sched[:, K.ALPHA]
    speed, accel, jerk = motion.cycloid_peaks(change, duration)
    # from rest (the first sample is one substep in) to rest: no jump in the acceleration at either end
    assert abs(alpha[0]) <= jerk * dt * 1.001 and abs(alpha[-1]) < 1e-9 and sched[-1, K.OMEGA] == pytest.approx(0.0)
    assert np.abs(sched[:, K.OMEGA]).max() == pytest.approx(speed, rel=1e-3)
    assert np.abs(alpha).max() == pytest.approx(accel, rel=1e-3)
    assert np.abs(np.diff(alpha) / dt).max() == pytest.approx(jerk, rel=0.01)
    assert config.incline_peaks(3.0).angular_acceleration_rad_s2 == pytest.approx(accel)
    # the defaults fit the task's largest action within a Franka Research 3's limits (SPEC §2.2, §3)
    task = TaskConfig()
    assert config.max_incline_deg() >= task.max_incline_deg and config.max_shake_mm() >= task.max_shake_mm
    config.check_incline(task.max_incline_deg), config.check_shake(task.max_shake_mm)
    with pytest.raises(motion.MotionLimitError, match="angular acceleration"):
        config.check_incline(-(config.max_incline_deg() + 0.1))
    with pytest.raises(motion.MotionLimitError, match=r"(jerk|acceleration) .* exceeds"):
        config.check_shake(config.max_shake_mm() + 0.1)
    # a slower move may be larger: the limit is the trajectory's (acceleration-bound: ∝ T²)
    slow = motion.MotionConfig(incline_time=2 * config.incline_time)
    assert slow.max_incline_deg() == pytest.approx(4 * config.max_incline_deg(), rel=0.01)
    with pytest.raises(ValueError, match="incline_time"):
        motion.MotionConfig(incline_time=0.0)


def test_balance_settles_first_order_and_rounds_to_its_readability():
    balance = BalanceModel(tau=0.3, readability=0.1, noise=0.0, rng=np.random.default_rng(0))
    balance.add(np.array([1.0, 1.0]), np.array([5.0, 5.0]))
    assert balance.response(0.9) == 0.0
    assert balance.response(1.3) == pytest.approx(10 * (1 - np.exp(-1)))
    wait = balance.settle_time(1.0, 0.05)
    assert balance.response(1.0 + wait) == pytest.approx(10 - 0.05)
    assert balance.read(5.0) == pytest.approx(10.0)
    noisy = BalanceModel(tau=0.3, readability=0.1, noise=0.05, rng=np.random.default_rng(1))
    noisy.add(np.array([0.0]), np.array([3.0]))
    readings = np.array([noisy.read(10.0) for _ in range(200)])
    assert np.allclose(readings * 10, np.round(readings * 10)) and abs(readings.mean() - 3.0) < 0.02


def test_tabulated_collider_matches_the_analytic_one_near_the_surface():
    design = ToolDesign.preset("bohb-c")
    grid = SdfGrid.for_design(design)
    rng = np.random.default_rng(0)
    points = rng.uniform([-9, -4, -4.5], [9, 4, 2.5], size=(20000, 3))
    exact = design.sdf(points, include_handle=False)
    near = np.abs(exact) < 0.4
    tabulated = np.array([sample_sdf(grid.values, grid.origin, grid.spacing, *p)[0] for p in points[near]])
    error = np.abs(tabulated - exact[near])
    assert error.mean() < 0.005 and error.max() < 0.06
