"""Simulator speed: wall time per 10-step episode in both fidelities, particle-substeps per second, at
the default load (90 % of the tool's measured capacity) and at half of it, with 1 and 2 threads; and the
overlap in the settled bed. (Twice the default load does not fit in the micro-spoon.)

    .venv/bin/python benchmarks/sim_speed.py [--repeats 3] [--design standard] [--material sand]

Prints a Markdown table (medians over the repeats). The first run of each kernel compiles it (numba
caches the result), so a warm-up episode runs before timing.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from powder_codesign import ToolDesign
from powder_codesign.sim import ParticleParams, PowderSim, fidelity_config, load_library
from powder_codesign.sim.loading import overlap_stats, settled_bed
from powder_codesign.sim.rollout import DEFAULT_ACTIONS, default_particles

# A mid-range powder, fixed here so that the benchmark does not move when the library is recalibrated.
POWDER = ParticleParams(friction_static=0.2, friction_dynamic=0.16, wall_friction_static=0.2,
                        wall_friction_dynamic=0.16)
ACTIONS = DEFAULT_ACTIONS  # ten maximal feasible steps: incline 3°, shake 3 mm


def episode(design: ToolDesign, fidelity: str, bed: np.ndarray, threads: int,
            powder: ParticleParams = POWDER) -> tuple[float, int, float]:
    """Wall time, particle-substeps and dispensed mass of one scripted episode."""
    sim = PowderSim(design, fidelity_config(fidelity), seed=0, threads=threads)
    sim.load(bed, powder)
    work = 0
    start = time.perf_counter()
    for incline, shake in ACTIONS:
        before = sim.simulated  # substeps the kernel ran (not the balance waits, which only advance the clock)
        in_scene = int(sim.in_scene.sum())
        result = sim.step(incline, shake)
        work += (sim.simulated - before) * in_scene  # an upper bound: particles leave during the step
    return time.perf_counter() - start, work, result.dispensed_mg


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--design", default="standard")
    parser.add_argument("--particles", type=int, action="append",
                        help="particle counts to run (repeatable; default: half and the default load)")
    parser.add_argument("--material", default=None,
                        help="a library material (its parameter set 0) instead of the fixed mid-range powder")
    args = parser.parse_args()
    design = ToolDesign.preset(args.design)
    powder = POWDER if args.material is None else load_library()[args.material].parameter_sets[0]
    low = fidelity_config("low")
    print(f"design {design.key}, powder {args.material or 'mid-range (mu 0.2)'}, radius {low.radius_mm} mm, "
          f"{low.particle_mass_mg} mg/particle, medians of {args.repeats}\n")
    print("| particles | mass mg | fidelity | threads | episode s | M particle-substeps/s | dispensed mg |"
          " bed overlap mean / max |")
    print("|---|---|---|---|---|---|---|---|")
    default = default_particles(design, low)
    for n in args.particles or (default // 2, default):
        bed = settled_bed(design, powder, n, low)
        mean, worst = overlap_stats(bed, low.radius_mm)
        for fidelity in ("low", "high"):
            for threads in (1, 2):
                episode(design, fidelity, bed, threads, powder)  # warm-up (compilation, caches)
                runs = [episode(design, fidelity, bed, threads, powder) for _ in range(args.repeats)]
                wall = statistics.median(r[0] for r in runs)
                rate = statistics.median(r[1] / r[0] for r in runs) / 1e6
                print(f"| {n} | {n * low.particle_mass_mg:.0f} | {fidelity} | {threads} | {wall:.2f} | "
                      f"{rate:.2f} | {runs[0][2]:.1f} | {100 * mean:.2f} % / {100 * worst:.1f} % |", flush=True)


if __name__ == "__main__":
    main()
