"""Scripted rollouts: step a :class:`PowderSim` through fixed actions from a settled load, recording the
dispensed-mass curve (at the end of every step and at instants within it) and frames to render."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim import motion
from powder_codesign.sim.config import Fidelity, SimConfig, fidelity_config
from powder_codesign.sim.loading import middle_load, settle_settings, settled_bed
from powder_codesign.sim.materials import ParticleParams
from powder_codesign.sim.simulator import MAX_PITCH_DEG, PowderSim, StepResult
from powder_codesign.sim.snapshot import Snapshot
from powder_codesign.utils import checks
from powder_codesign.utils.io import atomic_write_text

MAX_SHAKE_MM = 3.0
#: The most instants a rollout records per step.
MAX_FRAMES_PER_STEP = 50
# ten maximal steps of the task: 5° of incline and a full 3 mm shake each
DEFAULT_ACTIONS: tuple[tuple[float, float], ...] = ((5.0, 3.0),) * 10
CSV_FIELDS = ("step", "phase", "time_s", "dispensed_mg", "reading_mg", "spilled_mg", "in_tool_mg", "pitch_deg",
              "shift_mm")


def default_particles(design: ToolDesign, config: SimConfig | None = None) -> int:
    """The task's middle load: 90 % of the design's measured capacity (SPEC §3;
    :func:`~powder_codesign.sim.loading.middle_load`; *config* is not used: every load is counted at the
    load settings)."""
    return middle_load(design)


def parse_actions(text: str) -> tuple[tuple[float, float], ...]:
    """Actions from ``"3,2;3,2;…"``: per step the incline (degrees, tip down positive) and the shake (mm)."""
    steps = [s.strip() for s in text.split(";") if s.strip()]
    if not steps:
        raise InputError(f"actions: {text!r} has no steps; give 'incline_deg,shake_mm' per step, e.g. '3,2;3,2'")
    actions = []
    for i, step in enumerate(steps):
        parts = [p for p in step.replace(",", " ").split() if p]
        try:
            incline, shake = (float(p) for p in parts) if len(parts) == 2 else (None, None)
        except ValueError:
            incline = shake = None
        if incline is None or shake is None:
            raise InputError(f"actions[{i}]: {step!r} is not 'incline_deg,shake_mm' (two numbers)")
        actions.append((incline, shake))
    return check_actions(actions)


def action_limits(timing: motion.MotionConfig | None = None) -> tuple[float, float]:
    """The largest incline (degrees) and shake (mm) of one step: the primitives' ranges and, with *timing*
    (default: :class:`~powder_codesign.sim.motion.MotionConfig`'s), the arm's limits."""
    timing = timing or motion.MotionConfig()
    return min(MAX_PITCH_DEG, timing.max_incline_deg()), min(MAX_SHAKE_MM, timing.max_shake_mm())


def check_actions(actions: Sequence[Sequence[float]], timing: motion.MotionConfig | None = None
                  ) -> tuple[tuple[float, float], ...]:
    """*actions* as a tuple of (incline_deg, shake_mm), each within the primitives' ranges and, with the
    primitives' *timing* (default: :class:`~powder_codesign.sim.motion.MotionConfig`'s), the arm's limits:
    refused before anything is simulated."""
    timing = timing or motion.MotionConfig()
    most_incline, most_shake = action_limits(timing)
    out = []
    for i, action in enumerate(actions):
        if len(action) != 2:
            raise InputError(f"actions[{i}]: {action!r} must be (incline_deg, shake_mm)")
        incline, shake = float(action[0]), float(action[1])
        if not (math.isfinite(incline) and abs(incline) <= most_incline):
            raise InputError(f"actions[{i}]: incline {incline:g}° is outside [−{most_incline:.3g}, "
                             f"{most_incline:.3g}]° (the arm's limits for a {timing.incline_time:g} s incline)")
        if not (math.isfinite(shake) and 0.0 <= shake <= most_shake):
            raise InputError(f"actions[{i}]: shake {shake:g} mm is outside [0, {most_shake:.3g}] mm")
        out.append((incline, shake))
    if not out:
        raise InputError("actions: none given; a rollout needs at least one step")
    return tuple(out)


@dataclass(frozen=True)
class CurvePoint:
    """The masses at one recorded instant (mg, s, degrees, mm).

    :param step: the step the instant belongs to (0: the start).
    :param phase: ``start``, ``during`` (within a step) or ``end`` (the step's :class:`StepResult`).
    """

    step: int
    phase: str
    time_s: float
    dispensed_mg: float
    reading_mg: float
    spilled_mg: float
    in_tool_mg: float
    pitch_deg: float
    shift_mm: float


@dataclass(frozen=True, eq=False)
class Rollout:
    """A finished rollout: its setting, the step results, the mass curve and one snapshot per instant."""

    design: ToolDesign
    params: ParticleParams
    config: SimConfig
    fidelity: str
    n_particles: int
    seed: int
    actions: tuple[tuple[float, float], ...]
    results: tuple[StepResult, ...]
    curve: tuple[CurvePoint, ...]
    snapshots: tuple[Snapshot, ...]
    wall_s: float
    peaks: motion.MotionPeaks  # of the commanded schedule

    def csv_text(self) -> str:
        """The curve as CSV, one row per instant (``phase == "end"`` rows are the step results)."""
        lines = [",".join(CSV_FIELDS)]
        for p in self.curve:
            row = asdict(p)
            lines.append(",".join(v if isinstance(v, str) else f"{v:.10g}" for v in (row[f] for f in CSV_FIELDS)))
        return "\n".join(lines) + "\n"

    def write_csv(self, path: str | Path) -> Path:
        return atomic_write_text(Path(path), self.csv_text())

    def describe(self) -> str:
        return (f"{self.design.key}, {self.fidelity} fidelity, {self.n_particles} particles "
                f"({self.n_particles * self.config.particle_mass_mg:g} mg)")



def _instant(sim: PowderSim, step: int, phase: str, shift: float, result: StepResult | None = None
             ) -> tuple[CurvePoint, Snapshot]:
    snap = Snapshot.capture(sim, shift, None if result is None else result.reading_mg)
    if result is not None:
        point = CurvePoint(step, phase, result.time_s, result.dispensed_mg, result.reading_mg, result.spilled_mg,
                           result.in_tool_mg, result.pitch_deg, 0.0)
    else:
        in_tool = float(sim.in_scene.sum()) * sim.config.particle_mass_mg
        point = CurvePoint(step, phase, sim.time, snap.dispensed_mg, snap.reading_mg, snap.spilled_mg, in_tool,
                           math.degrees(sim.pitch), shift)
    return point, snap


def rollout(design: ToolDesign, material_params: ParticleParams, actions: Sequence[Sequence[float]] = DEFAULT_ACTIONS,
            fidelity: str | Fidelity = Fidelity.LOW, n_particles: int | None = None, frames_per_step: int = 1,
            seed: int = 0,
            on_step: Callable[[int, StepResult], None] | None = None) -> Rollout:
    """Step a simulator loaded with *n_particles* settled particles (default: 90 % of the tool's measured
    capacity) through *actions* ((incline_deg, shake_mm) per step), recording *frames_per_step* instants
    per step: with 1, the end of each step, exactly :meth:`PowderSim.step`; with more, also instants at
    equal fractions of the step's nominal duration (``PowderSim.step(pieces=...)``). *on_step(i, result)*
    is called after each step (for progress)."""
    if not isinstance(design, ToolDesign):
        raise InputError(f"design: {design!r} must be a ToolDesign")
    if not isinstance(material_params, ParticleParams):
        raise InputError(f"material_params: {material_params!r} must be ParticleParams")
    config = fidelity_config(fidelity)
    actions = check_actions(actions)
    checks.count(frames_per_step, "frames_per_step", MAX_FRAMES_PER_STEP)
    checks.seed(seed)
    n = default_particles(design, config) if n_particles is None else n_particles  # may settle a bed: last
    checks.count(n, "n_particles", checks.MAX_PARTICLES)

    clock = time.perf_counter()
    sim = PowderSim(design, config, seed=seed)
    sim.load(settled_bed(design, material_params, int(n), settle_settings(config), seed=seed), material_params)
    curve, snaps, results = [], [], []

    def add(point: CurvePoint, snap: Snapshot) -> None:
        curve.append(point)
        snaps.append(snap)

    add(*_instant(sim, 0, "start", 0.0))
    for i, (incline, shake) in enumerate(actions, start=1):
        result = sim.step(incline, shake, int(frames_per_step),
                          lambda shift, i=i: add(*_instant(sim, i, "during", shift)))
        results.append(result)
        add(*_instant(sim, i, "end", 0.0, result))
        if on_step is not None:
            on_step(i, result)
    return Rollout(design, material_params, config, fidelity, int(n), int(seed), actions, tuple(results),
                   tuple(curve), tuple(snaps), time.perf_counter() - clock, sim.peaks)


def summary(ro: Rollout) -> dict[str, Any]:
    """Figures of a rollout for JSON output."""
    final = ro.results[-1]
    return {
        "design": ro.design.key,
        "design_params": ro.design.to_dict(),
        "fidelity": ro.fidelity,
        "params": asdict(ro.params),
        "n_particles": ro.n_particles,
        "load_mg": ro.n_particles * ro.config.particle_mass_mg,
        "seed": ro.seed,
        "actions": [list(a) for a in ro.actions],
        "steps": [asdict(r) for r in ro.results],
        # steps whose incline was clamped at 0° or 45° (the pitch is kept there; SPEC §3), 1-based
        "pitch_clamped_steps": [i for i, r in enumerate(ro.results, start=1) if r.pitch_clamped],
        "dispensed_mg": final.dispensed_mg,
        "reading_mg": final.reading_mg,
        "spilled_mg": final.spilled_mg,
        "in_tool_mg": final.in_tool_mg,
        "sim_time_s": final.time_s,
        "instants": len(ro.curve),
        "simulate_wall_s": ro.wall_s,
        # what the commanded schedule demanded of the arm (maxima over the rollout, SI units)
        "peak_speed_m_s": ro.peaks.speed_m_s,
        "peak_acceleration_m_s2": ro.peaks.acceleration_m_s2,
        "peak_jerk_m_s3": ro.peaks.jerk_m_s3,
        "peak_angular_speed_rad_s": ro.peaks.angular_speed_rad_s,
        "peak_angular_acceleration_rad_s2": ro.peaks.angular_acceleration_rad_s2,
        "peak_angular_jerk_rad_s3": ro.peaks.angular_jerk_rad_s3,
    }
