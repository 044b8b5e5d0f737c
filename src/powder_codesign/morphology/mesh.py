"""Printable triangle mesh of a design: (outer half-shell ∪ spikes ∪ handle) ∖ cavity, by manifold3d
booleans on tessellations of the very surfaces that :mod:`~powder_codesign.morphology.collider` uses."""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from powder_codesign.errors import InputError
from powder_codesign.morphology.geometry import ToolGeometry

if TYPE_CHECKING:
    from powder_codesign.morphology.design import ToolDesign


# The spike walls reach this far (mm) down into the rim so that the union fuses them by volume, not by a
# shared face; their outer face then stands proud of the curving outer wall by < 0.001 mm.
SPIKE_FOOT = 0.05


def _rim_phis(geom: ToolGeometry, resolution: float) -> np.ndarray:
    """Rim parameters spaced ≤ *resolution* mm apart in arc length, hitting every spike boundary."""
    rim, phis = geom.rim, []
    bounds = [float(rim.arc_length(p)) for p in geom.spike_phis]
    for s0, s1 in itertools.pairwise(bounds):
        n = max(4, math.ceil((s1 - s0) / resolution))
        phis.extend(rim.phi_at(s) for s in np.linspace(s0, s1, n + 1)[:-1])
    return np.array(phis)  # [0, 2π), closed ring


def _meridian_thetas(geom: ToolGeometry, resolution: float) -> np.ndarray:
    """Polar angles from the bottom pole (0) to the rim (π/2), ≤ *resolution* mm apart along the
    longest meridian of the outer wall (the inner one grown by the wall thickness, which stretches the
    spacing by 1 + t·κ where the shallow bowl curves sharply near its rim)."""
    theta = np.linspace(0.0, math.pi / 2, 2001)
    big = max(geom.a, geom.b)
    inner_speed = np.hypot(big * np.cos(theta), geom.c * np.sin(theta))
    speed = inner_speed * (1.0 + geom.t * big * geom.c / inner_speed**3)
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(theta))])
    n = max(8, math.ceil(s[-1] / resolution))
    return np.interp(np.linspace(0.0, s[-1], n + 1), s, theta)


def _ellipsoid_grid(geom: ToolGeometry, thetas: np.ndarray, phis: np.ndarray, offset: float) -> np.ndarray:
    """Points of the lower half-ellipsoid grown by *offset* along its normal, shape (nθ, nφ, 3)."""
    a, b, c = geom.a, geom.b, geom.c
    th, ph = np.meshgrid(thetas, phis, indexing="ij")
    p = np.stack([a * np.sin(th) * np.cos(ph), b * np.sin(th) * np.sin(ph), -c * np.cos(th)], axis=-1)
    n = p / np.array([a * a, b * b, c * c])
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return p + offset * n


def _grid_faces(n_rows: int, n_cols: int, first_row: int = 0) -> np.ndarray:
    """Quads (as two triangles) between consecutive rows of a closed ring grid, rows × cols."""
    r, c = np.meshgrid(np.arange(n_rows - 1), np.arange(n_cols), indexing="ij")
    v00 = (r + first_row) * n_cols + c
    v01 = (r + first_row) * n_cols + (c + 1) % n_cols
    v10 = v00 + n_cols
    v11 = v01 + n_cols
    return np.concatenate([np.stack([v00, v11, v10], -1).reshape(-1, 3), np.stack([v00, v01, v11], -1).reshape(-1, 3)])


def _outward(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Faces are built with one consistent winding; make it the outward one."""
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def _closed_cap_mesh(rings: np.ndarray, bottom: np.ndarray, top: np.ndarray) -> trimesh.Trimesh:
    """A closed mesh from rings (rows of points, each a closed loop) with a fan to a point at each end."""
    n_rows, n_cols, _ = rings.shape
    vertices = np.concatenate([rings.reshape(-1, 3), bottom[None], top[None]])
    faces = [_grid_faces(n_rows, n_cols)]
    ib, it = n_rows * n_cols, n_rows * n_cols + 1
    cols = np.arange(n_cols)
    faces.append(np.stack([np.full(n_cols, ib), (cols + 1) % n_cols, cols], -1))
    last = (n_rows - 1) * n_cols
    faces.append(np.stack([np.full(n_cols, it), last + cols, last + (cols + 1) % n_cols], -1))
    return _outward(trimesh.Trimesh(vertices, np.concatenate(faces), process=True))


def _spike_prism(geom: ToolGeometry, phi_lo: float, phi_hi: float, height: float, phis: np.ndarray) -> trimesh.Trimesh:
    """A spike wall: the rim band between the ellipse and its offset over [φ_lo, φ_hi], from just
    below the rim up to *height*; a closed ring when the interval is the whole rim."""
    two_pi = 2 * math.pi
    closed = phi_hi - phi_lo >= two_pi - 1e-12
    if closed:
        ring = phis
    else:
        unrolled = np.concatenate([phis - two_pi, phis, phis + two_pi])
        inside = unrolled[(unrolled > phi_lo + 1e-12) & (unrolled < phi_hi - 1e-12)]
        ring = np.concatenate([[phi_lo], inside, [phi_hi]])
    inner = geom.rim.point(ring)
    outer = inner + geom.t * geom.rim.normal(ring)
    m = len(ring)
    z0, z1 = np.full(m, -SPIKE_FOOT), np.full(m, height)
    # a 4-point section per φ: inner-bottom, outer-bottom, outer-top, inner-top
    section = np.stack(
        [
            np.column_stack([inner, z0]),
            np.column_stack([outer, z0]),
            np.column_stack([outer, z1]),
            np.column_stack([inner, z1]),
        ],
        axis=1,
    )
    faces = []
    for j in range(m if closed else m - 1):
        j1 = (j + 1) % m
        for k in range(4):
            a, b = 4 * j + k, 4 * j + (k + 1) % 4
            c, d = 4 * j1 + (k + 1) % 4, 4 * j1 + k
            faces += [[a, b, c], [a, c, d]]
    if not closed:
        last = 4 * (m - 1)
        faces += [[0, 3, 2], [0, 2, 1], [last, last + 1, last + 2], [last, last + 2, last + 3]]
    return _outward(trimesh.Trimesh(section.reshape(-1, 3), np.array(faces), process=True))


def _handle(geom: ToolGeometry) -> trimesh.Trimesh:
    x0, x1, hy, z0, z1 = geom.handle_box
    return trimesh.creation.box(bounds=[[x0, -hy, z0], [x1, hy, z1]])


def printed_spike_heights(design: ToolDesign, layer_height: float | None) -> np.ndarray:
    """The 14 spike heights (mm) as printed on layers of *layer_height* (``None``: exact): each rounded to the
    nearest layer. A layer taller than the lowest spike is refused, not silently rounded up to one layer."""
    heights = design.spike_heights()
    if layer_height is None:
        return heights
    if isinstance(layer_height, bool) or not isinstance(layer_height, (int, float)) or not 0 < layer_height < np.inf:
        raise InputError(f"layer_height: {layer_height!r} must be a positive finite height (mm) or None")
    standing = heights[heights > 0]
    if len(standing) and layer_height > standing.min() + 1e-9:
        raise InputError(f"layer_height: {layer_height:g} mm is taller than the lowest spike of {design.key} "
                         f"({standing.min():.3g} mm), which could not be printed at its height; use at most "
                         f"{standing.min():.3g} mm (or None / 0 for exact heights)")
    return np.where(heights > 0, np.maximum(np.round(heights / layer_height), 1) * layer_height, 0.0)


def build_mesh(
    design: ToolDesign, layer_height: float | None = 0.1, resolution: float = 0.15, include_handle: bool = True
) -> trimesh.Trimesh:
    """Watertight, single-body mesh of the tool in mm (see :meth:`ToolDesign.mesh`)."""
    if resolution <= 0:
        raise InputError(f"resolution: {resolution!r} must be a positive length in mm")
    heights = printed_spike_heights(design, layer_height)
    geom = ToolGeometry(design, heights=heights)
    phis = _rim_phis(geom, resolution)
    thetas = _meridian_thetas(geom, resolution)

    # outer half-shell: the grown lower half plus a flat lid at z = 0 (its rim row is at z = 0)
    outer = _ellipsoid_grid(geom, thetas[1:], phis, geom.t)
    pole = np.array([0.0, 0.0, -geom.c - geom.t])
    shell = _closed_cap_mesh(outer, pole, np.zeros(3))
    # cavity: the full inner ellipsoid (its upper half mirrors the lower)
    lower = _ellipsoid_grid(geom, thetas[1:], phis, 0.0)
    upper = lower[-2::-1] * np.array([1.0, 1.0, -1.0])
    cavity = _closed_cap_mesh(np.concatenate([lower, upper]), np.array([0, 0, -geom.c]), np.array([0, 0, geom.c]))
    # spike walls on the collider's rectangles: each reaches under its taller neighbours, so walls of
    # different heights overlap by volume instead of touching face to face
    parts = [shell] + [_spike_prism(geom, lo, hi, h, phis) for lo, hi, h in geom.collider_rects()]
    if include_handle:
        parts.append(_handle(geom))
    solid = trimesh.boolean.union(parts, engine="manifold")
    solid = trimesh.boolean.difference([solid, cavity], engine="manifold")
    solid.metadata["design"] = design.to_dict()
    solid.metadata["spike_heights_mm"] = heights.tolist()
    return solid


def cavity_mesh(design: ToolDesign, resolution: float = 0.15) -> trimesh.Trimesh:
    """The bowl's inner volume as a closed mesh: the lower inner half-ellipsoid with a lid at z = 0."""
    geom = design.geometry
    lower = _ellipsoid_grid(geom, _meridian_thetas(geom, resolution)[1:], _rim_phis(geom, resolution), 0.0)
    return _closed_cap_mesh(lower, np.array([0, 0, -geom.c]), np.zeros(3))
