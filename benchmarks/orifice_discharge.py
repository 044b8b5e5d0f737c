"""Silo discharge through a flat-bottomed orifice (SPEC §2.2, issue 29): Beverloo's law and clogging.

    python benchmarks/orifice_discharge.py [--materials salt,sand] [--ratios 3,4,5,6,7] [--fidelity low]
        [--figure docs/images/orifice-discharge.png]

For each powder (parameter set 0) and orifice D = ratio × d, the fraction of the load that left in 0.6 s,
whether it still flowed at the end, the steady rate W (mg/s), and the fit of C and k over the flowing
orifices of ≥ 5 grains; the figure draws W^(2/5) against D with the fitted line.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from powder_codesign.sim import fidelity_config, load_library
from powder_codesign.sim.discharge import discharge, fit_beverloo


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--materials", default="salt,sand")
    parser.add_argument("--ratios", default="3,4,5,6,7", help="orifice diameters in grain diameters")
    parser.add_argument("--fidelity", default="low")
    parser.add_argument("--figure", type=Path, default=None)
    args = parser.parse_args(argv)
    config = fidelity_config(args.fidelity)
    d = 2 * config.radius_mm
    print("| powder | D/d | D (mm) | discharged in 0.6 s | flowing at the end | W (mg/s) | wall s |")
    print("|---|---|---|---|---|---|---|")
    fits = {}
    for material in args.materials.split(","):
        runs = []
        for ratio in (float(r) for r in args.ratios.split(",")):
            run = discharge(load_library(fidelity=args.fidelity)[material].parameter_sets[0], config, ratio * d)
            runs.append(run)
            print(f"| {material} | {ratio:g} | {run.orifice_mm:.2f} | {100 * run.discharged_fraction:.0f} % | "
                  f"{'yes' if run.flowing_at_end() else 'no (clogged)'} | {run.rate_mg_s():.0f} | {run.wall_s:.0f} |",
                  flush=True)
        fits[material] = (runs, fit_beverloo([r for r in runs if r.ratio >= 5]))
    print()
    print("| powder | bulk density (mg/mm³) | C | k | r² |")
    print("|---|---|---|---|---|")
    for material, (runs, fit) in fits.items():
        print(f"| {material} | {runs[0].bulk_density_mg_mm3:.2f} | {fit.C:.2f} | {fit.k:.2f} | {fit.r2:.3f} |")
    if args.figure:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import numpy as np

        fig, ax = plt.subplots(figsize=(5, 3.6))
        for material, (runs, fit) in fits.items():
            D = np.array([r.orifice_mm for r in runs])
            y = np.array([r.rate_mg_s() for r in runs]) ** 0.4
            line = ax.plot(D / d, y, "o", label=f"{material}: C {fit.C:.2f}, k {fit.k:.2f}")[0]
            grid = np.linspace(fit.k * d, D.max(), 20)
            scale = (fit.C * runs[0].bulk_density_mg_mm3 * 9810.0**0.5) ** 0.4
            ax.plot(grid / d, scale * (grid - fit.k * d), "-", color=line.get_color())
        ax.set_xlabel("orifice D / grain d")
        ax.set_ylabel("W$^{2/5}$ (mg/s)$^{2/5}$")
        ax.set_title("Silo discharge (0: clogged, or under 30 % left in 0.6 s)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        args.figure.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.figure, dpi=120)
        print(f"\nfigure: {args.figure}")


if __name__ == "__main__":
    main()
