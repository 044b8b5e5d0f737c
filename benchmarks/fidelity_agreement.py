"""Low fidelity judged by what it is for, predicting high fidelity (SPEC §2.2, issue 28 item 2):

- doses: under the same actions (ten maximal steps, 5° and 3 mm, from a 90 % load, parameter set 0), low
  fidelity's dose within 15 % or 1.5 mg of high fidelity's in ≥ 90 % of the twin table's rows (the standard
  tool and Config 1–9, the four in-distribution powders);
- ranks: the scripted baseline's L (mean final error over the in-distribution powders) over the 27 grid
  designs, Spearman ρ ≥ 0.85 between the fidelities.

    .venv/bin/python benchmarks/fidelity_agreement.py --out results/fidelity-agreement [--parts doses,ranks] \\
        [--episodes 1] [--workers 2]

Each fidelity runs its own stepping and its own library. Rows are appended to ``rows.jsonl`` as they finish
(a rerun skips rows already there, so a killed run resumes); the summary is printed and written to
``summary.md``. Progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from powder_codesign import ToolDesign
from powder_codesign.morphology.presets import preset_names
from powder_codesign.sim import fidelity_config, load_library
from powder_codesign.sim.loading import DEFAULT_FILL, scooped_sim
from powder_codesign.sim.rollout import DEFAULT_ACTIONS
from powder_codesign.train.baseline import ScriptedController
from powder_codesign.train.evaluate import evaluate
from powder_codesign.utils.io import atomic_write_text

TWIN_DESIGNS = ("standard", *(f"config-{i}" for i in range(1, 10)))
GRID_DESIGNS = tuple(name for name in preset_names() if name.startswith("grid-"))  # the 27
POWDERS = ("sand", "salt", "sugar", "semolina")
FIDELITIES = ("low", "high")
FILL = sum(DEFAULT_FILL) / 2
REL_TOL, ABS_TOL_MG, DOSE_SHARE, RANK_RHO = 0.15, 1.5, 0.90, 0.85


def dose(design: str, material: str, fidelity: str) -> dict:
    """Ten maximal steps from a 90 % load: the dose in the vial (mg) and the CPU seconds."""
    tool = ToolDesign.preset(design)
    params = load_library(fidelity=fidelity)[material].parameter_sets[0]
    sim = scooped_sim(tool, params, fidelity_config(fidelity), FILL)
    start = time.process_time()
    for incline, shake in DEFAULT_ACTIONS:
        result = sim.step(incline, shake)
    return {"part": "doses", "design": design, "material": material, "fidelity": fidelity,
            "in_vial_mg": result.dispensed_mg, "cpu_s": time.process_time() - start}


def baseline(design: str, fidelity: str, episodes: int) -> dict:
    """The scripted baseline's L on *design* (E = *episodes* per in-distribution powder)."""
    start = time.process_time()
    result = evaluate(ScriptedController(), design, fidelity, materials=POWDERS, episodes_per_material=episodes,
                      seed=0)
    return {"part": "ranks", "design": design, "fidelity": fidelity, "episodes": episodes, "L_mg": result.score,
            "errors_mg": result.errors, "cpu_s": time.process_time() - start}


def summary(rows: list[dict]) -> str:
    lines = []
    doses = {(r["design"], r["material"], r["fidelity"]): r["in_vial_mg"] for r in rows if r["part"] == "doses"}
    pairs = sorted((d, m, lo, doses[(d, m, "high")], abs(lo - doses[(d, m, "high")])
                    <= max(REL_TOL * doses[(d, m, "high")], ABS_TOL_MG))
                   for (d, m, f), lo in doses.items() if f == "low" and (d, m, "high") in doses)
    if pairs:
        within = [p[-1] for p in pairs]
        lines += [f"doses: low within 15 % or 1.5 mg of high in {sum(within)} of {len(pairs)} rows "
                  f"({100 * np.mean(within):.0f} %; asked ≥ {100 * DOSE_SHARE:.0f} %)", "",
                  "| design | powder | low (mg) | high (mg) | within |", "|---|---|---|---|---|"]
        lines += [f"| {d} | {m} | {lo:.1f} | {hi:.1f} | {'yes' if ok else 'NO'} |" for d, m, lo, hi, ok in pairs]
        lines.append("")
    scores = {(r["design"], r["fidelity"]): r["L_mg"] for r in rows if r["part"] == "ranks"}
    both = sorted(d for d, f in scores if f == "low" and (d, "high") in scores)
    if len(both) >= 3:
        low, high = [scores[(d, "low")] for d in both], [scores[(d, "high")] for d in both]
        rho, p = spearmanr(low, high)
        lines += [f"ranks: Spearman ρ of the scripted baseline's L between the fidelities over {len(both)} designs: "
                  f"{rho:+.2f} (p {p:.2g}; asked ≥ {RANK_RHO})", "",
                  "| design | L low (mg) | L high (mg) |", "|---|---|---|"]
        lines += [f"| {d} | {scores[(d, 'low')]:.2f} | {scores[(d, 'high')]:.2f} |" for d in both]
    cpu = {f: [r["cpu_s"] for r in rows if r["part"] == "doses" and r["fidelity"] == f] for f in FIDELITIES}
    if all(cpu.values()):
        lines += ["", "CPU s per ten-maximal-step episode, median over the rows: "
                  + ", ".join(f"{f} {np.median(v):.2f}" for f, v in cpu.items())]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/fidelity-agreement"))
    parser.add_argument("--parts", default="doses,ranks")
    parser.add_argument("--episodes", type=int, default=1, help="baseline episodes per powder, design and fidelity")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "rows.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
    done = {(r["part"], r["design"], r.get("material"), r["fidelity"]) for r in rows}
    jobs = []
    parts = args.parts.split(",")
    if "doses" in parts:
        jobs += [(dose, (d, m, f)) for d in TWIN_DESIGNS for m in POWDERS for f in FIDELITIES
                 if ("doses", d, m, f) not in done]
    if "ranks" in parts:
        jobs += [(baseline, (name, f, args.episodes)) for name in GRID_DESIGNS for f in FIDELITIES
                 if ("ranks", name, None, f) not in done]
    print(f"{len(jobs)} rows to run, {args.workers} at a time", file=sys.stderr, flush=True)
    with ProcessPoolExecutor(args.workers) as pool:
        futures = [pool.submit(fn, *a) for fn, a in jobs]
        for i, future in enumerate(as_completed(futures), 1):
            row = future.result()
            rows.append(row)
            with path.open("a") as f:
                f.write(json.dumps(row) + "\n")
            value = row.get("in_vial_mg", row.get("L_mg"))
            print(f"[{i}/{len(jobs)}] {row['part']} {row['design']} {row.get('material', '')} {row['fidelity']}: "
                  f"{value:.2f} mg ({row['cpu_s']:.0f} s)", file=sys.stderr, flush=True)
    text = summary(rows)
    atomic_write_text(args.out / "summary.md", text)
    print(text)


if __name__ == "__main__":
    main()
