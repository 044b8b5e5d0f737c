"""Low fidelity's stepping, chosen by measurement (issue 28, SPEC §2.2 "Stepping per fidelity"): for each
candidate substep, iteration count and sleeping, the bed check of the standard tool's brim-full bed (low
fidelity asks < 3 % mean and < 20 % max overlap) and the cost and dose of ten maximal steps from the default
load, per powder (parameter set 0 of a library: high fidelity's shipped one unless told, calibrated at
0.5 ms × 3, so the candidates run the same powders and a candidate's dose is a pilot's until its powders
are recalibrated at its stepping).

    .venv/bin/python benchmarks/stepping_candidates.py [--candidates 0.5x3,0.5x2,1x4,1x4s] \\
        [--materials sand,semolina] [--repeats 3] [--library FILE]

A candidate is ``<dt in ms>x<iterations>``, with ``s`` for sleeping particles (asleep after 10 ms below
1 mm/s in the tool's frame) or ``s<speed>`` for another sleep speed (mm/s).
Prints a Markdown table of medians over the repeats (CPU seconds of one core).
"""

from __future__ import annotations

import argparse
import statistics

from sim_speed import episode

from powder_codesign import ToolDesign
from powder_codesign.sim import PowderSim, load_library
from powder_codesign.sim.config import SimConfig, fidelity_config
from powder_codesign.sim.loading import brim_full_particles, overlap_stats, settled_bed
from powder_codesign.sim.rollout import default_particles

SLEEP_SPEED = 1.0  # mm/s, a candidate's sleeping unless it names another (the kernels' default is off)


def candidate(text: str, base: SimConfig) -> SimConfig:
    """The low-fidelity settings a candidate names (``1x4s``: 1 ms, 4 iterations, sleeping below 1 mm/s;
    ``0.5x2s3``: 0.5 ms, 2 iterations, sleeping below 3 mm/s)."""
    stepping, _, sleep = text.partition("s")
    dt_ms, iterations = stepping.split("x")
    speed = (float(sleep) if sleep else SLEEP_SPEED) if "s" in text else 0.0
    return base.replace(dt=float(dt_ms) / 1000.0, iterations=int(iterations), sleep_speed=speed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", default="0.5x3,0.5x2,1x3,1x4,1x6,1x4s")
    parser.add_argument("--materials", default="sand,salt,sugar,semolina")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--library", default=None, help="default: high fidelity's shipped library")
    args = parser.parse_args()
    library = load_library(args.library, "high")
    base = fidelity_config("low")
    design = ToolDesign()
    print(f"library calibrated at {library.settings.stepping}; one core, medians of {args.repeats}\n")
    print("| stepping | powder | bed mean / max overlap | episode s (CPU) | substeps | dispensed mg |")
    print("|---|---|---|---|---|---|")
    for text in args.candidates.split(","):
        config = candidate(text, base)
        cpu = []
        for material in args.materials.split(","):
            params = library[material].parameter_sets[0]
            full = settled_bed(design, params, brim_full_particles(design, config), config, use_cache=False)
            mean, worst = overlap_stats(full, config.radius_mm)
            bed = settled_bed(design, params, default_particles(design, config), config, use_cache=False)
            sim = PowderSim(design, config, seed=0)
            episode(sim, bed, params)  # warm-up: numba compiles or loads its cache
            runs = [episode(sim, bed, params) for _ in range(args.repeats)]
            med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
            cpu.append(med["cpu"])
            print(f"| {text} | {material} | {100 * mean:.2f} % / {100 * worst:.1f} % | {med['cpu']:.2f} | "
                  f"{med['substeps']:.0f} | {runs[0]['dispensed']:.1f} |", flush=True)
        print(f"| {text} | median | | {statistics.median(cpu):.2f} | | |", flush=True)


if __name__ == "__main__":
    main()
