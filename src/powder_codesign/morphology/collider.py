"""Analytic signed-distance collider of the tool in the tool frame, as numba kernels (SPEC §1, §2).

The solid is ``(outer half-shell ∪ rim band ∪ handle box) ∖ bowl cavity`` where

* the cavity is the inner ellipsoid (semi-axes a, b, c),
* the outer half-shell is the ellipsoid grown outwards by the wall thickness t, below z = 0,
* the rim band holds the spikes: points whose 2-D distance to the rim ellipse is in [0, t], with
  0 ≤ z ≤ H(φ) where φ is the rim parameter of the foot point,
* the handle is a box behind the bowl (optional: the simulator leaves it out).

Distances combine by min/max, so the zero level set is exactly the solid's surface (the mesh of
:mod:`powder_codesign.morphology.mesh` is a tessellation of the same surfaces); away from it the value is
a bound on the true distance, exact near flat and smooth parts.

Everything is plain float64 arrays so that the simulator's kernels can call :func:`tool_sdf` directly:

* ``shape``: ``[a, b, c, t, hx0, hx1, hy, hz0, hz1, use_handle]`` (see :data:`SHAPE_FIELDS`),
* ``rects``: ``(n, 3)`` rows ``[phi_lo, phi_hi, height]``, one per spike rectangle in (φ, z), each
  extended over taller neighbours so that the union of rectangles has no internal seams. A row with
  ``phi_hi - phi_lo >= 2π`` is a closed ring.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

SHAPE_FIELDS = (
    "a",
    "b",
    "c",
    "t",
    "handle_x0",
    "handle_x1",
    "handle_half_width",
    "handle_z0",
    "handle_z1",
    "use_handle",
)
FAR = 1.0e9
TWO_PI = 2.0 * math.pi


@njit(cache=True, error_model="numpy")
def ellipsoid_foot(px: float, py: float, pz: float, a: float, b: float, c: float):
    """Signed distance from a point to an ellipsoid's surface and the closest surface point.

    Root of Eberly's F(t) = Σ (e_i y_i / (t + e_i²))² − 1 by Newton from the left (F is convex and
    decreasing there, so the iterates rise monotonically to the root). Negative inside.
    Returns ``(distance, fx, fy, fz)``.
    """
    y0, y1, y2 = abs(px), abs(py), abs(pz)
    e0, e1, e2 = a, b, c
    # index of the smallest semi-axis
    k = 0
    emin = e0
    if e1 < emin:
        k, emin = 1, e1
    if e2 < emin:
        k, emin = 2, e2
    yk = y0 if k == 0 else (y1 if k == 1 else y2)
    inside = (y0 / e0) ** 2 + (y1 / e1) ** 2 + (y2 / e2) ** 2 < 1.0
    if yk <= 1e-12 * emin and inside:
        # Point on the plane of the smallest axis: the closest point may leave that plane.
        s = 0.0
        x0 = x1 = x2 = 0.0
        if k != 0:
            d = e0 * e0 - emin * emin
            r = e0 * y0 / d if d > 1e-300 else 0.0
            s += r * r
            x0 = e0 * r
        if k != 1:
            d = e1 * e1 - emin * emin
            r = e1 * y1 / d if d > 1e-300 else 0.0
            s += r * r
            x1 = e1 * r
        if k != 2:
            d = e2 * e2 - emin * emin
            r = e2 * y2 / d if d > 1e-300 else 0.0
            s += r * r
            x2 = e2 * r
        if s < 1.0:
            xk = emin * math.sqrt(1.0 - s)
            if k == 0:
                x0 = xk
            elif k == 1:
                x1 = xk
            else:
                x2 = xk
            dist = math.sqrt((y0 - x0) ** 2 + (y1 - x1) ** 2 + (y2 - x2) ** 2)
            return -dist, math.copysign(x0, px), math.copysign(x1, py), math.copysign(x2, pz)
    if yk <= 1e-12 * emin:
        # the smallest axis's term vanishes: drop it (its pole would sit at the start point)
        if k == 0:
            y0 = 0.0
        elif k == 1:
            y1 = 0.0
        else:
            y2 = 0.0
        t = -emin * emin
    else:
        t = -emin * emin + emin * yk
    # Any t at which one term is ≥ 1 has F(t) ≥ 0: start from the largest such bound.
    t = max(t, -e0 * e0 + e0 * y0, -e1 * e1 + e1 * y1, -e2 * e2 + e2 * y2)
    for _ in range(200):
        q0 = e0 * y0 / (t + e0 * e0) if y0 > 0.0 else 0.0
        q1 = e1 * y1 / (t + e1 * e1) if y1 > 0.0 else 0.0
        q2 = e2 * y2 / (t + e2 * e2) if y2 > 0.0 else 0.0
        f = q0 * q0 + q1 * q1 + q2 * q2 - 1.0
        df = 0.0
        if y0 > 0.0:
            df -= 2.0 * q0 * q0 / (t + e0 * e0)
        if y1 > 0.0:
            df -= 2.0 * q1 * q1 / (t + e1 * e1)
        if y2 > 0.0:
            df -= 2.0 * q2 * q2 / (t + e2 * e2)
        if df == 0.0:
            break
        dt = -f / df
        t += dt
        if abs(dt) <= 1e-14 * max(1.0, abs(t)):
            break
    x0 = e0 * e0 * y0 / (t + e0 * e0) if y0 > 0.0 else 0.0
    x1 = e1 * e1 * y1 / (t + e1 * e1) if y1 > 0.0 else 0.0
    x2 = e2 * e2 * y2 / (t + e2 * e2) if y2 > 0.0 else 0.0
    dist = math.sqrt((y0 - x0) ** 2 + (y1 - x1) ** 2 + (y2 - x2) ** 2)
    if inside:
        dist = -dist
    return dist, math.copysign(x0, px), math.copysign(x1, py), math.copysign(x2, pz)


@njit(cache=True, error_model="numpy")
def ellipsoid_distance_many(points: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    """Signed distances of an (n, 3) array of points to the ellipsoid with semi-axes a, b, c."""
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        out[i] = ellipsoid_foot(points[i, 0], points[i, 1], points[i, 2], a, b, c)[0]
    return out


@njit(cache=True, error_model="numpy")
def ellipse_foot(px: float, py: float, a: float, b: float):
    """Signed 2-D distance to the ellipse (x/a)² + (y/b)² = 1 and the foot point's parameter φ."""
    d, fx, fy, _ = ellipsoid_foot(px, py, 0.0, a, b, FAR)
    return d, math.atan2(fy / b, fx / a)


@njit(cache=True, error_model="numpy")
def box_sdf(px, py, pz, x0, x1, hy, z0, z1):
    """Exact signed distance to the axis-aligned box [x0, x1] × [−hy, hy] × [z0, z1]."""
    cx, cz = 0.5 * (x0 + x1), 0.5 * (z0 + z1)
    qx = abs(px - cx) - 0.5 * (x1 - x0)
    qy = abs(py) - hy
    qz = abs(pz - cz) - 0.5 * (z1 - z0)
    ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
    return math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)


@njit(cache=True, error_model="numpy")
def band_sdf(px, py, pz, a, b, t, rects):
    """Signed distance bound to the spike walls on the rim (``FAR`` when there are no spikes)."""
    n = rects.shape[0]
    if n == 0:
        return FAR
    d2, phi = ellipse_foot(px, py, a, b)
    radial = abs(d2 - 0.5 * t) - 0.5 * t
    speed = math.sqrt((a * math.sin(phi)) ** 2 + (b * math.cos(phi)) ** 2)  # ds/dφ on the rim
    best = FAR
    for r in range(n):
        lo, hi, h = rects[r, 0], rects[r, 1], rects[r, 2]
        if hi - lo >= TWO_PI - 1e-12:
            along = -FAR
        else:
            mid = 0.5 * (lo + hi)
            delta = (phi - mid + math.pi) % TWO_PI - math.pi
            along = (abs(delta) - 0.5 * (hi - lo)) * speed
        value = max(radial, max(along, max(pz - h, -pz)))
        if value < best:
            best = value
    return best


@njit(cache=True, error_model="numpy")
def tool_sdf(px: float, py: float, pz: float, shape: np.ndarray, rects: np.ndarray) -> float:
    """Signed distance bound (mm) from a tool-frame point to the tool solid; negative inside."""
    a, b, c, t = shape[0], shape[1], shape[2], shape[3]
    d_ell, _, _, _ = ellipsoid_foot(px, py, pz, a, b, c)
    solid = max(d_ell - t, pz)  # outer half-shell, cavity removed below
    if rects.shape[0] > 0:
        solid = min(solid, band_sdf(px, py, pz, a, b, t, rects))
    if shape[9] > 0.5:
        solid = min(solid, box_sdf(px, py, pz, shape[4], shape[5], shape[6], shape[7], shape[8]))
    return max(solid, -d_ell)


@njit(cache=True, error_model="numpy")
def tool_sdf_many(points: np.ndarray, shape: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """:func:`tool_sdf` for an (n, 3) array of points.

    Serial on purpose: a parallel kernel starts numba's OpenMP threads, which set PyTorch's (the same OpenMP
    runtime) to all cores, and two trainings side by side then ran their updates up to ten times slower. A
    design's SDF grid takes well under a second on one thread."""
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        out[i] = tool_sdf(points[i, 0], points[i, 1], points[i, 2], shape, rects)
    return out
