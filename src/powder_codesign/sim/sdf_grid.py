"""The tool's signed distance sampled on a regular grid in the tool frame, for fast collision queries.

In the tool frame the tool does not move, so its analytic collider is tabulated once per design
(spacing 0.1 mm by default) and queried by trilinear interpolation, which also gives a gradient.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from powder_codesign.morphology import ToolDesign
from powder_codesign.morphology.collider import tool_sdf_many

OUTSIDE = 1.0e3  # value returned outside the tabulated box (no contact possible)


@dataclass(frozen=True)
class SdfGrid:
    """Tabulated signed distance: ``values[i, j, k]`` at ``origin + (i, j, k) * spacing`` (mm)."""

    values: np.ndarray  # float32 (nx, ny, nz)
    origin: np.ndarray  # float64 (3,)
    spacing: float

    @classmethod
    def tabulate(cls, distance: Callable[[np.ndarray], np.ndarray], lo: Sequence[float], hi: Sequence[float],
                 spacing: float = 0.1) -> SdfGrid:
        """Tabulate *distance* (points (nx, ny, nz, 3) → signed distances (nx, ny, nz)) on the grid of
        *spacing* from the corner *lo* to at least *hi* (mm)."""
        lo_ = np.asarray(lo, dtype=np.float64)
        shape = np.ceil((np.asarray(hi, dtype=np.float64) - lo_) / spacing).astype(int) + 1
        axes = [lo_[i] + spacing * np.arange(shape[i]) for i in range(3)]
        points = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        return cls(np.asarray(distance(points)).reshape(tuple(shape)).astype(np.float32), lo_, float(spacing))

    @classmethod
    def for_design(cls, design: ToolDesign, spacing: float = 0.1, margin: float = 1.0) -> SdfGrid:
        """Tabulate *design*'s collider (bowl and spikes, no handle) with *margin* mm around it."""
        a, b, c = design.semi_axes
        t = design.geometry.t
        top = float(design.spike_heights().max())
        geom = design.geometry
        shape, rects = geom.collider_shape(include_handle=False), geom.collider_rects()
        return cls.tabulate(lambda p: tool_sdf_many(p.reshape(-1, 3), shape, rects),
                            [-a - t - margin, -b - t - margin, -c - t - margin],
                            [a + t + margin, b + t + margin, top + margin], spacing)


def box_distance(points: np.ndarray, lo: Sequence[float], hi: Sequence[float]) -> np.ndarray:
    """Exact signed distance of *points* (..., 3) to the solid axis-aligned box from *lo* to *hi* (mm)."""
    lo_, hi_ = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    d = np.abs(points - (lo_ + hi_) / 2) - (hi_ - lo_) / 2
    return np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(d.max(axis=-1), 0.0)


@njit(cache=True, error_model="numpy")
def sample_sdf(grid: np.ndarray, origin: np.ndarray, spacing: float, px: float, py: float, pz: float):
    """Trilinear value and gradient of the tabulated SDF at a point: ``(value, gx, gy, gz)``."""
    fx = (px - origin[0]) / spacing
    fy = (py - origin[1]) / spacing
    fz = (pz - origin[2]) / spacing
    nx, ny, nz = grid.shape
    if fx < 0.0 or fy < 0.0 or fz < 0.0 or fx >= nx - 1 or fy >= ny - 1 or fz >= nz - 1:
        return OUTSIDE, 0.0, 0.0, 1.0
    i, j, k = math.floor(fx), math.floor(fy), math.floor(fz)
    u, v, w = fx - i, fy - j, fz - k
    c000 = grid[i, j, k]
    c100 = grid[i + 1, j, k]
    c010 = grid[i, j + 1, k]
    c110 = grid[i + 1, j + 1, k]
    c001 = grid[i, j, k + 1]
    c101 = grid[i + 1, j, k + 1]
    c011 = grid[i, j + 1, k + 1]
    c111 = grid[i + 1, j + 1, k + 1]
    c00 = c000 + (c100 - c000) * u
    c10 = c010 + (c110 - c010) * u
    c01 = c001 + (c101 - c001) * u
    c11 = c011 + (c111 - c011) * u
    c0 = c00 + (c10 - c00) * v
    c1 = c01 + (c11 - c01) * v
    value = c0 + (c1 - c0) * w
    gz = (c1 - c0) / spacing
    gy = ((c10 - c00) * (1 - w) + (c11 - c01) * w) / spacing
    dx00 = c100 - c000
    dx10 = c110 - c010
    dx01 = c101 - c001
    dx11 = c111 - c011
    gx = ((dx00 * (1 - v) + dx10 * v) * (1 - w) + (dx01 * (1 - v) + dx11 * v) * w) / spacing
    return value, gx, gy, gz
