"""The twin against the paper's bench (issue 12): for the standard tool and the paper's Config 1–9, per
in-distribution powder, the dose of 10 maximal feasible steps and the scripted baseline's error in both
fidelities, beside the paper's real-world errors (Table I).

    python scripts/twin_table.py --out results/twin [--designs standard,config-1] [--episodes 1]

Results are saved after every row (``table.json``; a rerun skips rows already there), and printed as a
Markdown table (``table.md``). Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from powder_codesign import ToolDesign
from powder_codesign.analysis.bench import BenchTable
from powder_codesign.sim import fidelity_config, load_library
from powder_codesign.sim.loading import DEFAULT_FILL, scooped_sim
from powder_codesign.sim.rollout import DEFAULT_ACTIONS
from powder_codesign.train.baseline import ScriptedController
from powder_codesign.train.evaluate import evaluate
from powder_codesign.utils.io import atomic_write_json, atomic_write_text

FILL = sum(DEFAULT_FILL) / 2  # the middle of the task's default fill (SPEC §3)
DESIGNS = ("standard", *(f"config-{i}" for i in range(1, 10)))
POWDERS = ("sand", "salt", "sugar", "semolina")


def max_steps(design: ToolDesign, material: str, fidelity: str) -> dict[str, float]:
    """10 maximal steps (:data:`~powder_codesign.sim.rollout.DEFAULT_ACTIONS`: 5°, 3 mm) from a 90 % fill,
    parameter set 0."""
    params = load_library(fidelity=fidelity)[material].parameter_sets[0]
    sim = scooped_sim(design, params, fidelity_config(fidelity), FILL)
    start = time.perf_counter()
    for incline, shake in DEFAULT_ACTIONS:
        result = sim.step(incline, shake)
    left = result.dispensed_mg + result.spilled_mg
    return {"actions": [list(a) for a in DEFAULT_ACTIONS], "in_vial_mg": result.dispensed_mg,
            "spilled_mg": result.spilled_mg,
            "spill_fraction": result.spilled_mg / left if left > 0 else 0.0,
            "load_mg": sim.n_initial * sim.config.particle_mass_mg,
            "episode_wall_s": time.perf_counter() - start,
            "peak_acceleration_m_s2": sim.peaks.acceleration_m_s2, "peak_jerk_m_s3": sim.peaks.jerk_m_s3,
            "peak_angular_acceleration_rad_s2": sim.peaks.angular_acceleration_rad_s2}


def markdown(rows: list[dict]) -> str:
    lines = ["| design | powder | load (mg) | 10 max steps low / high (mg in vial) | spill (high) | "
             "baseline error low / high (mg) | paper's real error (mg) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['design']} | {r['material']} | {r['high']['load_mg']:.1f} | {r['low']['in_vial_mg']:.1f} / "
                     f"{r['high']['in_vial_mg']:.1f} | {100 * r['high']['spill_fraction']:.1f} % | "
                     f"{r['baseline_low_mg']:.2f} / {r['baseline_high_mg']:.2f} | {r['paper_mg']:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/twin"))
    parser.add_argument("--designs", default=",".join(DESIGNS))
    parser.add_argument("--episodes", type=int, default=1, help="baseline episodes per powder and fidelity")
    args = parser.parse_args(argv)
    path = args.out / "table.json"
    rows = json.loads(path.read_text())["rows"] if path.exists() else []
    done = {(r["design"], r["material"]): r for r in rows}
    paper = BenchTable.shipped()
    actions = [list(a) for a in DEFAULT_ACTIONS]
    for name in args.designs.split(","):
        design = ToolDesign.preset(name)
        for material in POWDERS:
            row = done.get((name, material)) or {"design": name, "material": material}
            fresh = {f: row.get(f, {}).get("actions") != actions for f in ("low", "high")}
            missing = [f for f in ("low", "high") if f"baseline_{f}_mg" not in row]
            if not any(fresh.values()) and not missing:
                continue
            start = time.perf_counter()
            row["paper_mg"] = paper.measurement(design.key, material).error_mg
            for fidelity in ("low", "high"):
                if fresh[fidelity]:  # (re)run: a row of other actions is stale
                    row[fidelity] = max_steps(design, material, fidelity)
            for fidelity in missing:
                result = evaluate(ScriptedController(), design, fidelity, materials=[material],
                                  episodes_per_material=args.episodes, seed=0)
                row[f"baseline_{fidelity}_mg"] = float(np.mean(result.errors[material]))
            if (name, material) not in done:
                rows.append(row)
                done[(name, material)] = row
            atomic_write_json(path, {"episodes": args.episodes, "rows": rows})
            print(f"{name} {material}: {time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)
    rows.sort(key=lambda r: (DESIGNS.index(r["design"]), POWDERS.index(r["material"])))
    atomic_write_text(args.out / "table.md", markdown(rows))
    print(markdown(rows))


if __name__ == "__main__":
    main()
