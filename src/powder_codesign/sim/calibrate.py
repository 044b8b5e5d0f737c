"""Calibration of the particle parameters to a target angle of repose (SPEC §2.1).

Bayesian optimisation: a Gaussian process (scikit-learn, Matérn 5/2 with a white-noise term, since the
AoR test scatters by about a degree between seeds) models the simulated AoR over the unit cube of the
parameter space; the next point maximises the expected improvement of |AoR − target| under the GP's
marginal (by quadrature over fixed normal draws). The GP models the AoR itself, not the error, so every
test ever run is useful for every target: `build_library` shares one history across materials.

K parameter sets are kept per material: distinct evaluated points ranked by the GP's posterior mean (a
single test scatters by 1–2° between seeds), each re-measured with fresh seeds (the mean of six tests)
and kept only if that re-measurement is within ±2° of the target; it is what the library reports.

Parameters searched (friction_dynamic and wall_friction_dynamic are tied to their static values;
cohesion only for cohesive powders, see :func:`max_cohesion`; the wall friction is not fitted: it is the
powder's friction against the tool's material, printed PLA, :data:`WALL_FRICTION`, and stays a
coordinate of the shared history so that every test informs every powder):

=====================  ============  =====
parameter              bounds        scale
=====================  ============  =====
friction_static        0.02 – 1.0    log
cohesion               0 – 0.5       lin
wall_friction_static   0.1 – 1.0     lin
=====================  ============  =====

This module is the optimiser alone: the library and its file are :mod:`powder_codesign.sim.library`, the
command line ``powder-codesign materials calibrate|check``.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.stats import qmc
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim.aor import measure_aor
from powder_codesign.sim.config import SimConfig
from powder_codesign.sim.library import MaterialLibrary, calibration_settings
from powder_codesign.sim.loading import brim_full_particles, overlap_stats, settled_bed
from powder_codesign.sim.materials import DYNAMIC_RATIO, IN_DISTRIBUTION_NAMES, Material, ParticleParams
from powder_codesign.utils import checks
from powder_codesign.utils.log import logger, stderr_log

TOLERANCE_DEG = 1.0
ACCEPT_DEG = 2.0  # a kept set must re-measure within this of the target
OVERFLOW_AOR = 70.0  # recorded for a powder so sticky that the heap overflows the neighbour lists
DISTINCT = 0.02  # two points closer than this in the unit cube are the same point
BUDGET = 36  # AoR tests of Bayesian optimisation per material (the shipped library's)
REPEATS = 6  # a re-measurement averages this many AoR tests (one scatters by 1.3–1.8° sd between seeds)

# (name, low, high, log scale)
SPACE: tuple[tuple[str, float, float, bool], ...] = (
    ("friction_static", 0.02, 1.0, True),
    ("cohesion", 0.0, 0.5, False),
    ("wall_friction_static", 0.1, 1.0, False),
)

COHESION_AXIS = 1  # index of cohesion in SPACE
FREE_FLOWING_MAX_DEG = 40.0  # Carr's flowability classes up to "fair" (AoR ≤ 40°) flow without aid

WALL_AXIS = 2  # index of wall_friction_static in SPACE

#: Static friction of each shipped powder against printed PLA (the tool's and the AoR pedestal's material).
#: Assumed, not measured here: wall friction angles of dry granular solids against smooth polymer coupons
#: (Jenike / ASTM D6128 wall-friction tests) lie at about 15–30°, free-flowing coarse grains at the low end
#: and fine cohesive powders at the high end, and printed PLA slides on itself at 0.12–0.38; we take
#: φ_w = 20° for sand rising to 30° for flour. A user should measure theirs (a tilting coupon of the printed
#: material); docs/materials.md says how. The simulator reproduces it: a layer on a PLA plate slides once
#: a/g exceeds it (tests/sim/test_physics.py).
WALL_FRICTION: dict[str, float] = {
    "sand": 0.36,
    "salt": 0.40,
    "sugar": 0.42,
    "semolina": 0.47,
    "sodium_bicarbonate": 0.50,
    "pectin": 0.53,
    "flour": 0.58,
}
DEFAULT_WALL_FRICTION = 0.45  # a user powder's, unless given (the middle of the shipped ones)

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


def params_from_unit(u: np.ndarray) -> ParticleParams:
    """Particle parameters at the point *u* of the unit cube of :data:`SPACE`."""
    values = {}
    for x, (name, lo, hi, log) in zip(np.clip(u, 0.0, 1.0), SPACE):
        values[name] = float(math.exp(math.log(lo) + x * (math.log(hi) - math.log(lo))) if log else lo + x * (hi - lo))
    return ParticleParams(friction_static=values["friction_static"],
                          friction_dynamic=DYNAMIC_RATIO * values["friction_static"], cohesion=values["cohesion"],
                          wall_friction_static=values["wall_friction_static"],
                          wall_friction_dynamic=DYNAMIC_RATIO * values["wall_friction_static"])


def max_cohesion(aor_deg: float) -> float:
    """The largest cohesion a powder of this AoR is calibrated with: none for a free-flowing powder (Carr's
    classes "excellent" to "fair", AoR ≤ 40°, such as sand, salt and sugar), the whole range for a cohesive
    one. Friction alone spans 26–65° in the AoR test, so without this rule the calibration, with three
    parameters for one angle, gave free-flowing sand near-frictionless, sticky particles (μ 0.025, cohesion
    0.18), whose beds the cohesion compresses (2.7 % mean overlap against 1.0 % without)."""
    return 0.0 if aor_deg <= FREE_FLOWING_MAX_DEG else SPACE[COHESION_AXIS][2]


def _unit_wall(wall_friction: float) -> float:
    _, lo, hi, _ = SPACE[WALL_AXIS]
    if not lo <= wall_friction <= hi:
        raise InputError(f"wall_friction: {wall_friction!r} must be in [{lo:g}, {hi:g}]")
    return (wall_friction - lo) / (hi - lo)


def _constrained(u: np.ndarray, limit: float, wall_friction: float) -> np.ndarray:
    """Points *u* (rows in the unit cube) with the cohesion coordinate clipped to the unit value of *limit*
    and the wall coordinate at *wall_friction*."""
    u = np.array(u, dtype=float)
    u[..., COHESION_AXIS] = np.minimum(u[..., COHESION_AXIS], limit / SPACE[COHESION_AXIS][2])
    u[..., WALL_AXIS] = _unit_wall(wall_friction)
    return u


@dataclass(frozen=True)
class Evaluation:
    """One AoR test: the point in the unit cube, its parameters, the seed and the measured angle."""

    u: tuple[float, ...]
    params: ParticleParams
    seed: int
    aor_deg: float


def _log(message: str) -> None:
    """A calibration detail (every AoR test): shown with ``-v``."""
    logger.debug(message)


def _measure(params: ParticleParams, config: SimConfig, seed: int) -> float:
    # the seeds derived from a calibration's (1000 × seed + …) wrap into the seeds' range: unchanged below it
    seed %= checks.MAX_SEED + 1
    try:
        return measure_aor(params, config, seed=seed).angle_deg
    except RuntimeError:  # neighbour-list overflow: a heap compressed far too much (very sticky)
        return OVERFLOW_AOR


def _measure_mean(params: ParticleParams, config: SimConfig, seed: int, repeats: int = REPEATS) -> float:
    """The mean angle of *repeats* AoR tests with seeds seed, seed + 100, …: how a set is re-measured."""
    return float(np.mean([_measure(params, config, seed + 100 * t) for t in range(repeats)]))


def bed_overlap(params: ParticleParams, config: SimConfig) -> tuple[float, float]:
    """Mean and max overlap (fractions of the diameter) of the brim-full bed of the standard tool that
    *params* settle into at *config*: a set is kept only if it passes *config*'s bed check (SPEC §2.2)."""
    design = ToolDesign()
    bed = settled_bed(design, params, brim_full_particles(design, config), config, use_cache=False)
    return overlap_stats(bed, config.radius_mm)


def _evaluate(u: np.ndarray, seed: int, config: SimConfig) -> Evaluation:
    params = params_from_unit(u)
    return Evaluation(tuple(float(x) for x in u), params, seed, _measure(params, config, seed))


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
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # hyperparameters at their bounds are fine here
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


def spread_points(gp: GaussianProcessRegressor, target: float, k: int, limit: float, wall_friction: float,
                  seed: int = 0, tolerance: float = TOLERANCE_DEG) -> list[tuple[np.ndarray, float]]:
    """Up to *k* points (with their predicted AoR) where the GP predicts *target* within *tolerance*, spread
    out: the best first, then each the farthest from those already taken (maximin), so that the K sets
    span the parameters that give the powder its angle instead of crowding where the search sampled."""
    pool = _constrained(qmc.Sobol(len(SPACE), scramble=True, seed=seed).random(4096), limit, wall_friction)
    predicted = gp.predict(pool)
    near = np.abs(predicted - target) <= tolerance
    pool, predicted = pool[near], predicted[near]
    if len(pool) == 0:
        return []
    order = [int(np.argmin(np.abs(predicted - target)))]
    gap = np.linalg.norm(pool - pool[order[0]], axis=1)
    while len(order) < min(k, len(pool)):
        order.append(int(np.argmax(gap)))
        gap = np.minimum(gap, np.linalg.norm(pool - pool[order[-1]], axis=1))
    return [(pool[i], float(predicted[i])) for i in order]


def calibrate_material(name: str, aor_deg: float, k: int = 7, budget: int = BUDGET, seed: int = 0,
                       config: SimConfig | None = None, history: list[Evaluation] | None = None,
                       n_init: int = 8, note: str = "", wall_friction: float | None = None,
                       repeats: int = REPEATS, cohesion_limit: float | None = None) -> Material:
    """Calibrate *k* parameter sets of the powder *name* to the target angle of repose *aor_deg* with
    *budget* AoR tests of Bayesian optimisation (progress on stderr), at its friction against the tool
    *wall_friction* (default: :data:`WALL_FRICTION`'s, else :data:`DEFAULT_WALL_FRICTION`). *history*
    (appended to in place) holds earlier tests at the same *config* to start from. A candidate set is kept
    if the mean of *repeats* fresh AoR tests lands within ±2° and its bed passes *config*'s bed check.
    *cohesion_limit* caps the cohesion searched below :func:`max_cohesion`'s: a low-fidelity powder takes
    its high-fidelity namesake's largest, so that both fidelities reach the angle by the same mechanism
    (the AoR alone cannot tell friction from cohesion; high fidelity's stricter bed check chooses)."""
    checks.count(k, "k", checks.MAX_REPEATS)
    checks.count(repeats, "repeats", checks.MAX_REPEATS)
    checks.count(budget, "budget", checks.MAX_REPEATS)
    checks.seed(seed)
    if not 10.0 <= aor_deg <= 70.0:
        raise InputError(f"aor_deg: {aor_deg!r} for {name!r} is outside the supported 10–70°")
    config = config or calibration_settings()
    history = history if history is not None else []
    limit = max_cohesion(aor_deg)
    if cohesion_limit is not None:
        limit = min(limit, checks.number(cohesion_limit, "cohesion_limit", 0.0))
    wall = WALL_FRICTION.get(name, DEFAULT_WALL_FRICTION) if wall_friction is None else float(wall_friction)
    _unit_wall(wall)

    def eligible() -> list[Evaluation]:  # tests this powder may use (other powders' walls, stickier ones: not)
        return [e for e in history
                if e.params.cohesion <= limit + 1e-12 and abs(e.params.wall_friction_static - wall) < 1e-9]

    rng = np.random.default_rng(seed)
    draws = rng.standard_normal(256)
    start = time.perf_counter()
    next_seed = 1000 * seed + len(history)
    init = qmc.Sobol(len(SPACE), scramble=True, seed=seed).random(max(0, n_init - len(eligible())))
    for i in range(budget):
        # a cohesive powder searches its angle with cohesion and, every other test, by friction alone: the
        # bed check below decides between them (at the production stepping it keeps friction, measured)
        line = 0.0 if i % 2 == 1 else limit
        if i < len(init):
            u = _constrained(init[i], line, wall)
        else:
            gp = _fit_gp(history, seed)
            best = min((abs(e.aor_deg - aor_deg) for e in eligible() if e.params.cohesion <= line + 1e-12),
                       default=math.inf)
            pool = qmc.Sobol(len(SPACE), scramble=True, seed=int(rng.integers(1 << 31))).random(1024)
            near = [np.array(e.u) for e in sorted(eligible(), key=lambda e: abs(e.aor_deg - aor_deg))[:5]]
            local = np.concatenate([c + rng.normal(0.0, 0.06, size=(100, len(SPACE))) for c in near])
            pool = _constrained(np.clip(np.concatenate([pool, local]), 0.0, 1.0), line, wall)
            u = pool[int(np.argmax(_expected_improvement(gp, pool, aor_deg, best, draws)))]
        history.append(_evaluate(u, next_seed, config))
        next_seed += 1
        e = history[-1]
        _log(f"[{name} {aor_deg:.0f}°] {i + 1}/{budget}: AoR {e.aor_deg:5.1f}° at μ={e.params.friction_static:.3f} "
             f"coh={e.params.cohesion:.3f} μw={e.params.wall_friction_static:.3f} "
             f"({time.perf_counter() - start:.0f} s)")
    # candidates spread over the parameters the GP predicts within ±1° of the target (with the wall friction
    # fixed and no cohesion, that is an interval of friction); a set is kept only if a fresh-seed
    # re-measurement (mean of REPEATS tests) lands within ±2°
    gp = _fit_gp(history, seed)
    spread = spread_points(gp, aor_deg, 3 * k, limit, wall, seed)
    if limit > 0.0:  # and the same angle by friction alone, whose beds pass the bed check where cohesion's fail
        spread += spread_points(gp, aor_deg, 3 * k, 0.0, wall, seed + 1)
    candidates = [Evaluation(tuple(float(x) for x in u), params_from_unit(u), -1, float(a)) for u, a in spread]
    candidates += [e for e in select_sets(eligible(), aor_deg, 3 * k, gp)
                   if all(np.linalg.norm(np.subtract(e.u, c.u)) >= DISTINCT / 4 for c in candidates)]
    chosen, remeasured, rejected, far = [], [], [], []
    for j, e in enumerate(candidates):
        if abs(e.aor_deg - aor_deg) > 2 * ACCEPT_DEG:
            far.append(e)
            continue
        angle = _measure_mean(e.params, config, 10_000 + 1000 * seed + j, repeats)
        mean, worst = bed_overlap(e.params, config)
        _log(f"[{name} {aor_deg:.0f}°] candidate {j + 1}: {e.aor_deg:.1f}° → re-measured {angle:.1f}°, "
             f"bed overlap {100 * mean:.2f} % / {100 * worst:.1f} %")
        if abs(angle - aor_deg) <= ACCEPT_DEG and config.bed_passes(mean, worst):
            chosen.append(e)
            remeasured.append(angle)
        else:
            rejected.append((abs(angle - aor_deg), e, angle))
        if len(chosen) == k:
            break
    passed = len(chosen)  # within ±2° and through the bed check
    for _, e, angle in sorted(rejected, key=lambda r: r[0])[: k - len(chosen)]:  # too few: the closest others
        chosen.append(e)
        remeasured.append(angle)
    for j, e in enumerate(far[: k - len(chosen)]):  # still too few (a tiny budget): unchecked far ones
        chosen.append(e)
        remeasured.append(_measure_mean(e.params, config, 20_000 + 1000 * seed + j, repeats))
    within = sum(abs(a - aor_deg) <= ACCEPT_DEG for a in remeasured)
    stderr_log(f"[{name} {aor_deg:.0f}°] done in {time.perf_counter() - start:.0f} s: {within}/{len(chosen)} "
               f"within ±2°, {passed} of them through the bed check too, re-measured mean {np.mean(remeasured):.1f}°")
    lo, hi = IN_DISTRIBUTION
    exact = {"wall_friction_static": wall, "wall_friction_dynamic": DYNAMIC_RATIO * wall}  # not the unit cube's
    return Material(name=name, aor_deg=float(aor_deg), parameter_sets=tuple(replace(e.params, **exact) for e in chosen),
                    measured_aor_deg=tuple(round(float(a), 3) for a in remeasured),
                    in_distribution=lo <= aor_deg <= hi, note=note)


def calibrate_library(targets: dict[str, float] | None, library: MaterialLibrary, out: str | Path, k: int = 7,
                      budget: int = BUDGET, seed: int = 0, notes: dict[str, str] | None = None,
                      on_material: Callable[[Material], None] | None = None,
                      like: MaterialLibrary | None = None) -> MaterialLibrary:
    """Calibrate *targets* (name → target AoR; default the shipped seven) at *library*'s solver settings with
    one shared history; each powder replaces its namesake in *library* (or is appended) and the library is
    written to *out* after each (:meth:`MaterialLibrary.write`, atomic). *notes*: the note per material
    (default: where the target comes from). *on_material* is called with each calibrated powder. *like*: a
    library whose namesakes cap each powder's cohesion (a low-fidelity library is calibrated like high
    fidelity's, :func:`calibrate_material`'s *cohesion_limit*)."""
    targets = dict(SHIPPED if targets is None else targets)
    checks.seed(seed, count=max(len(targets), 1))  # powder i calibrates with seed + i
    history: list[Evaluation] = []
    for i, (name, aor) in enumerate(targets.items()):
        note = AOR_NOTE if name in IN_DISTRIBUTION_NAMES else f"target AoR {aor:g}° (SPEC §2.1)"
        note = (notes or {}).get(name, note)
        cap = max((p.cohesion for p in like[name].parameter_sets), default=0.0) if like and name in like else None
        material = calibrate_material(name, aor, k=k, budget=budget, seed=seed + i, config=library.settings,
                                      history=history, note=note, wall_friction=WALL_FRICTION.get(name),
                                      cohesion_limit=cap)
        library = library.updated([material], Path(out))
        library.write(out)
        if on_material is not None:
            on_material(material)
    return library


@dataclass(frozen=True)
class CheckRow:
    """Re-measured AoR of every parameter set of one material (degrees)."""

    name: str
    target_deg: float
    angles_deg: tuple[float, ...]

    @property
    def worst_error_deg(self) -> float:
        return max((abs(a - self.target_deg) for a in self.angles_deg), default=float("nan"))

    @property
    def ok(self) -> bool:
        return bool(self.angles_deg) and self.worst_error_deg <= ACCEPT_DEG


def check_library(library: MaterialLibrary, names: list[str] | None = None, seed: int = 20_000,
                  sets: list[int] | None = None, repeats: int = REPEATS,
                  on_material: Callable[[CheckRow], None] | None = None) -> list[CheckRow]:
    """Re-measure the parameter sets (*sets*: their indices, default all) of the materials *names* (default
    all) of *library* at its settings: each set's angle is the mean of *repeats* AoR tests with fresh seeds."""
    checks.count(repeats, "repeats", checks.MAX_REPEATS)
    checks.seed(seed)
    rows = []
    for m in library.values():
        if names is not None and m.name not in names:
            continue
        chosen = range(len(m.parameter_sets)) if sets is None else [j for j in sets if j < len(m.parameter_sets)]
        angles = tuple(round(_measure_mean(m.parameter_sets[j], library.settings, seed + j, repeats), 3)
                       for j in chosen)
        rows.append(CheckRow(m.name, m.aor_deg, angles))
        _log(f"[check {m.name}] " + " ".join(f"{a:.1f}" for a in angles))
        if on_material is not None:
            on_material(rows[-1])
    return rows
