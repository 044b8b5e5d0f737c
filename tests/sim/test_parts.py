"""Motion schedules, the balance model and the tabulated collider."""

from __future__ import annotations

import numpy as np
import pytest

from powder_codesign import ToolDesign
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
