"""Where a substep's time goes: each stage of the solver timed alone on a snapshot of a real episode.

    .venv/bin/python benchmarks/substep_profile.py [--material sand] [--step 3] [--phase shake] [--repeats 5]

The tool is loaded at the default load, stepped through *step* maximal steps (incline 3°, shake 3 mm) and
into the *phase* of the next, and then each stage runs 300 times on a copy of that state (the medians of
*repeats* rounds of timing are printed, in µs per call). "ns per pair" divides a contact pass by the
pairs it goes over (each pair once): the listed pairs for the rebuild and the near-pair selection, the near
ones for the passes and the slip memory; the issue's scratch ceiling is quoted per entry of a full list (each
pair twice), so that column is given too.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from numba import njit

from powder_codesign import ToolDesign
from powder_codesign.sim import PowderSim, fidelity_config, load_library
from powder_codesign.sim import kernels as K
from powder_codesign.sim.loading import settle_settings, settled_bed
from powder_codesign.sim.pairs import carry_slip, rebuild_pairs
from powder_codesign.sim.rollout import DEFAULT_ACTIONS, default_particles

CALLS = 300


@njit
def _predict(reps, p, sc, f, solver, mat, body, tool):
    for _ in range(reps):
        K.predict(p, sc, f, solver, mat, body, tool)


@njit
def _drift(reps, p, sc, pairs):
    total = 0.0
    for _ in range(reps):
        total += K.drift(p, sc, pairs)
    return total


@njit
def _rebuild(reps, p, sc, pairs, cutoff):
    for _ in range(reps):
        rebuild_pairs(sc.pred, p.state, cutoff, pairs)
        carry_slip(pairs)


@njit
def _select(reps, p, sc, pairs, solver, mat):
    for _ in range(reps):
        K.select_near(p, sc, pairs, solver, mat, False)


@njit
def _contacts(reps, p, sc, pairs, solver, mat):
    for _ in range(reps):
        K.solve_contacts(p, sc, pairs, solver, mat, False)


@njit
def _walls(reps, p, sc, solver, mat):
    for _ in range(reps):
        K.solve_walls(p, sc, solver, mat)


@njit
def _slip(reps, p, sc, pairs, solver, mat):
    for _ in range(reps):
        K.remember_static_slip(p, sc, pairs, solver, mat)


def _copy(t):
    return type(t)(*(x.copy() if isinstance(x, np.ndarray) else x for x in t))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--material", default="sand")
    parser.add_argument("--design", default="standard")
    parser.add_argument("--fidelity", default="low")
    parser.add_argument("--step", type=int, default=3, help="maximal steps to run before the snapshot")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--phase", choices=("incline", "shake", "hold"), default="shake",
                        help="where in the next step the snapshot is taken")
    args = parser.parse_args()
    design = ToolDesign.preset(args.design)
    config = fidelity_config(args.fidelity)
    params = load_library(fidelity=args.fidelity)[args.material].parameter_sets[0]
    sim = PowderSim(design, config, seed=0)
    sim.load(settled_bed(design, params, default_particles(design, config), settle_settings(config)), params)
    for incline, shake in DEFAULT_ACTIONS[:args.step]:
        sim.step(incline, shake)
    sched, settle_from = sim.step_schedule(*DEFAULT_ACTIONS[0])
    shake_rows = np.flatnonzero(sched[:, K.SHIFT_V] != 0.0)
    at = {"incline": 0, "shake": int(shake_rows[len(shake_rows) // 2]), "hold": settle_from}[args.phase]
    sim.particles.counters[K.REST] = 0
    sim.advance(sched, 0, at, settle_from)  # the snapshot: the next step run up to this row
    f = K.frame_at(sched, at, sim.solver.gravity)
    cutoff = 2 * sim.solver.radius + sim.material.cohesion_range + sim.solver.skin
    p, sc, pairs = _copy(sim.particles), _copy(sim.scratch), _copy(sim.pairs)
    K.predict(p, sc, f, sim.solver, sim.material, sim.body, sim.tool)
    rebuild_pairs(sc.pred, p.state, cutoff, pairs)
    K.select_near(p, sc, pairs, sim.solver, sim.material, True)
    K.solve_contacts(p, sc, pairs, sim.solver, sim.material, True)  # the first pass: the contacts' impulses
    n_in = int(np.sum(p.state == K.IN_SCENE))
    n_pairs, n_near = int(pairs.start[-1]), int(sc.near_start[-1])
    stages = {
        "predict (+ SDF)": lambda r: _predict(r, _copy(p), _copy(sc), f, sim.solver, sim.material, sim.body, sim.tool),
        "drift test": lambda r: _drift(r, p, sc, pairs),
        "rebuild (+ slip carry)": lambda r: _rebuild(r, p, sc, _copy(pairs), cutoff),
        "near-pair selection": lambda r: _select(r, p, _copy(sc), pairs, sim.solver, sim.material),
        "contact pass": lambda r: _contacts(r, p, _copy(sc), pairs, sim.solver, sim.material),
        "wall pass": lambda r: _walls(r, p, _copy(sc), sim.solver, sim.material),
        "slip memory": lambda r: _slip(r, p, sc, _copy(pairs), sim.solver, sim.material),
    }
    asleep = int(np.sum(p.asleep & (p.state == K.IN_SCENE)))
    print(f"{design.key}, {args.material}, {args.fidelity} fidelity, {args.phase} of step {args.step + 1}: {n_in} "
          f"particles in the tool ({asleep} asleep), {n_pairs} pairs ({n_pairs / max(n_in, 1):.1f} per particle), "
          f"{n_near} near; "
          f"median of {args.repeats} × "
          f"{CALLS} calls\n")
    print("| stage | µs per call | ns per particle | ns per pair | ns per full-list entry |")
    print("|---|---|---|---|---|")
    for name, run in stages.items():
        run(1)  # compile
        times = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            run(CALLS)
            times.append((time.perf_counter() - start) / CALLS)
        t = statistics.median(times)
        over = n_pairs if "rebuild" in name or "selection" in name else n_near
        per_pair = f"{1e9 * t / over:.1f}" if "pass" in name or "slip" in name or "rebuild" in name \
            or "selection" in name else ""
        per_entry = f"{1e9 * t / (2 * over):.1f}" if per_pair else ""
        print(f"| {name} | {1e6 * t:.1f} | {1e9 * t / n_in:.1f} | {per_pair} | {per_entry} |", flush=True)


if __name__ == "__main__":
    main()
