"""Rim arcs, spike runs, the ellipsoid distance kernel and the collider's analytic properties."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize

from powder_codesign import ToolDesign
from powder_codesign.morphology.collider import ellipsoid_foot
from powder_codesign.morphology.space import ARC_FRACTIONS


def test_arc_boundaries_follow_arc_length_counter_clockwise_from_the_tip():
    geom = ToolDesign(1.0, 1.3).geometry
    rim = geom.rim
    lengths = np.diff(rim.arc_length(geom.spike_phis))
    assert np.allclose(lengths / rim.perimeter, ARC_FRACTIONS, atol=1e-12)
    assert geom.spike_phis[0] == 0.0 and geom.spike_phis[-1] == pytest.approx(2 * math.pi)
    # spikes 0-3 run from the tip towards +y; the eight small spikes are the quarter centred on the tip
    assert rim.point(geom.spike_phis[2])[1] > 0 and rim.point(geom.spike_phis[12])[1] < 0
    assert float(rim.arc_length(geom.spike_phis[4])) == pytest.approx(rim.perimeter / 8)
    # the perimeter against Ramanujan's approximation
    a, b = rim.a, rim.b
    h = ((a - b) / (a + b)) ** 2
    assert rim.perimeter == pytest.approx(math.pi * (a + b) * (1 + 3 * h / (10 + math.sqrt(4 - 3 * h))), rel=1e-6)


def test_manual_configuration_opens_the_six_front_spikes():
    design = ToolDesign.preset("grid-d1.1-w1.1-manual")
    runs = design.geometry.runs
    assert len(runs) == 1 and (runs[0].first, runs[0].last) == (3, 10)
    points = design.geometry.rim.point(np.array([runs[0].phi_lo, runs[0].phi_hi]))
    assert points[0, 1] > 0 and points[1, 1] < 0 and np.all(points[:, 0] > 0)  # both ends in front


def test_runs_merge_equal_neighbours_and_wrap_over_the_tip():
    design = ToolDesign(1.0, 1.0, (1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1 / 3, 1))
    runs = design.geometry.runs
    by_height = {round(r.height, 6): r for r in runs}
    assert set(by_height) == {round(1 / 3, 6), 1.0}
    tall = by_height[1.0]
    assert (tall.first, tall.last) == (13, 15)  # spikes 13, 0, 1 as one wall over the tip
    rects = design.geometry.collider_rects()
    low = rects[np.isclose(rects[:, 2], 1 / 3)][0]
    # the low spike's collider rectangle reaches under its taller neighbours (no seam)
    assert low[1] - low[0] > tall.phi_hi - tall.phi_lo


@pytest.mark.parametrize("axes", [(8.0, 4.0, 3.0), (8.0, 2.8, 4.5), (8.0, 6.0, 2.1), (8.0, 3.0, 3.0)])
def test_ellipsoid_distance_against_direct_minimisation(axes, rng):
    a, b, c = axes
    for p in rng.uniform(-10, 10, size=(40, 3)) * np.array([1.0, 0.7, 0.6]):
        d, fx, fy, fz = ellipsoid_foot(*p, a, b, c)
        assert (fx / a) ** 2 + (fy / b) ** 2 + (fz / c) ** 2 == pytest.approx(1.0, abs=1e-9)

        def dist(angles, p=p):
            th, ph = angles
            q = np.array([a * math.sin(th) * math.cos(ph), b * math.sin(th) * math.sin(ph), c * math.cos(th)])
            return float(np.linalg.norm(q - p))

        starts = [(th, ph) for th in np.linspace(0.2, 2.9, 5) for ph in np.linspace(-3, 3, 6)]
        best = min(
            minimize(dist, s, method="Nelder-Mead", options={"xatol": 1e-10, "fatol": 1e-12}).fun for s in starts
        )
        assert abs(d) == pytest.approx(best, abs=1e-6)
        inside = (p[0] / a) ** 2 + (p[1] / b) ** 2 + (p[2] / c) ** 2 < 1
        assert (d < 0) == inside


def test_ellipsoid_distance_on_symmetry_planes():
    # a point on the plane of the smallest axis, deep inside: the closest point leaves the plane
    d, _, _, fz = ellipsoid_foot(0.0, 0.0, 0.0, 8.0, 4.0, 3.0)
    assert d == pytest.approx(-3.0) and abs(fz) == pytest.approx(3.0)
    d, *_ = ellipsoid_foot(9.0, 0.0, 0.0, 8.0, 4.0, 3.0)
    assert d == pytest.approx(1.0)


def test_collider_values_at_known_points():
    std = ToolDesign()
    pts = np.array(
        [
            [0, 0, -2.3],  # mid-wall under the centre (c = 1.9, t = 0.8): 0.4 inside
            [0, 0, -1.8],  # in the cavity, 0.1 above the inner surface
            [0, 0, -2.8],  # below the bowl, 0.1 from the outer surface
            [0, 2.9, -0.1],  # in the wall (b = 2.5) just under the rim
            [0, 2.9, 0.5],  # above the rim: no spikes on the standard tool
        ]
    )
    assert np.allclose(std.sdf(pts), [-0.4, 0.1, 0.1, -0.1, 0.5], atol=1e-9)
    full = ToolDesign(1.0, 1.0, (1,) * 14)
    assert full.sdf(np.array([[0, 2.9, 0.5]]))[0] == pytest.approx(-0.4)  # inside a spike wall
    assert full.sdf(np.array([[0, 2.9, 1.1]]))[0] == pytest.approx(0.1)  # 0.1 above its top (H_max = 1)


def test_collider_without_handle_ignores_the_handle():
    std = ToolDesign()
    in_handle = np.array([[-30.0, 0.0, -1.0]])
    assert std.sdf(in_handle)[0] < 0
    assert std.sdf(in_handle, include_handle=False)[0] > 10
