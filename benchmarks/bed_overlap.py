"""The bed check per parameter set: mean and largest overlap of the standard tool's brim-full settled bed
(fractions of the grain diameter; the check asks < 2 % and < 10 % in high fidelity, < 3 % and < 20 % in
low), at a fidelity's library's solver settings or with another iteration count.

    python benchmarks/bed_overlap.py [--fidelity low|high] [--library FILE] [--materials sand,semolina] \
        [--iterations 4]

Prints a Markdown table, one row per powder and parameter set.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from powder_codesign.sim import load_library
from powder_codesign.sim.calibrate import bed_overlap


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--library", type=Path, default=None, help="default: the shipped library")
    parser.add_argument("--materials", default=None, help="default: every powder of the library")
    parser.add_argument("--iterations", type=int, default=None, help="default: the library's")
    parser.add_argument("--fidelity", default="low", help="whose library and bed check")
    args = parser.parse_args(argv)
    library = load_library(args.library, args.fidelity)
    config = library.solver_config(args.fidelity)
    if args.iterations is not None:
        config = config.replace(iterations=args.iterations)
    names = args.materials.split(",") if args.materials else list(library)
    print(f"{args.fidelity} fidelity: {config.stepping}, shock {config.shock:g}")
    print("| powder | set | friction | cohesion | mean overlap | max overlap | check |")
    print("|---|---|---|---|---|---|---|")
    for name in names:
        for k, params in enumerate(library[name].parameter_sets):
            mean, worst = bed_overlap(params, config)
            ok = config.bed_passes(mean, worst)
            print(f"| {name} | {k} | {params.friction_static:.3f} | {params.cohesion:.3f} | {100 * mean:.2f} % | "
                  f"{100 * worst:.1f} % | {'passes' if ok else 'fails'} |", flush=True)


if __name__ == "__main__":
    main()
