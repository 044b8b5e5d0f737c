"""A tilting box with a low weir (issue 29): what a layer of powder keeps behind the weir when the box is
tilted past the angle of repose, against the Coulomb wedge h²/(2 tan(θ − α)) per unit width that a
cohesionless powder keeps there.

    python benchmarks/tilting_box.py [--material sand] [--set 0] [--tilts 35,40,45,55,65] [--fill random]
        [--library FILE]

The box is 8 × 4 mm with walls 4 mm tall and a 0.8 mm weir at its low end; about 1160 grains are dropped
into it at random (``--fill random``) or stacked in offset square layers (``lattice``), settled level, then
tilted in 0.5 s and held for 2 s. ``--library``: powders calibrated at other solver settings (e.g. without
shock propagation), run at those settings. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from powder_codesign.sim import load_library, motion
from powder_codesign.sim.particles import ParticleSystem
from powder_codesign.sim.sdf_grid import SdfGrid, box_distance

LENGTH, WIDTH, WEIR, SIDE, PLATE, WALL = 8.0, 4.0, 0.8, 4.0, 0.5, 0.5  # mm
GRAINS = 1160


def box_grid(spacing: float = 0.1, margin: float = 0.8) -> SdfGrid:
    """The open box (floor top at z = 0, weir at x = 0, the box behind it at x < 0), tabulated."""
    y0, y1 = -WIDTH / 2 - WALL, WIDTH / 2 + WALL

    def distance(g: np.ndarray) -> np.ndarray:
        parts = [box_distance(g, [-LENGTH - WALL, y0, -PLATE], [WALL, y1, 0.0]),  # floor
                 box_distance(g, [0.0, y0, -PLATE], [WALL, y1, WEIR]),  # weir
                 box_distance(g, [-LENGTH - WALL, y0, -PLATE], [-LENGTH, y1, SIDE]),  # back wall
                 box_distance(g, [-LENGTH - WALL, WIDTH / 2, -PLATE], [WALL, y1, SIDE]),
                 box_distance(g, [-LENGTH - WALL, y0, -PLATE], [WALL, -WIDTH / 2, SIDE])]
        return np.minimum.reduce(parts)

    return SdfGrid.tabulate(distance, [-LENGTH - WALL - margin, y0 - margin, -PLATE - margin],
                            [WALL + margin, y1 + margin, SIDE + margin], spacing)


def fill(radius: float, kind: str, seed: int = 0) -> np.ndarray:
    """About :data:`GRAINS` centres in the box: dropped at random without overlap, or in offset layers."""
    rng = np.random.default_rng(seed)
    margin = 1.1 * radius
    if kind == "lattice":
        a = 2.05 * radius
        xs, ys = np.arange(-LENGTH + margin, -margin, a), np.arange(-WIDTH / 2 + margin, WIDTH / 2 - margin, a)
        layers = []
        for k in range(int(np.ceil(GRAINS / (len(xs) * len(ys))))):
            gx, gy = np.meshgrid(xs + (k % 2) * a / 2, ys + (k % 2) * a / 2, indexing="ij")
            inside = (gx < -margin) & (gy < WIDTH / 2 - margin)
            layers.append(np.column_stack([gx[inside], gy[inside], np.full(inside.sum(), 1.05 * radius + 0.8 * k * a)]))
        points = np.concatenate(layers)[:GRAINS]
        return points + rng.uniform(-0.01, 0.01, points.shape) * radius
    kept: list[np.ndarray] = []
    while len(kept) < GRAINS:
        q = np.array([rng.uniform(-LENGTH + margin, -margin), rng.uniform(-WIDTH / 2 + margin, WIDTH / 2 - margin),
                      rng.uniform(1.05 * radius, SIDE - margin)])
        if not kept or cKDTree(np.array(kept)).query(q)[0] > 2.05 * radius:
            kept.append(q)
    return np.array(kept)


def kept_behind_weir(params, config, tilt_deg: float, kind: str) -> tuple[int, int, float]:
    """(grains settled, grains kept in the box after the tilt, grains per mm³ of the settled bed)."""
    system = ParticleSystem(box_grid(), config, body_a=LENGTH + WALL, body_b=WIDTH / 2 + WALL, body_c=PLATE)
    system.load(fill(config.radius_mm, kind), params)
    system.run(motion.hold(0.0, 0.4, config.dt), settle=True)
    bed = system.positions()
    top = float(np.percentile(bed[:, 2], 95))
    middle = (bed[:, 0] > -LENGTH + 1) & (bed[:, 0] < -1) & (bed[:, 2] < top - 0.5)
    density = float(middle.sum() / ((LENGTH - 2) * WIDTH * (top - 0.5)))
    theta = math.radians(tilt_deg)
    system.run(motion.incline(0.0, theta, 0.5, config.dt))
    system.run(motion.hold(theta, 2.0, config.dt))
    p = system.positions()
    return len(bed), int(((p[:, 0] < 0) & (p[:, 0] > -LENGTH) & (p[:, 2] > -0.1)).sum()), density


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--material", default="sand")
    parser.add_argument("--set", type=int, default=0)
    parser.add_argument("--tilts", default="35,40,45,55,65", help="tilts in degrees")
    parser.add_argument("--fill", choices=("random", "lattice"), default="random")
    parser.add_argument("--library", type=Path, default=None)
    parser.add_argument("--fidelity", default="low")
    args = parser.parse_args(argv)
    library = load_library(args.library, args.fidelity)
    config = library.solver_config(args.fidelity)
    material = library[args.material]
    params, aor = material.parameter_sets[args.set], material.measured_aor_deg[args.set]
    print(f"{args.material} set {args.set} (AoR {aor:.1f}°), shock {config.shock:g}, {args.fill} fill, "
          f"weir {WEIR} mm")
    print("| tilt | settled | kept | kept % | Coulomb wedge % |")
    print("|---|---|---|---|---|")
    for tilt in (float(t) for t in args.tilts.split(",")):
        n, kept, density = kept_behind_weir(params, config, tilt, args.fill)
        wedge = density * WIDTH * WEIR**2 / (2 * math.tan(math.radians(tilt - aor))) if tilt > aor else float("inf")
        print(f"| {tilt:g}° | {n} | {kept} | {100 * kept / n:.0f} % | {min(100.0, 100 * wedge / n):.0f} % |",
              flush=True)


if __name__ == "__main__":
    main()
