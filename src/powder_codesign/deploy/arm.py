"""`ArmRobot`: what the real-arm drivers share: the tool's geometry, the plans, the measured pose, reports.

A driver (``FrankaRobot``, ``URRobot``) connects in its constructor and provides ``_read_pose`` (the tool
centre point's measured pose) and ``_stream`` (execute a :class:`~powder_codesign.deploy.trajectory.CartesianPlan`,
returning when the arm has finished it). Everything else is here: the ``Robot`` base checks every command
against ``RobotLimits`` and the arm's ``MotionLimits`` before anything moves; the plan is the twin's schedule
sampled at the arm's control period; after each primitive the measured pose is read back and reported, and a
pose that missed the plan by more than the tracking tolerance stops the dose with a ``RobotError``. A driver
that also records the measured pose at every control cycle (``_record``) gets each shake's executed peaks
reported beside the commanded ones (:mod:`~powder_codesign.deploy.executed`).
"""

from __future__ import annotations

import importlib
import math
import time
from abc import abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from types import ModuleType
from typing import Any

import numpy as np

from powder_codesign.deploy import poses
from powder_codesign.deploy.executed import ExecutedShake, executed_shake
from powder_codesign.deploy.robot import Robot, RobotError, RobotLimits
from powder_codesign.deploy.trajectory import CartesianPlan, incline_plan, shake_plan, whole_periods
from powder_codesign.sim.motion import MotionConfig

#: How far outside the pitch range the tool may be when a driver starts (a tool jogged level by hand).
START_PITCH_TOLERANCE_DEG = 0.5


class RobotUnavailable(RobotError, ImportError):
    """The driver's library is not installed (install the extra it names)."""


def import_driver(module: str, extra: str) -> ModuleType:
    """Import a driver library lazily, or raise :class:`RobotUnavailable` naming the extra to install."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise RobotUnavailable(f"the {extra} driver needs the '{module}' module, which is not installed "
                               f"({exc}); install it with: pip install 'powder-codesign[{extra}]'") from None


@dataclass(frozen=True)
class PrimitiveReport:
    """What one primitive commanded and where the arm ended up (the measured pose, read after the motion);
    for a shake whose driver recorded the measured poses during the motion, what the arm executed."""

    command: str
    value: float
    duration_s: float
    samples: int
    planned_position_mm: tuple[float, float, float]
    measured_position_mm: tuple[float, float, float]
    position_error_mm: float
    orientation_error_deg: float
    measured_pitch_deg: float
    executed: ExecutedShake | None = None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self) | {"executed": self.executed.to_dict() if self.executed else None}


class ArmRobot(Robot):
    """Base class of the real-arm drivers (see the module docstring), for the arm at *host*.

    :param tool_axis: the tool's axis in the TCP frame, from the handle towards the tip (default: the TCP's
        z axis, the approach direction of Franka's and Universal Robots' tool frames).
    :param speed_factor: in (0, 1]; every primitive's durations are divided by it (1: the twin's own timing).
    :param dry_run: connect and read the state only: a primitive raises ``RobotError`` and commands nothing.
    :param tracking_tolerance_mm, tracking_tolerance_deg: the largest distance and rotation between the
        planned and the measured pose after a primitive before it is reported as an error.
    """

    #: Name of the driver in messages.
    name = "arm"

    def __init__(
        self,
        host: str,
        limits: RobotLimits | None,
        motion: MotionConfig,
        *,
        period_s: float,
        tool_axis: Sequence[float] = (0.0, 0.0, 1.0),
        speed_factor: float = 1.0,
        dry_run: bool = False,
        tracking_tolerance_mm: float = 1.0,
        tracking_tolerance_deg: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not isinstance(host, str) or not host.strip():
            raise ValueError(f"host: {host!r} must be the robot's address or hostname")
        super().__init__(limits, motion=whole_periods(motion, period_s, speed_factor), clock=clock)
        self.host = host.strip()
        self.period_s = float(period_s)
        self.tool_axis = poses.unit(tool_axis, "tool_axis")
        self.speed_factor = float(speed_factor)
        self.dry_run = bool(dry_run)
        for field, value in (("tracking_tolerance_mm", tracking_tolerance_mm),
                             ("tracking_tolerance_deg", tracking_tolerance_deg)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise ValueError(f"{field}: {value!r} must be a positive number")
        self.tracking_tolerance_mm = float(tracking_tolerance_mm)
        self.tracking_tolerance_deg = float(tracking_tolerance_deg)
        #: The report of the last primitive (None before the first).
        self.last_report: PrimitiveReport | None = None
        self._pose = np.eye(4)
        self._trace: list[tuple[float, Sequence[float]]] = []

    def _start(self) -> None:
        """Read the first pose (call at the end of the driver's constructor, once connected)."""
        self._pose = self._read_pose()
        pitch = self.pitch_deg
        lim = self.limits
        try:
            poses.pitch_axis(self._pose, self.tool_axis)  # the tool must not point straight up or down
            slack = START_PITCH_TOLERANCE_DEG
            if not lim.min_pitch_deg - slack <= pitch <= lim.max_pitch_deg + slack:
                raise RobotError(f"{self.name}: the tool's pitch is {pitch:.2f}°, outside the allowed range "
                                 f"[{lim.min_pitch_deg:g}°, {lim.max_pitch_deg:g}°] (±{slack:g}°); jog the tool level "
                                 "at the dispensing pose first (or check tool_axis)")
        except (RobotError, ValueError):
            self._close()
            raise

    # ------------------------------------------------------------------ state

    @property
    def pitch_deg(self) -> float:
        """The measured pitch (degrees, tip down positive) after the last primitive."""
        return poses.pitch_deg(self._pose, self.tool_axis)

    @property
    def pose(self) -> np.ndarray:
        """The tool centre point's measured pose (4 × 4, base frame, metres) after the last primitive."""
        return self._pose.copy()

    def state(self) -> dict[str, Any]:
        """The measured state, for printing: TCP position (mm), rotation vector (rad), pitch (degrees)."""
        vector = poses.pose_to_vector(self._pose)
        return {"robot": self.name, "position_mm": [round(1000.0 * v, 4) for v in vector[:3]],
                "rotation_vector_rad": [round(v, 6) for v in vector[3:]], "pitch_deg": round(self.pitch_deg, 4),
                "speed_factor": self.speed_factor, "period_s": self.period_s,
                "motion": self.motion.to_dict()}

    # ------------------------------------------------------------------ plans (nothing moves)

    def plan_incline(self, delta_deg: float) -> CartesianPlan:
        """The trajectory an incline by *delta_deg* would command now; RobotLimitError if it is not allowed."""
        return incline_plan(self._pose, self.check_incline(delta_deg), self.motion, self.period_s, self.tool_axis)

    def plan_shake(self, distance_mm: float) -> CartesianPlan:
        """The trajectory a shake by *distance_mm* would command now; RobotLimitError if it is not allowed."""
        return shake_plan(self._pose, self.check_shake(distance_mm), self.motion, self.period_s, self.tool_axis)

    # ------------------------------------------------------------------ primitives

    def _incline(self, delta_deg: float) -> None:
        self._execute(incline_plan(self._plan_start(), delta_deg, self.motion, self.period_s, self.tool_axis))

    def _shake(self, distance_mm: float) -> None:
        self._execute(shake_plan(self._plan_start(), distance_mm, self.motion, self.period_s, self.tool_axis))

    def _home(self, pitch_deg: float) -> None:
        """Back to *pitch_deg* in inclines no larger than ``max_incline_deg`` and the arm's largest feasible one."""
        largest = min(self.limits.max_incline_deg, self.motion.max_incline_deg())
        moves = math.ceil(abs(pitch_deg - self.pitch_deg) / largest - 1e-9)
        for left in range(moves, 0, -1):
            self._incline((pitch_deg - self.pitch_deg) / left)

    def _execute(self, plan: CartesianPlan) -> None:
        if self.dry_run:
            raise RobotError(f"{self.name}: dry run: the {plan.command} of {plan.value:g} was planned but not "
                             "commanded")
        self._trace = []
        self._stream(plan)
        self._pose = self._read_pose()
        distance, angle = poses.pose_error(plan.end, self._pose)
        self.last_report = PrimitiveReport(
            plan.command, plan.value, plan.duration_s, len(plan.times),
            tuple(round(1000.0 * float(v), 4) for v in plan.end[:3, 3]),  # type: ignore[arg-type]
            tuple(round(1000.0 * float(v), 4) for v in self._pose[:3, 3]),  # type: ignore[arg-type]
            distance, angle, self.pitch_deg, self._executed(plan))
        if distance > self.tracking_tolerance_mm or angle > self.tracking_tolerance_deg:
            raise RobotError(f"{self.name}: after the {plan.command} of {plan.value:g} the tool is {distance:.3g} mm "
                             f"and {angle:.3g}° from the planned pose (tolerance {self.tracking_tolerance_mm:g} mm, "
                             f"{self.tracking_tolerance_deg:g}°); stopped: check for a collision or a stop")

    def _executed(self, plan: CartesianPlan) -> ExecutedShake | None:
        """The executed peaks of a shake from the poses the driver recorded (None for an incline, or where the
        driver recorded too few)."""
        if plan.command != "shake" or len(self._trace) < 2:
            return None
        times = np.array([t for t, _ in self._trace])
        measured = np.array([position for _, position in self._trace], dtype=float)
        commanded_times = np.concatenate([[0.0], plan.times])
        commanded = np.concatenate([plan.start[None, :3, 3], plan.poses[:, :3, 3]])
        peaks = plan.peaks()
        try:
            return executed_shake(times - times[0], measured, commanded_times, commanded,
                                  plan.start[:3, :3] @ self.tool_axis, self.period_s, peaks.speed_m_s,
                                  peaks.acceleration_m_s2)
        except ValueError:  # too short a record to filter: reported as not measured
            return None

    # ------------------------------------------------------------------ driver

    def _record(self, elapsed_s: float, position_m: Sequence[float]) -> None:
        """Record the measured TCP position (x, y, z in metres, base frame) *elapsed_s* after the primitive's
        stream started; a driver calls it at every control cycle of ``_stream``, from the first (at 0 s, the
        start). Kept as given: the arrays are built once the stream has ended, not in the control loop."""
        self._trace.append((elapsed_s, position_m))

    def _plan_start(self) -> np.ndarray:
        """The pose a primitive's plan starts from (default: the measured pose)."""
        return self._pose

    @abstractmethod
    def _read_pose(self) -> np.ndarray:
        """The tool centre point's measured pose (4 × 4, base frame, metres)."""

    @abstractmethod
    def _stream(self, plan: CartesianPlan) -> None:
        """Command *plan* sample by sample at the control period; return when the arm has finished it."""
