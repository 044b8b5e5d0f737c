"""Simulator speed: time per 10-step episode (ten maximal steps: incline 5°, shake 3 mm) on one core, per
powder and fidelity, at half and at the default load (90 % of the standard tool's measured capacity) and,
as "double", the 1.1 × 1.1 open bowl at its default load (1.2× the standard tool's particles; twice the
standard tool's load does not fit in it) and, as "quadruple", Config 6 (the 1.5 × 1.5 bowl with a
full ring, about 4× the standard tool's particles) at its default load; with particle-substeps per second,
whose flatness over the loads is issue 28's "cost that does not explode with the bowl".

    .venv/bin/python benchmarks/sim_speed.py [--repeats 3] [--materials sand,salt] \\
        [--loads half,default,double,quadruple]

Prints a Markdown table of medians over the repeats: wall time and CPU time of the process (the kernels
are serial: on a busy machine the CPU time is the steadier figure), substeps run, rebuilds of the pair list
and the share of particle-substeps spent asleep. A warm-up episode runs first (numba compiles or loads its
cache, beds settle).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from powder_codesign import ToolDesign
from powder_codesign.sim import PowderSim, fidelity_config, load_library
from powder_codesign.sim import kernels as K
from powder_codesign.sim.loading import settle_settings, settled_bed
from powder_codesign.sim.rollout import DEFAULT_ACTIONS, default_particles

LOADS = {"half": ("standard", 0.5), "default": ("standard", 1.0), "double": ("grid-d1.1-w1.1-none", 1.0),
         "quadruple": ("config-6", 1.0)}


def episode(sim: PowderSim, bed: np.ndarray, params) -> dict[str, float]:
    """Figures of one episode of ten maximal steps from *bed*."""
    sim.load(bed, params)
    work = sleeping = 0
    wall, cpu = time.perf_counter(), time.process_time()
    for incline, shake in DEFAULT_ACTIONS:
        before, in_scene = sim.simulated, int(sim.in_scene.sum())
        result = sim.step(incline, shake, pieces=1)
        work += (sim.simulated - before) * in_scene  # an upper bound: particles leave during the step
        sleeping += int(sim.particles.asleep.sum())
    return {"wall": time.perf_counter() - wall, "cpu": time.process_time() - cpu, "work": work,
            "substeps": sim.simulated, "rebuilds": int(sim.particles.counters[K.REBUILDS]),
            "dispensed": result.dispensed_mg, "asleep": sleeping / (10 * len(bed))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--materials", default="sand,salt,sugar,semolina",
                        help="library materials (their parameter set 0), comma-separated")
    parser.add_argument("--loads", default="half,default,double")
    parser.add_argument("--fidelities", default="low,high")
    args = parser.parse_args()
    libraries = {f: load_library(fidelity=f) for f in args.fidelities.split(",")}
    low = fidelity_config("low")
    print(f"radius {low.radius_mm} mm, {low.particle_mass_mg} mg/particle, one core, medians of {args.repeats}\n")
    print("| powder | fidelity | load | particles | episode s (wall) | episode s (CPU) | substeps | rebuilds |"
          " asleep at step ends | M particle-substeps/s | dispensed mg |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    cpu_by_fidelity: dict[str, list[float]] = {}
    for load in args.loads.split(","):
        key, fraction = LOADS[load]
        design = ToolDesign.preset(key)
        n = round(fraction * default_particles(design, low))
        for material in args.materials.split(","):
            for fidelity in args.fidelities.split(","):
                params, config = libraries[fidelity][material].parameter_sets[0], fidelity_config(fidelity)
                bed = settled_bed(design, params, n, settle_settings(config))
                sim = PowderSim(design, config, seed=0)
                episode(sim, bed, params)  # warm-up
                runs = [episode(sim, bed, params) for _ in range(args.repeats)]
                med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
                if load == "default":
                    cpu_by_fidelity.setdefault(fidelity, []).append(med["cpu"])
                print(f"| {material} | {fidelity} | {load} | {n} | {med['wall']:.2f} | {med['cpu']:.2f} | "
                      f"{med['substeps']:.0f} | {med['rebuilds']:.0f} | {100 * med['asleep']:.0f} % | "
                      f"{med['work'] / med['cpu'] / 1e6:.2f} | {runs[0]['dispensed']:.1f} |", flush=True)
    for fidelity, values in cpu_by_fidelity.items():
        print(f"\nmedian over the powders at the default load, {fidelity} fidelity: "
              f"{statistics.median(values):.2f} s CPU per episode")


if __name__ == "__main__":
    main()
