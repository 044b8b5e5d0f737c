"""The design effects the bench showed (issue 29), measured under each load model.

For each load model, bowl size, spike ring and powder, the mass that 10 maximal feasible steps (5°, 3 mm)
release from a load of *fill* (default 90 %) of the model's full load, on several parameter sets (beds), with
the dose after every step:

    python scripts/design_effects.py --out results/design-effects [--models capacity,bowl]
        [--sizes 0.7,1.1,1.5] [--sets 0,1,2] [--fill 0.9] [--fidelity low]
        [--wall-friction 0.36] [--shake-mm 0] [--shake-time 0.1] [--library FILE] [--iterations 6]

``--wall-friction`` (static, against the tool; dynamic 0.8 × static), ``--shake-mm`` (the retraction of every step;
default 3), ``--shake-time`` (the retraction's and the return's duration each, a bench parameter: default
``MotionConfig``'s 0.05 s; the peak acceleration goes as 1/time²), ``--library`` (powders calibrated at other solver
settings, which the rollouts then use, e.g. without shock propagation) and ``--iterations`` (the solver's Jacobi
iterations per substep, for the settled bed and the rollout alike: a converged deep bed) are the mechanism variants:
each row records its variant, and the table compares like with like.

Results are appended to ``rows.jsonl`` after every rollout (one line per write, so runs of different
variants may share a folder; a rerun skips rows already there) and summed up in ``table.md``: per model,
size and powder, the full ring's release against the open bowl's (mean over sets), and the largest
per-step increment. Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from powder_codesign import ToolDesign
from powder_codesign.sim import PowderSim, load_library
from powder_codesign.sim.config import SimConfig
from powder_codesign.sim.library import MaterialLibrary
from powder_codesign.sim.loading import LOAD_MODELS, load_particles, overlap_stats, scoop, settle_settings
from powder_codesign.sim.materials import DYNAMIC_RATIO
from powder_codesign.sim.motion import MotionConfig
from powder_codesign.sim.rollout import DEFAULT_ACTIONS
from powder_codesign.utils.io import atomic_write_text

DEFAULT_FILL = 0.9
POWDERS = ("sand", "salt", "sugar", "semolina")
RINGS = ("full", "none")
MAX_SHAKE_MM = DEFAULT_ACTIONS[0][1]
#: The stepping of the rows written before each row recorded its own (both fidelities stepped so then).
OLD_STEPPING = "0.5 ms × 3 iterations"


def variant_name(wall_friction: float | None, shake_mm: float, library: Path | None = None,
                 iterations: int | None = None, shake_time: float | None = None) -> str:
    """The row's mechanism variant: ``default``, or what differs from it (``wall 0.36``, ``shake 0``,
    ``shake time 0.1 s``, the library file's name, ``6 iterations``)."""
    parts = ([f"wall {wall_friction:g}"] if wall_friction is not None else []) + (
        [f"shake {shake_mm:g}"] if shake_mm != MAX_SHAKE_MM else []) + (
        [f"shake time {shake_time:g} s"] if shake_time is not None else []) + ([library.stem] if library else []) + (
        [f"{iterations} iterations"] if iterations is not None else [])
    return ", ".join(parts) or "default"


def rollout_config(library: MaterialLibrary, fidelity: str, iterations: int | None) -> SimConfig:
    """*fidelity*'s settings at *library*'s stepping, with *iterations* Jacobi iterations if given."""
    config = library.solver_config(fidelity)
    return config if iterations is None else config.replace(iterations=iterations)


def run_one(design: ToolDesign, material: str, parameter_set: int, model: str, fidelity: str,
            fill: float = DEFAULT_FILL, wall_friction: float | None = None, shake_mm: float = MAX_SHAKE_MM,
            library: MaterialLibrary | None = None, iterations: int | None = None,
            shake_time: float | None = None) -> dict:
    """10 steps of 5° and *shake_mm* (out and back in *shake_time* each, default ``MotionConfig``'s) from a load of
    *fill* of *model*'s (with the parameter set's wall friction replaced by *wall_friction* if given), *library*'s
    powder at its solver settings (default: the shipped library; with *iterations*, that many Jacobi iterations per
    substep for the bed and the rollout): the dose after each step, what left the tool and the settled bed's mean
    and max overlap (fractions of d)."""
    library = library or load_library(fidelity=fidelity)
    params = library[material].parameter_sets[parameter_set]
    if wall_friction is not None:
        params = replace(params, wall_friction_static=wall_friction,
                         wall_friction_dynamic=DYNAMIC_RATIO * wall_friction)
    config = rollout_config(library, fidelity, iterations)
    full = load_particles(design, model)
    n = max(1, round(fill * full))
    timing = MotionConfig() if shake_time is None else MotionConfig(retract_time=shake_time, return_time=shake_time)
    sim = PowderSim(design, config, timing, seed=0)
    bed = scoop(design, params, n, settle_settings(config))[:n]
    overlap = overlap_stats(bed, config.radius_mm)
    sim.load(bed, params)
    start = time.perf_counter()
    doses = []
    for incline, _ in DEFAULT_ACTIONS:
        result = sim.step(incline, shake_mm)
        doses.append(result.dispensed_mg)
    return {"stepping": config.stepping, "load_mg": n * config.particle_mass_mg, "doses_mg": doses,
            "released_mg": result.dispensed_mg + result.spilled_mg, "wall_s": time.perf_counter() - start,
            "bed_overlap": [round(x, 5) for x in overlap]}


def table(rows: list[dict]) -> str:
    """Per variant, fidelity, model, size and powder: full ring against no spikes (mean over the sets
    measured for both)."""
    by = {}
    for r in rows:
        key = (r.get("variant", "default"), f"{r['fidelity']} ({r.get('stepping', OLD_STEPPING)})", r["model"],
               r.get("fill", DEFAULT_FILL), r["size"], r["material"])
        by.setdefault((*key, r["ring"]), []).append(r)
    lines = ["| variant | fidelity | load model | fill | size | powder | load full / none (mg) | released full / none "
             "(mg, mean ± sd over sets) | full < none in | largest step full / none (mg) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for (*key, ring), full in sorted(by.items()):
        variant, fidelity, model, fill, size, material = key
        if ring != "full" or (*key, "none") not in by:
            continue
        none = {r["parameter_set"]: r for r in by[(*key, "none")]}
        pairs = [(f, none[f["parameter_set"]]) for f in full if f["parameter_set"] in none]
        if not pairs:
            continue
        rf = np.array([p[0]["released_mg"] for p in pairs])
        rn = np.array([p[1]["released_mg"] for p in pairs])
        step = [max(np.diff([0.0, *p[k]["doses_mg"]])) for k in (0, 1) for p in pairs]
        half = len(pairs)
        loads = f"{pairs[0][0]['load_mg']:.1f} / {pairs[0][1]['load_mg']:.1f}"
        lines.append(f"| {variant} | {fidelity} | {model} | {fill:g} | {size} | {material} | {loads} "
                     f"| {rf.mean():.1f} ± {rf.std():.1f} / {rn.mean():.1f} ± {rn.std():.1f} | "
                     f"{int(np.sum(rf < rn))} of {half} | {np.mean(step[:half]):.1f} / {np.mean(step[half:]):.1f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/design-effects"))
    parser.add_argument("--models", default=",".join(LOAD_MODELS))
    parser.add_argument("--sizes", default="0.7,1.1,1.5", help="depth = width scales of the bowls compared")
    parser.add_argument("--sets", default="0,1,2", help="parameter sets (beds) per powder")
    parser.add_argument("--materials", default=",".join(POWDERS))
    parser.add_argument("--fill", type=float, default=DEFAULT_FILL, help="the load as a fraction of the model's")
    parser.add_argument("--fidelity", default="low")
    parser.add_argument("--wall-friction", type=float, default=None,
                        help="static friction against the tool for every set (default: each set's own)")
    parser.add_argument("--shake-mm", type=float, default=MAX_SHAKE_MM, help="the shake of every step (mm)")
    parser.add_argument("--shake-time", type=float, default=None,
                        help="the shake's retraction and return time, each (s; default MotionConfig's 0.05)")
    parser.add_argument("--library", type=Path, default=None,
                        help="a material library file (its powders at its solver settings; default: the shipped)")
    parser.add_argument("--iterations", type=int, default=None,
                        help="Jacobi iterations per substep for the beds and rollouts (default: the library's)")
    args = parser.parse_args(argv)
    variant = variant_name(args.wall_friction, args.shake_mm, args.library, args.iterations, args.shake_time)
    # the fidelity's library (the shipped one with the user's) unless a file is given
    library = load_library(args.library, args.fidelity)
    stepping = rollout_config(library, args.fidelity, args.iterations).stepping
    path = args.out / "rows.jsonl"
    args.out.mkdir(parents=True, exist_ok=True)
    rows = [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
    done = {(r.get("variant", "default"), r["model"], r.get("fill", DEFAULT_FILL), r["size"], r["ring"],
             r["material"], r["parameter_set"], r["fidelity"], r.get("stepping", OLD_STEPPING)) for r in rows}
    for size in args.sizes.split(","):
        for model in args.models.split(","):
            for material in args.materials.split(","):
                for k in (int(s) for s in args.sets.split(",")):
                    for ring in RINGS:
                        key = (variant, model, args.fill, size, ring, material, k, args.fidelity, stepping)
                        if key in done:
                            continue
                        design = ToolDesign.preset(f"grid-d{size}-w{size}-{ring}")
                        row = {"variant": variant, "model": model, "fill": args.fill, "size": size, "ring": ring,
                               "material": material, "parameter_set": k, "fidelity": args.fidelity,
                               **run_one(design, material, k, model, args.fidelity, args.fill,
                                           args.wall_friction, args.shake_mm, library, args.iterations,
                                           args.shake_time)}
                        rows.append(row)
                        with path.open("a") as f:
                            f.write(json.dumps(row) + "\n")
                        print(f"{variant} {model:8s} {args.fill:g} {size} {ring:4s} {material:8s} set {k}: "
                              f"load {row['load_mg']:6.1f} mg, "
                              f"released {row['released_mg']:5.1f} mg ({row['wall_s']:.0f} s)", file=sys.stderr)
    rows = [json.loads(line) for line in path.read_text().splitlines()]  # with rows other runs appended meanwhile
    atomic_write_text(args.out / "table.md", table(rows))
    print(table(rows))


if __name__ == "__main__":
    main()
