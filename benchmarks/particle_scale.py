"""Particle scale: accuracy against cost. The same 50 mg load of one powder, dispensed by the same script,
resolved with ever finer particles (mass per particle ∝ r³, same grain density).

    .venv/bin/python benchmarks/particle_scale.py [--repeats 2]

Prints a Markdown table: radius, particles, mass per particle, dispensed mass after each half of the
script, wall time per episode (median).
"""

from __future__ import annotations

import argparse
import statistics
import time

from powder_codesign import ToolDesign
from powder_codesign.sim import PowderSim, fidelity_config
from powder_codesign.sim.loading import settled_bed
from powder_codesign.sim.materials import ParticleParams

POWDER = ParticleParams(friction_static=0.2, friction_dynamic=0.16, wall_friction_static=0.2,
                        wall_friction_dynamic=0.16)
ACTIONS = [(3.0, 3.0)] * 10  # ten maximal feasible steps
LOAD_MG = 45.0  # about 80 % of the micro-spoon's capacity
RADII = (0.18, 0.15, 0.13)
BASE_RADIUS, BASE_MASS = 0.18, 0.05


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    design = ToolDesign()
    print("| radius mm | particles | mg/particle | dispensed after 5 steps mg | after 10 steps mg | episode s |")
    print("|---|---|---|---|---|---|")
    for radius in RADII:
        mass = BASE_MASS * (radius / BASE_RADIUS) ** 3
        n = round(LOAD_MG / mass)
        config = fidelity_config("low").replace(radius_mm=radius, particle_mass_mg=mass)
        bed = settled_bed(design, POWDER, n, config)
        walls, curves = [], []
        for _ in range(args.repeats):
            sim = PowderSim(design, config, seed=0)
            sim.load(bed, POWDER)
            start = time.perf_counter()
            curve = [sim.step(incline, shake).dispensed_mg for incline, shake in ACTIONS]
            walls.append(time.perf_counter() - start)
            curves.append(curve)
        curve = curves[0]
        print(f"| {radius:.2f} | {n} | {mass:.4f} | {curve[4]:.2f} | {curve[9]:.2f} | "
              f"{statistics.median(walls):.2f} |", flush=True)


if __name__ == "__main__":
    main()
