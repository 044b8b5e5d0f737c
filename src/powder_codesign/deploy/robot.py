"""The robot interface: the task's two primitives (incline, shake) and the pitch, behind safety limits.

``Robot`` is both the interface the closed loop talks to and the base class of every implementation: its
public commands check the limits (``RobotLimits``, and the arm's speed, acceleration and jerk limits of
the trajectory the command would execute, ``MotionConfig.limits``: the same object and the same
trajectories as the simulator's) and raise ``RobotLimitError`` before anything moves, then call the
implementation's ``_incline``, ``_shake`` and ``_home``. A command is never clamped.
"""

from __future__ import annotations

import math
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import TracebackType
from typing import Any, TypeVar

from powder_codesign.sim.motion import MotionConfig, MotionLimitError
from powder_codesign.utils.config import from_mapping

#: Slack (degrees or mm) for floating-point round-off when a command is compared with a limit.
TOLERANCE = 1e-9


def _is_finite(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def _number(field: str, value: Any, low: float, high: float, *, open_low: bool = False) -> float:
    if not _is_finite(value):
        raise ValueError(f"{field}: {value!r} must be a finite number")
    if value < low or value > high or (open_low and value == low):
        bracket = "(" if open_low else "["
        raise ValueError(f"{field}: {value!r} is not allowed; it must be in {bracket}{low:g}, {high:g}]")
    return float(value)


@dataclass(frozen=True)
class RobotLimits:
    """Safety limits of the tool's motion. The defaults are the task's (SPEC §3): pitch in [0°, 45°] (tip
    down positive), at most 5° of incline per command (the action scale), shakes of 0–3 mm."""

    #: Lowest pitch (degrees) a command may reach.
    min_pitch_deg: float = 0.0
    #: Highest pitch (degrees) a command may reach.
    max_pitch_deg: float = 45.0
    #: Largest change of pitch (degrees, either sign) in one incline command.
    max_incline_deg: float = 5.0
    #: Shortest shake (mm).
    min_shake_mm: float = 0.0
    #: Longest shake (mm).
    max_shake_mm: float = 3.0
    #: Shortest time (s) from the end of one command to the start of the next (0: no rate limit).
    min_interval_s: float = 0.0
    #: Pitch (degrees) that ``home()`` returns to.
    home_pitch_deg: float = 0.0

    def __post_init__(self) -> None:
        _number("min_pitch_deg", self.min_pitch_deg, -90.0, 90.0)
        _number("max_pitch_deg", self.max_pitch_deg, -90.0, 90.0)
        if self.max_pitch_deg <= self.min_pitch_deg:
            raise ValueError(
                f"max_pitch_deg: {self.max_pitch_deg!r} must be greater than min_pitch_deg ({self.min_pitch_deg!r})"
            )
        _number("max_incline_deg", self.max_incline_deg, 0.0, 90.0, open_low=True)
        _number("min_shake_mm", self.min_shake_mm, 0.0, 100.0)
        _number("max_shake_mm", self.max_shake_mm, 0.0, 100.0, open_low=True)
        if self.max_shake_mm < self.min_shake_mm:
            raise ValueError(
                f"max_shake_mm: {self.max_shake_mm!r} must be at least min_shake_mm ({self.min_shake_mm!r})"
            )
        _number("min_interval_s", self.min_interval_s, 0.0, 60.0)
        _number("home_pitch_deg", self.home_pitch_deg, self.min_pitch_deg, self.max_pitch_deg)

    @property
    def max_rate_hz(self) -> float:
        """Most commands per second (``inf`` without a rate limit)."""
        return math.inf if self.min_interval_s == 0 else 1.0 / self.min_interval_s

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RobotLimits:
        """Limits from a mapping (a config file section); unknown keys are an error, missing ones default."""
        return from_mapping(cls, data, "robot limits")


class RobotError(Exception):
    """Base class of every robot failure."""


class RobotLimitError(RobotError):
    """A command would leave the limits; it was not carried out (nothing moved).

    ``command`` is ``"incline"``, ``"shake"`` or ``"home"``; ``value`` the requested value (``None`` for a
    command that came too soon: then ``allowed`` is the minimum interval); ``allowed`` the (low, high) range.
    """

    def __init__(self, message: str, *, command: str, value: float | None, allowed: tuple[float, float]) -> None:
        super().__init__(message)
        self.command = command
        self.value = value
        self.allowed = allowed


class RobotDisconnected(RobotError):
    """The robot was closed, or its connection went away."""


_R = TypeVar("_R", bound="Robot")


class Robot(ABC):
    """A robot holding the tool at the dispensing pose: incline, shake, the current pitch, home; a context
    manager that closes on exit.

    Implementations provide ``pitch_deg`` and ``_incline``, ``_shake``, ``_home`` (and ``_close`` if they
    hold a connection); the public commands check the limits first, one command at a time. *motion* is the
    primitives' timing and the arm's limits (default: a Franka Research 3's): an implementation executes
    each primitive as that trajectory. *clock* (seconds, monotonic) measures the interval between commands.
    """

    def __init__(self, limits: RobotLimits | None = None, *, motion: MotionConfig | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if limits is not None and not isinstance(limits, RobotLimits):
            raise ValueError(f"limits: {limits!r} must be a RobotLimits")
        if motion is not None and not isinstance(motion, MotionConfig):
            raise ValueError(f"motion: {motion!r} must be a MotionConfig")
        self.limits = limits or RobotLimits()
        self.motion = motion or MotionConfig()
        self._clock = clock
        self._last_end: float | None = None
        self._closed = False
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ interface

    @property
    @abstractmethod
    def pitch_deg(self) -> float:
        """Current pitch of the tool in degrees (tip down positive; 0 is level)."""

    def incline(self, delta_deg: float) -> None:
        """Change the pitch by *delta_deg* degrees (tip down positive); returns when the motion is done."""
        with self._lock:
            self._check_open()
            delta = self.check_incline(delta_deg)
            self._check_interval("incline")
            self._run(self._incline, delta)

    def shake(self, distance_mm: float) -> None:
        """Retract the tool by *distance_mm* along its axis, then return; returns when the motion is done."""
        with self._lock:
            self._check_open()
            distance = self.check_shake(distance_mm)
            self._check_interval("shake")
            self._run(self._shake, distance)

    def home(self) -> None:
        """Return to ``limits.home_pitch_deg`` (level by default), at the implementation's safe speed."""
        with self._lock:
            self._check_open()
            self._check_interval("home")
            self._run(self._home, self.limits.home_pitch_deg)

    def close(self) -> None:
        """Release the robot; calling it again does nothing. Commands afterwards raise RobotDisconnected."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._close()

    @property
    def closed(self) -> bool:
        return self._closed

    def __enter__(self: _R) -> _R:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # ------------------------------------------------------------------ limits

    def check_incline(self, delta_deg: float) -> float:
        """*delta_deg* as a float if an incline by it is allowed from the current pitch; else RobotLimitError."""
        lim = self.limits
        step = (-lim.max_incline_deg, lim.max_incline_deg)
        if not _is_finite(delta_deg):
            raise RobotLimitError(
                f"incline: {delta_deg!r} is not a finite number of degrees; allowed are steps in "
                f"[{step[0]:g}°, {step[1]:g}°]",
                command="incline",
                value=None,
                allowed=step,
            )
        delta = float(delta_deg)
        if abs(delta) > lim.max_incline_deg + TOLERANCE:
            raise RobotLimitError(
                f"incline: a step of {delta:g}° is larger than allowed; one command may change the pitch by "
                f"[{step[0]:g}°, {step[1]:g}°] (max_incline_deg)",
                command="incline",
                value=delta,
                allowed=step,
            )
        pitch = self.pitch_deg
        target = pitch + delta
        if not lim.min_pitch_deg - TOLERANCE <= target <= lim.max_pitch_deg + TOLERANCE:
            raise RobotLimitError(
                f"incline: {delta:+g}° from pitch {pitch:g}° would reach {target:g}°, outside the allowed pitch "
                f"range [{lim.min_pitch_deg:g}°, {lim.max_pitch_deg:g}°]",
                command="incline",
                value=delta,
                allowed=(lim.min_pitch_deg - pitch, lim.max_pitch_deg - pitch),
            )
        self._check_trajectory("incline", delta, self.motion.check_incline, self.motion.max_incline_deg())
        return delta

    def check_shake(self, distance_mm: float) -> float:
        """*distance_mm* as a float if a shake by it is allowed; else RobotLimitError."""
        lim = self.limits
        allowed = (lim.min_shake_mm, lim.max_shake_mm)
        if not _is_finite(distance_mm):
            raise RobotLimitError(
                f"shake: {distance_mm!r} is not a finite number of mm; allowed are [{allowed[0]:g}, {allowed[1]:g}] mm",
                command="shake",
                value=None,
                allowed=allowed,
            )
        distance = float(distance_mm)
        if not lim.min_shake_mm - TOLERANCE <= distance <= lim.max_shake_mm + TOLERANCE:
            raise RobotLimitError(
                f"shake: {distance:g} mm is outside the allowed range [{allowed[0]:g}, {allowed[1]:g}] mm",
                command="shake",
                value=distance,
                allowed=allowed,
            )
        self._check_trajectory("shake", distance, self.motion.check_shake, self.motion.max_shake_mm())
        return distance

    @staticmethod
    def _check_trajectory(command: str, value: float, check: Callable[[float], Any], largest: float) -> None:
        """RobotLimitError if the primitive's trajectory for *value* exceeds the arm's limits."""
        try:
            check(value)
        except MotionLimitError as error:
            raise RobotLimitError(f"{command}: {error}", command=command, value=value,
                                  allowed=(-largest if command == "incline" else 0.0, largest)) from None

    def _check_interval(self, command: str) -> None:
        interval = self.limits.min_interval_s
        if interval == 0 or self._last_end is None:
            return
        elapsed = self._clock() - self._last_end
        if elapsed < interval:
            raise RobotLimitError(
                f"{command}: sent {elapsed:.3g} s after the previous command ended; commands must be at least "
                f"{interval:g} s apart (at most {self.limits.max_rate_hz:g} per second)",
                command=command,
                value=None,
                allowed=(interval, math.inf),
            )

    def _check_open(self) -> None:
        if self._closed:
            raise RobotDisconnected(f"the robot {type(self).__name__} is closed")

    def _run(self, action: Callable[[float], None], value: float) -> None:
        try:
            action(value)
        finally:
            self._last_end = self._clock()

    # ------------------------------------------------------------------ implementation

    @abstractmethod
    def _incline(self, delta_deg: float) -> None:
        """Move the pitch by *delta_deg* (already checked against the limits)."""

    @abstractmethod
    def _shake(self, distance_mm: float) -> None:
        """Retract by *distance_mm* and return (already checked against the limits)."""

    @abstractmethod
    def _home(self, pitch_deg: float) -> None:
        """Go to pitch *pitch_deg* at a safe speed."""

    def _close(self) -> None:  # noqa: B027 - optional hook, not abstract
        """Release the hardware connection (nothing by default)."""
