"""The bed check per parameter set: mean and largest overlap of the standard tool's brim-full settled bed
(fractions of the grain diameter; the check asks < 2 % and < 10 %), at a library's solver settings or with
another iteration count.

    python benchmarks/bed_overlap.py [--library FILE] [--materials sand,semolina] [--iterations 4]

Prints a Markdown table, one row per powder and parameter set.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from powder_codesign.sim import load_library
from powder_codesign.sim.calibrate import bed_overlap
from powder_codesign.sim.loading import BED_MAX_OVERLAP, BED_MEAN_OVERLAP


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", type=Path, default=None, help="default: the shipped library")
    parser.add_argument("--materials", default=None, help="default: every powder of the library")
    parser.add_argument("--iterations", type=int, default=None, help="default: the library's")
    args = parser.parse_args(argv)
    library = load_library(args.library) if args.library else load_library()
    config = library.solver_config("low")
    if args.iterations is not None:
        config = config.replace(iterations=args.iterations)
    names = args.materials.split(",") if args.materials else list(library)
    print(f"shock {config.shock:g}, {config.iterations} iterations, dt {1000 * config.dt:g} ms")
    print("| powder | set | friction | cohesion | mean overlap | max overlap | check |")
    print("|---|---|---|---|---|---|---|")
    for name in names:
        for k, params in enumerate(library[name].parameter_sets):
            mean, worst = bed_overlap(params, config)
            ok = mean < BED_MEAN_OVERLAP and worst < BED_MAX_OVERLAP
            print(f"| {name} | {k} | {params.friction_static:.3f} | {params.cohesion:.3f} | {100 * mean:.2f} % | "
                  f"{100 * worst:.1f} % | {'passes' if ok else 'fails'} |", flush=True)


if __name__ == "__main__":
    main()
