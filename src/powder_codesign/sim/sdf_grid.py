"""The tool's signed distance sampled on a regular grid in the tool frame, for fast collision queries.

In the tool frame the tool does not move, so its analytic collider is tabulated once per design
(spacing 0.1 mm by default) and queried by trilinear interpolation, which also gives a gradient.
"""

from __future__ import annotations

import math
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
    def for_design(cls, design: ToolDesign, spacing: float = 0.1, margin: float = 1.0) -> SdfGrid:
        """Tabulate *design*'s collider (bowl and spikes, no handle) with *margin* mm around it."""
        a, b, c = design.semi_axes
        t = design.geometry.t
        top = float(design.spike_heights().max())
        lo = np.array([-a - t - margin, -b - t - margin, -c - t - margin])
        hi = np.array([a + t + margin, b + t + margin, top + margin])
        shape = np.ceil((hi - lo) / spacing).astype(int) + 1
        axes = [lo[i] + spacing * np.arange(shape[i]) for i in range(3)]
        gx, gy, gz = np.meshgrid(*axes, indexing="ij")
        points = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
        geom = design.geometry
        values = tool_sdf_many(points, geom.collider_shape(include_handle=False), geom.collider_rects())
        return cls(values.reshape(shape).astype(np.float32), lo.astype(np.float64), float(spacing))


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
