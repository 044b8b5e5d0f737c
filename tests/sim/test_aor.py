"""Angle-of-repose test (SPEC §2.1): the fit on synthetic cones, determinism, and the heap's response to
friction and cohesion at production settings (small, fast heaps)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from powder_codesign.errors import InputError
from powder_codesign.sim.aor import AorSetup, fit_heap_angle, measure_aor, pedestal_grid
from powder_codesign.sim.calibrate import (
    SPACE,
    WALL_AXIS,
    WALL_FRICTION,
    _constrained,
    bed_overlap,
    max_cohesion,
    params_from_unit,
    select_sets,
)
from powder_codesign.sim.config import fidelity_config
from powder_codesign.sim.materials import ParticleParams
from powder_codesign.viz.aor import plot_heap

SMALL = AorSetup(pedestal_radius=2.0, batch=40, max_particles=700)


def cone_cloud(angle_deg: float, radius: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """*n* points uniform in a cone of base *radius* and slope *angle_deg* standing on z = 0, and as many on
    its surface (a heap's surface is covered with particles)."""
    h = radius * math.tan(math.radians(angle_deg))
    rho = radius * np.sqrt(rng.uniform(size=4 * n))
    phi = rng.uniform(0, 2 * math.pi, size=4 * n)
    z = rng.uniform(0, h, size=4 * n)
    keep = z <= h * (1 - rho / radius)
    rho, phi, z = rho[keep][:n], phi[keep][:n], z[keep][:n]
    srho, sphi = radius * np.sqrt(rng.uniform(size=n)), rng.uniform(0, 2 * math.pi, size=n)
    rho, phi = np.r_[rho, srho], np.r_[phi, sphi]
    z = np.r_[z, h * (1 - srho / radius)]
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


@pytest.mark.parametrize("angle", [25.0, 33.0, 41.0, 51.0])
def test_fit_recovers_the_angle_of_a_synthetic_cone(angle):
    cloud = cone_cloud(angle, 2.5, 20_000, np.random.default_rng(int(angle)))
    fit = fit_heap_angle(cloud, 2.5)
    assert fit.angle_deg == pytest.approx(angle, abs=1.0)
    assert fit.flank_angle_deg == pytest.approx(angle, abs=1.5)
    # outliers (stray particles on the flank and beside the pedestal) barely move it
    stray = np.random.default_rng(1).uniform([-3, -3, 0], [3, 3, 0.5], size=(200, 3))
    assert fit_heap_angle(np.concatenate([cloud, stray]), 2.5).angle_deg == pytest.approx(angle, abs=1.0)


def test_fit_rejects_an_empty_pedestal():
    with pytest.raises(ValueError, match="positions"):
        fit_heap_angle(np.array([[5.0, 0.0, 0.2], [0.0, 0.0, -1.0]]), 2.5)


def test_pedestal_grid_is_a_rough_cylinder():
    grid = pedestal_grid(2.5, 1.0, 0.18)
    assert grid.values.dtype == np.float32
    centre = np.round((np.array([0.0, 0.0, -0.5]) - grid.origin) / grid.spacing).astype(int)
    assert grid.values[tuple(centre)] < 0  # inside
    assert grid.values.min() < 0 < grid.values.max()
    with pytest.raises(ValueError, match="pedestal_radius"):
        AorSetup(pedestal_radius=-1.0)


def test_aor_is_deterministic_for_a_seed(tmp_path):
    params = ParticleParams(friction_static=0.5, friction_dynamic=0.4)
    a = measure_aor(params, seed=3, setup=SMALL)
    b = measure_aor(params, seed=3, setup=SMALL)
    c = measure_aor(params, seed=4, setup=SMALL)
    assert a == b and np.array_equal(a.positions, b.positions)
    assert not np.array_equal(a.positions, c.positions)
    assert plot_heap(a, tmp_path / "heap.png").stat().st_size > 1000


def mean_aor(params: ParticleParams, seeds=(0, 1)) -> float:
    return float(np.mean([measure_aor(params, seed=s, setup=SMALL).angle_deg for s in seeds]))


def test_aor_rises_with_friction():
    low = mean_aor(ParticleParams(friction_static=0.02, friction_dynamic=0.016))
    high = mean_aor(ParticleParams(friction_static=1.0, friction_dynamic=0.8))
    assert high > low + 4.0


def test_aor_rises_with_cohesion():
    dry = mean_aor(ParticleParams(friction_static=0.3, friction_dynamic=0.24))
    sticky = mean_aor(ParticleParams(friction_static=0.3, friction_dynamic=0.24, cohesion=0.8))
    assert sticky > dry + 4.0


def test_unit_cube_maps_onto_the_bounds_and_selection_is_distinct():
    lo, hi = params_from_unit(np.zeros(3)), params_from_unit(np.ones(3))
    assert lo.friction_static == pytest.approx(0.02) and hi.friction_static == pytest.approx(1.0)
    assert lo.cohesion == 0.0 and hi.cohesion == 0.5
    assert hi.friction_dynamic == pytest.approx(0.8 * hi.friction_static)
    from powder_codesign.sim.calibrate import Evaluation

    u = [(0.5, 0.5, 0.5), (0.51, 0.5, 0.5), (0.2, 0.2, 0.2), (0.9, 0.1, 0.4)]
    history = [Evaluation(x, params_from_unit(np.array(x)), 0, a) for x, a in zip(u, [30.0, 30.1, 33.0, 45.0])]
    chosen = select_sets(history, 30.0, 3)
    assert [e.aor_deg for e in chosen] == [30.0, 33.0, 45.0]  # the near-duplicate is skipped


def test_only_cohesive_powders_are_calibrated_with_cohesion():
    assert max_cohesion(28.0) == max_cohesion(40.0) == 0.0  # Carr: "excellent" to "fair" flow without aid
    assert max_cohesion(41.0) == max_cohesion(51.0) == 0.5
    u = np.array([[0.3, 0.9, 0.6], [0.1, 0.0, 0.2]])
    wall = WALL_FRICTION["sand"]
    assert params_from_unit(_constrained(u, 0.0, wall)[0]).cohesion == 0.0
    # cohesion within its full range is untouched, and so are friction and the input
    full = _constrained(u, 0.5, wall)
    assert np.array_equal(full[:, :WALL_AXIS], u[:, :WALL_AXIS]) and u[0, WALL_AXIS] == 0.6
    assert _constrained(u, 0.25, wall)[0, 1] == 0.5 and _constrained(u, 0.25, wall)[0, 0] == 0.3


def test_calibration_fixes_the_wall_friction_to_the_powders_friction_against_pla():
    u = np.array([[0.3, 0.9, 0.6], [0.1, 0.0, 0.2]])
    for name, wall in WALL_FRICTION.items():
        fixed = _constrained(u, 0.5, wall)
        for row in fixed:
            p = params_from_unit(row)
            assert p.wall_friction_static == pytest.approx(wall), name
            assert p.wall_friction_dynamic == pytest.approx(0.8 * wall), name
    _, lo, hi, _ = SPACE[WALL_AXIS]
    for bad in (lo - 0.01, hi + 0.01):
        with pytest.raises(ValueError, match="wall_friction"):
            _constrained(u, 0.5, bad)


@pytest.mark.parametrize("fidelity", ["low", "high"])
def test_a_set_whose_bed_compresses_is_not_kept(fidelity):
    # SPEC §2.2: every kept set settles into a brim-full bed that passes its fidelity's check (high: below
    # 2 % mean and 10 % max overlap, low: 3 % and 20 %); a strongly cohesive powder pulls its bed tighter
    # than a free-flowing one
    config = fidelity_config(fidelity)
    free = bed_overlap(ParticleParams(friction_static=0.21, friction_dynamic=0.168, wall_friction_static=0.36,
                                      wall_friction_dynamic=0.288), config)  # the shipped sand's
    sticky = bed_overlap(ParticleParams(friction_static=0.05, friction_dynamic=0.04, cohesion=0.5,
                                        wall_friction_static=0.5, wall_friction_dynamic=0.4), config)
    assert config.bed_passes(*free)
    assert sticky[0] > free[0] and not config.bed_passes(*sticky)


def test_a_weak_cohesion_does_not_soften_a_bed():
    # a pull of vanishing stiffness must not change how hard the contacts push: averaged together with the
    # contacts, each cohesive neighbour diluted their correction (a cohesion of 0.005 raised the mean overlap
    # from 1.6 % to 2.5 %); averaged apart, it changes it by about 1 %
    config = fidelity_config("low")
    dry, weak = (bed_overlap(ParticleParams(friction_static=0.36, friction_dynamic=0.288, cohesion=c,
                                            wall_friction_static=0.47, wall_friction_dynamic=0.376), config)
                 for c in (0.0, 0.005))
    assert abs(weak[0] - dry[0]) < 0.1 * dry[0]


def test_a_cohesive_powder_is_also_searched_by_friction_alone():
    # every other test of a cohesive powder's search has no cohesion, so that the bed check can choose the
    # friction-only sets where the cohesive ones compress their beds (a tiny budget: two tests, one set
    # re-measured on two pours)
    from powder_codesign.sim.calibrate import calibrate_material

    history: list = []
    material = calibrate_material("sticky", 45.0, k=1, budget=2, seed=3, config=fidelity_config("low"),
                                  history=history, n_init=2, repeats=2)
    assert history[0].params.cohesion > 0.0 and history[1].params.cohesion == 0.0
    assert len(material.parameter_sets) == 1


def test_a_cohesion_limit_caps_every_test_and_kept_set():
    # a low-fidelity powder is calibrated like its high-fidelity namesake: with that one's cohesion (here
    # none) as the cap, no test of the search and no kept set is cohesive, even for a powder whose angle
    # (45°) would open the cohesive range
    from powder_codesign.sim.calibrate import calibrate_material

    history: list = []
    material = calibrate_material("capped", 45.0, k=1, budget=2, seed=3, config=fidelity_config("low"),
                                  history=history, n_init=2, repeats=2, cohesion_limit=0.0)
    assert [e.params.cohesion for e in history] == [0.0, 0.0]
    assert all(p.cohesion == 0.0 for p in material.parameter_sets)
    with pytest.raises(InputError, match="cohesion_limit"):
        calibrate_material("capped", 45.0, budget=1, cohesion_limit=-0.1)
