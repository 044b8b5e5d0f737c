"""`PowderSim`: powder in a moving tool, stepped by the incline and shake primitives (SPEC §2, §3)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from powder_codesign.morphology import ToolDesign
from powder_codesign.sim import kernels as K
from powder_codesign.sim import motion
from powder_codesign.sim.balance import BalanceModel
from powder_codesign.sim.config import GRAVITY, SimConfig
from powder_codesign.sim.materials import ParticleParams
from powder_codesign.sim.particles import ParticleSystem
from powder_codesign.sim.sdf_grid import SdfGrid
from powder_codesign.utils import checks

MAX_PITCH_DEG = 45.0


@lru_cache(maxsize=8)
def _grid_for(design: ToolDesign) -> SdfGrid:
    return SdfGrid.for_design(design)


def _finite(name: str, value: float) -> None:
    """A motion's argument must be a finite number: NaN or ±inf would reach the kernel (and crash it)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not math.isfinite(value):
        raise ValueError(f"{name}: {value!r} must be a finite number")


@dataclass(frozen=True)
class StepResult:
    """What one step did. Masses in mg, time in s, angle in degrees."""

    dispensed_mg: float  # landed in the vial (its free flight entered the opening)
    spilled_mg: float  # left the tool and missed the vial
    in_tool_mg: float
    reading_mg: float  # what the robot observes: dispensed mass (low) or the balance reading (high)
    pitch_deg: float
    time_s: float  # simulated clock at the end of the step
    substeps: int
    #: the part of the step's commanded incline that was not applied because the pitch is kept in
    #: [0°, :data:`MAX_PITCH_DEG`] (commanded − applied; 0 when the step's pitch stayed within the range)
    clamped_deg: float = 0.0

    @property
    def pitch_clamped(self) -> bool:
        """Whether the step's incline was clamped at 0° or 45°."""
        return self.clamped_deg != 0.0


class PowderSim(ParticleSystem):
    """Granular powder in a tool whose pitch and axial position follow the motion primitives.

    The simulation frame is the tool frame; the tool pitches about its tip, which at rest is the world
    origin, with the vial below it (its axis ``config.vial_offset_mm`` ahead of the tip, under the stream).

    :param design: the tool.
    :param config: solver and bench settings (``fidelity_config('low' | 'high')``).
    :param motion_config: timing of incline, shake and settling, and the arm's limits every move is
        checked against (a move beyond them raises :class:`~powder_codesign.sim.motion.MotionLimitError`).
    :param seed: seed of the balance noise.
    """

    def __init__(self, design: ToolDesign, config: SimConfig, motion_config: motion.MotionConfig | None = None,
                 seed: int | None = None):
        a, b, c = design.semi_axes
        t = design.geometry.t
        super().__init__(_grid_for(design), config, pivot_x=a, body_a=a + t, body_c=c + t, body_b=b + t)
        self.design = design
        self.motion = motion_config or motion.MotionConfig()
        self.rng = np.random.default_rng(None if seed is None else checks.seed(seed))

    def load(self, positions: np.ndarray, params: ParticleParams) -> None:
        super().load(positions, params)
        self.n_initial = len(positions)
        self.in_vial = np.zeros(self.n_initial, dtype=bool)
        self.balance = BalanceModel(self.config.balance_tau, self.config.readability_mg, self.config.noise_mg,
                                    self.rng)
        self._accounted = np.zeros(self.n_initial, dtype=bool)
        self.peaks = motion.MotionPeaks()  # of every move commanded since the load
        self.clamped_deg = 0.0  # of the last incline: commanded − applied (the pitch is kept in [0°, 45°])

    def world_positions(self) -> np.ndarray:
        """Positions of the particles in the scene in the world frame."""
        p = self.positions()
        st, ct = math.sin(self.pitch), math.cos(self.pitch)
        rx = p[:, 0] - self.pivot_x
        return np.column_stack([ct * rx + st * p[:, 2], p[:, 1], -st * rx + ct * p[:, 2]])

    # ------------------------------------------------------------------------------ primitives
    def advance(self, schedule: np.ndarray, begin: int, end: int, settle_from: int) -> int:
        done = super().advance(schedule, begin, end, settle_from)
        self._account_departures()
        return done

    def hold(self, duration: float, settle: bool = False) -> int:
        return self.run(motion.hold(self.pitch, duration, self.config.dt), settle=settle)

    def incline_schedule(self, delta_deg: float) -> np.ndarray:
        """The checked schedule of an incline by *delta_deg* (tip down positive) from the current pitch, the
        target kept within [0°, 45°] (what is cut off is ``clamped_deg``, the task's defined behaviour, SPEC §3);
        empty if the pitch would not change. Records its peaks."""
        _finite("delta_deg", delta_deg)
        pitch = math.degrees(self.pitch)
        target = float(np.clip(pitch + delta_deg, 0.0, MAX_PITCH_DEG))
        cut = pitch + delta_deg - target
        self.clamped_deg = float(cut) if abs(cut) > 1e-9 else 0.0
        if abs(target - pitch) < 1e-9:
            return np.zeros((0, 6))
        self.peaks = self.peaks.max(self.motion.check_incline(target - pitch))
        return motion.incline(self.pitch, math.radians(target), self.motion.incline_time, self.config.dt)

    def shake_schedule(self, distance_mm: float, pitch: float | None = None) -> np.ndarray:
        """The checked schedule of a shake by *distance_mm* (empty for none) at *pitch* (rad; default: the
        current pitch). Records its peaks."""
        _finite("distance_mm", distance_mm)
        if distance_mm <= 0:
            return np.zeros((0, 6))
        self.peaks = self.peaks.max(self.motion.check_shake(distance_mm))
        return motion.shake(self.pitch if pitch is None else pitch, distance_mm, self.motion.retract_time,
                            self.motion.return_time, self.config.dt)

    def incline(self, delta_deg: float) -> int:
        """Change the pitch by *delta_deg* (tip down positive), kept within [0°, 45°] (the part cut off is
        ``clamped_deg`` afterwards)."""
        return self.run(self.incline_schedule(delta_deg))

    def shake(self, distance_mm: float) -> int:
        """Retract by *distance_mm* along the tool axis and return."""
        return self.run(self.shake_schedule(distance_mm))

    def step_schedule(self, incline_deg: float, shake_mm: float) -> tuple[np.ndarray, int]:
        """The checked schedule of a whole step (incline, shake, then at most ``settle_time`` of holding)
        and the row where the holding starts."""
        _finite("incline_deg", incline_deg)
        _finite("shake_mm", shake_mm)
        tilt = self.incline_schedule(incline_deg)
        pitch = float(tilt[-1, K.THETA]) if len(tilt) else self.pitch
        moves = np.concatenate([tilt, self.shake_schedule(shake_mm, pitch)])
        return np.concatenate([moves, motion.hold(pitch, self.motion.settle_time, self.config.dt)]), len(moves)

    def step(self, incline_deg: float, shake_mm: float, pieces: int = 1,
             on_piece: Callable[[float], None] | None = None) -> StepResult:
        """Incline, shake once, wait for the powder to rest (bounded); in high fidelity also for the
        balance reading to settle (bounded). An incline that would take the pitch out of [0°, 45°] is
        clamped there and the result says so (``clamped_deg``, ``pitch_clamped``).

        With *pieces* > 1 the step's schedule runs in that many equal parts (by nominal duration) and
        *on_piece(shift_mm)* is called after each part but the last, with the tool's shift along its axis
        at the cut (e.g. to record a frame); the result is the same as in one piece. A part the powder came
        to rest in ends the step."""
        if not (isinstance(pieces, (int, np.integer)) and pieces >= 1):
            raise ValueError(f"pieces: {pieces!r} must be an integer ≥ 1")
        schedule, settle_from = self.step_schedule(incline_deg, shake_mm)
        start = self.substep
        total = len(schedule)
        cuts = [*sorted({round(j * total / pieces) for j in range(1, pieces)} - {0, total}), total]
        self.particles.counters[K.REST] = 0
        begin = 0
        for cut in cuts:
            rested = self.advance(schedule, begin, cut, settle_from) < cut - begin
            begin = cut
            if rested:
                break
            if cut < total and on_piece is not None:
                on_piece(float(schedule[cut - 1, K.SHIFT]))
        return replace(self.result(self.wait_for_balance(), self.substep - start), clamped_deg=self.clamped_deg)

    def wait_for_balance(self) -> float:
        """High fidelity: let the clock run (the powder is at rest) until the last particle has landed and
        the reading has settled to half the readability, at most ``max_balance_wait``. Returns the time to
        read the balance at (now, in low fidelity)."""
        observe_at = self.time
        if self.config.balance:
            last = max(self.balance.times, default=0.0)
            wait = max(last - observe_at, 0.0) + self.balance.settle_time(max(last, observe_at),
                                                                         self.config.readability_mg / 2)
            wait = min(wait, self.config.max_balance_wait)
            observe_at += wait
            self.substep += round(wait / self.config.dt)
        return observe_at

    # ------------------------------------------------------------------------------ accounting
    def _account_departures(self) -> None:
        """Follow particles that left since the last call on their ballistic fall to the vial's opening
        (analytic): those that enter it are dispensed, the rest spilled (both fidelities)."""
        new = ~self.in_scene & ~self._accounted
        self._accounted |= new
        if not new.any():
            return
        left = np.flatnonzero(new)
        rows = self.removal[left]
        t0 = rows[:, 0] * self.config.dt
        x, y, z, vx, vy, vz = rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4], rows[:, 5], rows[:, 6]
        drop = z + self.config.vial_drop_mm  # height above the vial opening
        fall = (vz + np.sqrt(np.maximum(vz * vz + 2 * GRAVITY * drop, 0.0))) / GRAVITY
        xl, yl = x + vx * fall, y + vy * fall
        centre = self.config.vial_offset_mm
        inside = (drop > 0) & (np.hypot(xl - centre, yl) < self.config.vial_diameter_mm / 2 - self.config.radius_mm)
        self.in_vial[left[inside]] = True
        if self.config.balance:
            self.balance.add(t0[inside] + fall[inside], np.full(int(inside.sum()), self.config.particle_mass_mg))

    def result(self, observe_at: float | None = None, substeps: int = 0) -> StepResult:
        """Masses now; the balance is read at *observe_at* (default: now)."""
        observe_at = self.time if observe_at is None else observe_at
        m = self.config.particle_mass_mg
        in_tool, in_vial = int(np.sum(self.in_scene)), int(np.sum(self.in_vial))
        spilled = self.n_initial - in_tool - in_vial  # counts, not differences of masses (no −1e-15)
        dispensed = in_vial * m
        reading = self.balance.read(observe_at) if self.config.balance else dispensed
        return StepResult(dispensed, spilled * m, in_tool * m, reading, math.degrees(self.pitch), observe_at,
                          substeps)
