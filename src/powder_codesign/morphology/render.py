"""PNG renders of a design: top, side and three-quarter views of the printable mesh (matplotlib,
painter's algorithm with Lambert shading, no display needed)."""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.collections import PolyCollection

from powder_codesign.utils.io import atomic_write_bytes

if TYPE_CHECKING:
    import trimesh

    from powder_codesign.morphology.design import ToolDesign

BOWL_COLOUR = np.array([0.30, 0.55, 0.85])
SPIKE_COLOUR = np.array([0.90, 0.45, 0.20])
LIGHT = np.array([0.4, -0.6, 0.7]) / np.linalg.norm([0.4, -0.6, 0.7])


def _view_matrix(elevation: float, azimuth: float) -> np.ndarray:
    """Rows: screen-right, screen-up and towards-viewer axes for a camera at (elevation, azimuth) deg."""
    el, az = np.radians(elevation), np.radians(azimuth)
    towards = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    up_hint = np.array([0.0, 0.0, 1.0]) if abs(elevation) < 89 else np.array([0.0, 1.0, 0.0])
    right = np.cross(up_hint, towards)
    right /= np.linalg.norm(right)
    up = np.cross(towards, right)
    return np.stack([right, up, towards])


def draw_mesh(
    ax: plt.Axes, mesh: trimesh.Trimesh, elevation: float, azimuth: float, x_window: tuple[float, float] | None = None
) -> None:
    """Draw *mesh* on *ax* as seen from (elevation, azimuth); faces above z = 0 are spike-coloured.
    The axes frame the part of the mesh with x inside *x_window* (mm)."""
    tris = mesh.triangles
    normals = mesh.face_normals
    view = _view_matrix(elevation, azimuth)
    framed = mesh.vertices
    if x_window is not None:
        framed = framed[(framed[:, 0] >= x_window[0]) & (framed[:, 0] <= x_window[1])]
    projected = tris @ view.T
    facing = normals @ view[2] > 0
    projected, normals, tris = projected[facing], normals[facing], tris[facing]
    order = np.argsort(projected[:, :, 2].mean(axis=1))  # far faces first
    shade = 0.35 + 0.65 * np.clip(normals @ LIGHT, 0.0, 1.0)
    above = tris[:, :, 2].mean(axis=1) > 1e-3
    base = np.where(above[:, None], SPIKE_COLOUR, BOWL_COLOUR)
    colours = np.clip(base * shade[:, None], 0, 1)
    ax.add_collection(
        PolyCollection(projected[order, :, :2], facecolors=colours[order], edgecolors=colours[order], linewidths=0.1)
    )
    screen = framed @ view[:2].T
    lo, hi = screen.min(0), screen.max(0)
    pad = 0.05 * (hi - lo).max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])


def render_design_png(design: ToolDesign, title: str | None = None, dpi: int = 110) -> bytes:
    """PNG bytes of the design from above, from the side and in a three-quarter view."""
    mesh = design.mesh(resolution=0.3)
    window = (-design.semi_axes[0] - 4.0, design.semi_axes[0] + 2.0)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.6), gridspec_kw={"width_ratios": [1, 1, 1.1]})
    for ax, (name, el, az) in zip(axes, [("top", 90, -90), ("side", 0, -90), ("three-quarter", 35, -60)]):
        draw_mesh(ax, mesh, el, az, x_window=window)
        ax.set_title(name, fontsize=9)
    a, b, c = design.semi_axes
    fig.suptitle(title or design.key, fontsize=10)
    fig.text(
        0.5,
        0.02,
        f"bowl {2 * a:.1f} × {2 * b:.1f} × {c:.2f} mm, V = {design.volume():.0f} mm³, "
        f"capacity = {design.capacity():.0f} mm³",
        ha="center",
        fontsize=8,
    )
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return buf.getvalue()


def render_design(design: ToolDesign, path: Path, title: str | None = None) -> Path:
    """Write :func:`render_design_png` to *path* atomically."""
    return atomic_write_bytes(path, render_design_png(design, title=title))
