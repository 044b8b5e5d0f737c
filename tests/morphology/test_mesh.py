"""The printable mesh: watertight single body, the same solid as the collider, STL and renders."""

from __future__ import annotations

import io
import zlib

import numpy as np
import pytest
import trimesh
from PIL import Image

from powder_codesign import ToolDesign
from powder_codesign.morphology.mesh import cavity_mesh
from tests.conftest import ALL_TEST_DESIGNS


def _shell_points(design: ToolDesign, rng: np.random.Generator, n: int = 200) -> np.ndarray:
    """Points halfway through the bowl wall (below the rim), by construction inside the solid."""
    a, b, c = design.semi_axes
    th = rng.uniform(0.05, 1.45, n)
    ph = rng.uniform(0, 2 * np.pi, n)
    p = np.column_stack([a * np.sin(th) * np.cos(ph), b * np.sin(th) * np.sin(ph), -c * np.cos(th)])
    normal = p / np.array([a * a, b * b, c * c])
    return p + 0.4 * normal / np.linalg.norm(normal, axis=1, keepdims=True)


def _spike_points(design: ToolDesign, rng: np.random.Generator, n: int = 100) -> np.ndarray:
    """Points in the middle of existing spike walls."""
    geom = design.geometry
    rows = []
    for run in geom.runs:
        phi = rng.uniform(run.phi_lo + 0.02, run.phi_hi - 0.02, n)
        xy = geom.rim.point(phi) + 0.4 * geom.rim.normal(phi)
        rows.append(np.column_stack([xy, rng.uniform(0.05, run.height - 0.05, n)]))
    return np.concatenate(rows) if rows else np.zeros((0, 3))


def _cavity_points(design: ToolDesign, rng: np.random.Generator, n: int = 200) -> np.ndarray:
    a, b, c = design.semi_axes
    p = rng.uniform(-1, 1, size=(4 * n, 3)) * np.array([a, b, c])
    p = p[(p[:, 2] < -0.05) & (((p / np.array([a, b, c])) ** 2).sum(1) < 0.9)]
    return p[:n]


#: The default run's share of the designs (about a second each): the named designs of the bench and the
#: searches, and the first 12 random ones. The grid's other designs and the other random ones run with the slow
#: tests (make test-all).
EVERYDAY = {"preset:standard", *(f"preset:config-{i}" for i in range(1, 10)),
            *(f"preset:{p}bohb-{c}" for p in ("", "sim") for c in "abc"), *(f"random:{i}" for i in range(12))}


@pytest.mark.parametrize("name", [name if name in EVERYDAY else pytest.param(name, marks=pytest.mark.slow)
                                  for name in ALL_TEST_DESIGNS])
def test_mesh_is_one_watertight_body_and_the_same_solid_as_the_collider(name):
    design = ALL_TEST_DESIGNS[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()))  # str's hash() changes from process to process
    mesh = design.mesh(layer_height=None)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_volume
    assert len(mesh.split(only_watertight=False)) == 1
    assert mesh.volume == pytest.approx(design.geometry.solid_volume(), rel=0.01)
    assert cavity_mesh(design).volume == pytest.approx(design.geometry.cavity_volume(), rel=0.01)

    on_surface, _ = trimesh.sample.sample_surface(mesh, 3000, seed=int(rng.integers(1 << 31)))
    assert np.abs(design.sdf(on_surface)).max() < 0.02

    solid = np.concatenate([_shell_points(design, rng), _spike_points(design, rng)])
    assert np.all(design.sdf(solid) < 0)
    cavity = _cavity_points(design, rng)
    assert np.all(design.sdf(cavity) > 0)
    # the points lie ≥ 0.35 mm from any surface: a coarse tessellation classifies them as well, faster
    coarse = design.mesh(layer_height=None, resolution=0.6)
    assert coarse.contains(solid).all() and not coarse.contains(cavity).any()


def test_random_points_agree_with_the_mesh_away_from_the_surface(rng):
    design = ToolDesign.preset("bohb-c")
    mesh = design.mesh(layer_height=None, resolution=0.6)  # chord error < 0.1 mm
    points = rng.uniform([-12, -5, -5], [10, 5, 3], size=(3000, 3))
    sdf = design.sdf(points)
    clear = np.abs(sdf) > 0.1
    assert np.array_equal(mesh.contains(points[clear]), sdf[clear] < 0)


def test_printed_spike_heights_are_whole_layers():
    design = ToolDesign(1.13, 1.0, (1 / 3, 2 / 3, 1) + (0,) * 11)
    exact = design.spike_heights()[:3]
    printed = np.array(design.mesh().metadata["spike_heights_mm"][:3])
    assert np.allclose(printed * 10, np.round(printed * 10)) and np.all(np.abs(printed - exact) <= 0.05 + 1e-9)
    assert design.mesh().bounds[1, 2] == pytest.approx(printed.max())


def test_stl_round_trip_keeps_the_volume(tmp_path):
    design = ToolDesign.preset("simbohb-b")
    path = design.to_stl(tmp_path / "b.stl")
    loaded = trimesh.load(path)
    assert loaded.is_watertight
    assert loaded.volume == pytest.approx(design.mesh().volume, rel=1e-6)
    assert not list(tmp_path.glob(".*tmp"))  # the atomic write left no temporary file


def _spike_pixels(png: bytes) -> int:
    """Pixels in the renderer's orange spike colour."""
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.sum((r > g + 40) & (g > b + 20)))


def test_renders_are_non_empty_and_show_the_spikes(tmp_path):
    from powder_codesign.morphology.render import render_design_png

    plain = render_design_png(ToolDesign())
    spiky = render_design_png(ToolDesign.preset("simbohb-b"))
    img = np.asarray(Image.open(io.BytesIO(plain)).convert("L"))
    assert img.shape[0] > 200 and (img < 200).mean() > 0.05  # a drawing, not a blank page
    assert _spike_pixels(plain) == 0
    assert _spike_pixels(spiky) > 2000
    path = ToolDesign().render(tmp_path / "std.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
