"""What an arm executed during a shake: the peaks of its measured trajectory against the commanded ones.

The twin moves the tool exactly as commanded (a 3 mm cycloid in 0.05 s each way peaks at 7.5 m/s²). A real
arm's controller tracks the stream with a lag and smooths it (a UR's servo lookahead, an impedance
controller's bandwidth), so the powder may feel a smaller acceleration than was commanded. The shake's
effect on the powder hinges on that peak: a bed slides in the tool when Γ = a/g exceeds its wall friction,
and under the commanded Γ 0.76 a full spike ring's load goes over its spikes, under Γ 0.38 the ring is a dam
(docs/sim.md, "The design effects"). So the shake's acceleration is a bench quantity, measured here from the
arm's own pose readings (``powder-codesign shake-test``), and the twin's shake timing (``MotionConfig``'s
``retract_time`` / ``return_time``) can be set to the bench's.

The measured positions are resampled onto the control period and differentiated by a Savitzky–Golay filter
(cubic over about :data:`SMOOTHING_S`): it passes a 0.05 s cycloid's acceleration within a few per cent and
removes the encoders' quantisation noise, which a plain second difference at 1 kHz would amplify a million
times.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from powder_codesign.sim.config import GRAVITY

#: Width of the smoothing window (s).
SMOOTHING_S = 0.011
#: The filter's polynomial order.
POLYORDER = 3


@dataclass(frozen=True)
class ExecutedShake:
    """The measured trajectory of one shake along the tool axis, beside what was commanded.

    :param samples: measured poses used.
    :param period_s: the control period they were resampled to.
    :param commanded_distance_mm: the commanded retraction.
    :param distance_mm: the largest measured retraction from the start along the tool axis.
    :param commanded_peak_speed_m_s: the commanded cycloid's peak speed.
    :param commanded_peak_acceleration_m_s2: the commanded cycloid's peak acceleration.
    :param peak_speed_m_s: the measured peak speed along the tool axis (the filter's attenuation removed).
    :param peak_acceleration_m_s2: the measured peak acceleration along the tool axis (likewise).
    """

    samples: int
    period_s: float
    commanded_distance_mm: float
    distance_mm: float
    commanded_peak_speed_m_s: float
    commanded_peak_acceleration_m_s2: float
    peak_speed_m_s: float
    peak_acceleration_m_s2: float

    @property
    def gamma(self) -> float:
        """The measured peak acceleration in units of gravity."""
        return self.peak_acceleration_m_s2 / (GRAVITY / 1000.0)  # GRAVITY is in mm/s²

    @property
    def tracking_ratio(self) -> float:
        """Measured over commanded peak acceleration (1: the arm executed the twin's shake)."""
        return self.peak_acceleration_m_s2 / self.commanded_peak_acceleration_m_s2

    def twin_shake_time_s(self) -> float:
        """The retraction (and return) time at which the twin's cycloid of the commanded distance peaks at the
        measured acceleration (a = 2π d / T²): the ``MotionConfig`` timing that gives the twin this bench's Γ."""
        return math.sqrt(2.0 * math.pi * self.commanded_distance_mm / 1000.0 / self.peak_acceleration_m_s2)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self) | {"gamma": self.gamma, "tracking_ratio": self.tracking_ratio,
                               "twin_shake_time_s": self.twin_shake_time_s()}


def executed_shake(times_s: np.ndarray, positions_m: np.ndarray, commanded_times_s: np.ndarray,
                   commanded_positions_m: np.ndarray, axis: np.ndarray, period_s: float,
                   commanded_peak_speed_m_s: float, commanded_peak_acceleration_m_s2: float) -> ExecutedShake:
    """The peaks of a shake from the arm's measured tool-tip *positions_m* (n × 3, base frame, metres) at
    *times_s* (s after the shake started, increasing), against the commanded positions at their times,
    projected on the tool *axis* (unit, base frame); the commanded cycloid's exact peaks are given.

    Both trajectories go through the same filter, and the measured peaks are the commanded cycloid's exact
    peaks scaled by measured / commanded of the filtered ones: the filter's own attenuation (5 % for a 0.05 s
    cycloid at 1 kHz, more at a CB3's 125 Hz) cancels, so an arm that tracks perfectly measures exactly what
    was commanded."""
    measured = _along(times_s, positions_m, axis, period_s, "times_s", "positions_m")
    commanded = _along(commanded_times_s, commanded_positions_m, axis, period_s, "commanded_times_s",
                       "commanded_positions_m")
    end = max(measured[0][-1], commanded[0][-1])
    grid = np.arange(0.0, end + 0.5 * period_s, period_s)
    window = max(POLYORDER + 2, 2 * round(SMOOTHING_S / period_s / 2) + 1)
    if len(grid) < window:
        raise ValueError(f"times_s: the shake lasts {end:g} s, less than the {window} samples the filter needs at "
                         f"a {period_s:g} s period")
    from scipy.signal import savgol_filter

    def peaks(track: tuple[np.ndarray, np.ndarray]) -> tuple[float, float, float]:
        x = np.interp(grid, *track)
        speed = savgol_filter(x, window, POLYORDER, deriv=1, delta=period_s, mode="interp")
        accel = savgol_filter(x, window, POLYORDER, deriv=2, delta=period_s, mode="interp")
        return float(np.max(np.abs(x))), float(np.max(np.abs(speed))), float(np.max(np.abs(accel)))

    distance, speed, accel = peaks(measured)
    c_distance, c_speed, c_accel = peaks(commanded)
    v, a = float(commanded_peak_speed_m_s), float(commanded_peak_acceleration_m_s2)
    return ExecutedShake(len(measured[0]), float(period_s), 1000.0 * c_distance, 1000.0 * distance, v, a,
                         speed / c_speed * v, accel / c_accel * a)


def _along(times_s: np.ndarray, positions_m: np.ndarray, axis: np.ndarray, period_s: float, times_name: str,
           positions_name: str) -> tuple[np.ndarray, np.ndarray]:
    """(times, displacement along *axis* from the first position), checked."""
    times = np.asarray(times_s, dtype=float)
    positions = np.asarray(positions_m, dtype=float)
    if positions.ndim != 2 or positions.shape[1] != 3 or len(times) != len(positions):
        raise ValueError(f"{positions_name}: shape {positions.shape} must be (n, 3) with n = len({times_name}) = "
                         f"{len(times)}")
    if not period_s > 0:
        raise ValueError(f"period_s: {period_s!r} must be a positive number of seconds")
    if len(times) < 2 or np.any(np.diff(times) <= 0) or not np.all(np.isfinite(positions)):
        raise ValueError(f"{times_name}: {len(times)} samples; at least 2, at increasing times, with finite "
                         "positions are needed")
    return times, (positions - positions[0]) @ np.asarray(axis, dtype=float)
