"""Calibration of the particle parameters to a target angle of repose (SPEC §2.1).

Bayesian optimisation: a Gaussian process (scikit-learn, Matérn 5/2 with a white-noise term, since the
AoR test scatters by about a degree between seeds) models the simulated AoR over the unit cube of the
parameter space; the next point maximises the expected improvement of |AoR − target| under the GP's
marginal (by quadrature over fixed normal draws). The GP models the AoR itself, not the error, so every
test ever run is useful for every target: `build_library` shares one history across materials.

K parameter sets are kept per material: the K best distinct evaluated points within ±1° of the target
(else the closest), ranked by the GP's posterior mean there (a single test scatters by 1–2° between
seeds), each re-measured with a fresh seed; that re-measured AoR is what the library reports.

Parameters searched (friction_dynamic and wall_friction_dynamic are tied to their static values):

=====================  ============  =====
parameter              bounds        scale
=====================  ============  =====
friction_static        0.02 – 2.0    log
cohesion               0 – 1         lin
wall_friction_static   0.1 – 1.5     lin
=====================  ============  =====

Run ``python -m powder_codesign.sim.calibrate`` to regenerate the shipped library.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import qmc
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

from powder_codesign.sim.aor import measure_aor
from powder_codesign.sim.config import SimConfig, fidelity_config
from powder_codesign.sim.materials import LIBRARY_FILE, Material, ParticleParams
from powder_codesign.utils.io import atomic_write_json

LIBRARY_VERSION = 1
DYNAMIC_RATIO = 0.8  # friction_dynamic = 0.8 · friction_static (and the same for the wall)
TOLERANCE_DEG = 1.0
DISTINCT = 0.05  # two points closer than this in the unit cube are the same point

# (name, low, high, log scale)
SPACE: tuple[tuple[str, float, float, bool], ...] = (
    ("friction_static", 0.02, 2.0, True),
    ("cohesion", 0.0, 1.0, False),
    ("wall_friction_static", 0.1, 1.5, False),
)

IN_DISTRIBUTION = (28.0, 41.0)
AOR_NOTE = ("assumed: the paper names sand, salt, sugar and semolina for its flowability points 28°, 32°, 36°, "
            "41° without assigning them; they are assigned in that order (SPEC §2.1)")
SHIPPED: dict[str, float] = {
    "sand": 28.0,
    "salt": 32.0,
    "sugar": 36.0,
    "semolina": 41.0,
    "sodium_bicarbonate": 43.0,
    "pectin": 46.0,
    "flour": 51.0,
}


def default_library_path() -> Path:
    """``src/powder_codesign/data/materials.json`` (the library shipped with the package)."""
    return Path(__file__).resolve().parent.parent / "data" / LIBRARY_FILE


def params_from_unit(u: np.ndarray) -> ParticleParams:
    """Particle parameters at the point *u* of the unit cube of :data:`SPACE`."""
    values = {}
    for x, (name, lo, hi, log) in zip(np.clip(u, 0.0, 1.0), SPACE):
        values[name] = float(math.exp(math.log(lo) + x * (math.log(hi) - math.log(lo))) if log else lo + x * (hi - lo))
    return ParticleParams(friction_static=values["friction_static"],
                          friction_dynamic=DYNAMIC_RATIO * values["friction_static"], cohesion=values["cohesion"],
                          wall_friction_static=values["wall_friction_static"],
                          wall_friction_dynamic=DYNAMIC_RATIO * values["wall_friction_static"])


@dataclass(frozen=True)
class Evaluation:
    """One AoR test: the point in the unit cube, its parameters, the seed and the measured angle."""

    u: tuple[float, ...]
    params: ParticleParams
    seed: int
    aor_deg: float


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _evaluate(u: np.ndarray, seed: int, config: SimConfig) -> Evaluation:
    params = params_from_unit(u)
    return Evaluation(tuple(float(x) for x in u), params, seed, measure_aor(params, config, seed=seed).angle_deg)


def _expected_improvement(gp: GaussianProcessRegressor, candidates: np.ndarray, target: float, best: float,
                          draws: np.ndarray) -> np.ndarray:
    """E[max(0, best − |f − target|)] with f the GP's marginal at each candidate."""
    mean, std = gp.predict(candidates, return_std=True)
    f = mean[:, None] + std[:, None] * draws[None, :]
    return np.maximum(best - np.abs(f - target), 0.0).mean(axis=1)


def _fit_gp(history: list[Evaluation], seed: int) -> GaussianProcessRegressor:
    x = np.array([e.u for e in history])
    y = np.array([e.aor_deg for e in history])
    kernel = ConstantKernel(1.0, (1e-2, 1e2)) * Matern([0.3] * len(SPACE), (0.03, 3.0), nu=2.5) + \
        WhiteKernel(0.02, (1e-4, 0.5))
    gp = GaussianProcessRegressor(kernel, normalize_y=True, n_restarts_optimizer=2, random_state=seed)
    return gp.fit(x, y)


def select_sets(history: list[Evaluation], target: float, k: int,
                gp: GaussianProcessRegressor | None = None) -> list[Evaluation]:
    """The *k* best distinct evaluations within ±1° of *target*, filled up with the closest others; ranked by
    the GP's posterior mean at each point if *gp* is given (it averages out the test's seed scatter), else
    by the measured angle."""
    predicted = gp.predict(np.array([e.u for e in history])) if gp is not None else [e.aor_deg for e in history]
    ranked = [e for _, e in sorted(zip(predicted, history), key=lambda pe: abs(pe[0] - target))]
    chosen: list[Evaluation] = []
    for e in ranked:
        if all(np.linalg.norm(np.subtract(e.u, c.u)) >= DISTINCT for c in chosen):
            chosen.append(e)
        if len(chosen) == k:
            break
    return chosen


def calibrate_material(name: str, aor_deg: float, k: int = 7, budget: int = 16, seed: int = 0,
                       config: SimConfig | None = None, history: list[Evaluation] | None = None,
                       n_init: int = 8, note: str = "") -> Material:
    """Calibrate *k* parameter sets of the powder *name* to the target angle of repose *aor_deg* with
    *budget* AoR tests of Bayesian optimisation (progress on stderr). *history* (appended to in place)
    holds earlier tests at the same *config* to start from."""
    if not (isinstance(k, int) and k >= 1):
        raise ValueError(f"k: {k!r} must be an integer ≥ 1")
    if not (isinstance(budget, int) and budget >= 1):
        raise ValueError(f"budget: {budget!r} must be an integer ≥ 1")
    if not 10.0 <= aor_deg <= 70.0:
        raise ValueError(f"aor_deg: {aor_deg!r} for {name!r} is outside the supported 10–70°")
    config = config or fidelity_config("low")
    history = history if history is not None else []
    rng = np.random.default_rng(seed)
    draws = rng.standard_normal(256)
    start = time.perf_counter()
    next_seed = 1000 * seed + len(history)
    init = qmc.Sobol(len(SPACE), scramble=True, seed=seed).random(max(0, n_init - len(history)))
    for i in range(budget):
        if i < len(init):
            u = init[i]
        else:
            gp = _fit_gp(history, seed)
            best = min(abs(e.aor_deg - aor_deg) for e in history)
            pool = qmc.Sobol(len(SPACE), scramble=True, seed=int(rng.integers(1 << 31))).random(1024)
            near = [np.array(e.u) for e in sorted(history, key=lambda e: abs(e.aor_deg - aor_deg))[:5]]
            local = np.concatenate([c + rng.normal(0.0, 0.06, size=(100, len(SPACE))) for c in near])
            pool = np.clip(np.concatenate([pool, local]), 0.0, 1.0)
            u = pool[int(np.argmax(_expected_improvement(gp, pool, aor_deg, best, draws)))]
        history.append(_evaluate(u, next_seed, config))
        next_seed += 1
        e = history[-1]
        _log(f"[{name} {aor_deg:.0f}°] {i + 1}/{budget}: AoR {e.aor_deg:5.1f}° at μ={e.params.friction_static:.3f} "
             f"coh={e.params.cohesion:.3f} μw={e.params.wall_friction_static:.3f} "
             f"({time.perf_counter() - start:.0f} s)")
    chosen = select_sets(history, aor_deg, k, _fit_gp(history, seed))
    remeasured = []
    for j, e in enumerate(chosen):
        remeasured.append(measure_aor(e.params, config, seed=10_000 + 1000 * seed + j).angle_deg)
        _log(f"[{name} {aor_deg:.0f}°] set {j + 1}/{len(chosen)}: {e.aor_deg:.1f}° → re-measured {remeasured[-1]:.1f}°")
    within = sum(abs(e.aor_deg - aor_deg) <= TOLERANCE_DEG for e in chosen)
    _log(f"[{name} {aor_deg:.0f}°] done in {time.perf_counter() - start:.0f} s: {within}/{len(chosen)} within ±1°, "
         f"re-measured mean {np.mean(remeasured):.1f}°")
    lo, hi = IN_DISTRIBUTION
    return Material(name=name, aor_deg=float(aor_deg), parameter_sets=tuple(e.params for e in chosen),
                    measured_aor_deg=tuple(round(float(a), 3) for a in remeasured),
                    in_distribution=lo <= aor_deg <= hi, note=note)


def _library(config: SimConfig, materials: list[Material]) -> dict[str, Any]:
    return {"version": LIBRARY_VERSION, "settings": config.to_dict(), "materials": [m.to_dict() for m in materials]}


def build_library(materials: dict[str, float] | None = None, path: str | Path | None = None, k: int = 7,
                  budget: int = 16, seed: int = 0, config: SimConfig | None = None) -> dict[str, Any]:
    """Calibrate *materials* (name → target AoR; default the shipped seven) with one shared history and
    write the library to *path* (default the package's ``data/materials.json``) atomically, after each
    material. Returns the library as written."""
    materials = dict(SHIPPED if materials is None else materials)
    config = config or fidelity_config("low")
    path = Path(path) if path is not None else default_library_path()
    history: list[Evaluation] = []
    done: list[Material] = []
    for i, (name, aor) in enumerate(materials.items()):
        note = AOR_NOTE if name in ("sand", "salt", "sugar", "semolina") else f"target AoR {aor:g}° (SPEC §2.1)"
        done.append(calibrate_material(name, aor, k=k, budget=budget, seed=seed + i, config=config,
                                       history=history, note=note))
        atomic_write_json(path, _library(config, done))
    return _library(config, done)


def add_material(name: str, aor_deg: float, path: str | Path | None = None, k: int = 7, budget: int = 24,
                 seed: int = 0) -> Material:
    """Calibrate a user's powder from its measured AoR and add it to the library at *path* (default the
    shipped one; a missing file is created), at the library's own solver settings. Replaces a material
    of the same name."""
    path = Path(path) if path is not None else default_library_path()
    if path.exists():
        import json

        data = json.loads(path.read_text())
        config = SimConfig(**data["settings"]) if data.get("settings") else fidelity_config("low")
        materials = [Material.from_dict(m) for m in data["materials"] if m["name"] != name]
    else:
        config, materials = fidelity_config("low"), []
    material = calibrate_material(name, aor_deg, k=k, budget=budget, seed=seed, config=config,
                                  note=f"user powder, measured AoR {aor_deg:g}°")
    atomic_write_json(path, _library(config, [*materials, material]))
    return material


def main(argv: list[str] | None = None) -> None:
    """``python -m powder_codesign.sim.calibrate [name=aor ...]``: (re)build the library."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("materials", nargs="*", help="name=aor_deg (default: the shipped seven)")
    parser.add_argument("--path", type=Path, default=None)
    parser.add_argument("--budget", type=int, default=16)
    parser.add_argument("--k", type=int, default=7)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    chosen = {m.split("=")[0]: float(m.split("=")[1]) for m in args.materials} if args.materials else None
    start = time.perf_counter()
    build_library(chosen, args.path, k=args.k, budget=args.budget, seed=args.seed)
    _log(f"library written in {time.perf_counter() - start:.0f} s")


if __name__ == "__main__":
    main()
