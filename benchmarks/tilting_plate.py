"""The tilting-plate test of wall friction (issue 29): where a layer of each powder starts to slide off a
flat plate, against its wall friction angles atan μ_k and atan μ_s.

    python benchmarks/tilting_plate.py [--materials sand,salt,sugar,semolina] [--sets 0,1,2] [--layers 2]
        [--stair-deg 2] [--fidelity low]

Prints one row per powder and parameter set (markdown).
"""

from __future__ import annotations

import argparse

from powder_codesign.sim import fidelity_config, load_library
from powder_codesign.sim.materials import IN_DISTRIBUTION_NAMES
from powder_codesign.sim.tilting_plate import slide_onset


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--materials", default=",".join(IN_DISTRIBUTION_NAMES))
    parser.add_argument("--sets", default="0,1,2")
    parser.add_argument("--layers", type=int, default=2)
    parser.add_argument("--stair-deg", type=float, default=2.0)
    parser.add_argument("--fidelity", default="low")
    args = parser.parse_args(argv)
    config, library = fidelity_config(args.fidelity), load_library(fidelity=args.fidelity)
    print("| powder | set | wall μ_s | atan μ_k | slides at | atan μ_s |")
    print("|---|---|---|---|---|---|")
    for material in args.materials.split(","):
        for k in (int(s) for s in args.sets.split(",")):
            onset = slide_onset(library[material].parameter_sets[k], config, layers=args.layers,
                                stair_deg=args.stair_deg)
            where = "held to 60°" if onset.angle_deg is None else f"{onset.angle_deg:g}°"
            print(f"| {material} | {k} | {onset.wall_friction_static:.2f} | {onset.dynamic_angle_deg:.1f}° | {where} | "
                  f"{onset.static_angle_deg:.1f}° |", flush=True)


if __name__ == "__main__":
    main()
