"""Tool motion primitives as per-substep schedules (pitch and shift along the tool axis, with their
first and second derivatives): incline, shake, hold."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from powder_codesign.sim import kernels as K


@dataclass(frozen=True)
class MotionConfig:
    """Timing of the primitives.

    :param incline_time: duration of one incline (s).
    :param retract_time: duration of the shake's retraction (s).
    :param return_time: duration of the shake's quick return (s): a tap, peak acceleration
        (A/2)(π/T)² ≈ 31 g at the full 3 mm. Measured with the calibrated library (50 mg, sets 0 and 3),
        10 maximal steps (3°, 3 mm) dispense 40–42, 31–32, 30–38 and 28–34 mg of sand, salt, sugar and
        semolina with 0.03/0.007 s, so every in-distribution powder can reach a 15 mg dose (SPEC §3).
        With the first, cohesive library: 30–34, 40–41, 26 and 18–20 mg, while 0.03/0.01 s gave semolina
        only 9 mg and 0.05/0.015 s only 2 mg.
    :param settle_time: longest wait for the powder to come to rest after a step (s).
    """

    incline_time: float = 0.1
    retract_time: float = 0.03
    return_time: float = 0.007
    settle_time: float = 0.3


def _cosine_ramp(n: int, dt: float, start: float, end: float) -> np.ndarray:
    """Values, rates and accelerations of a half-cosine ramp from *start* to *end* over *n* substeps."""
    duration = n * dt
    t = (np.arange(n) + 1) * dt
    phase = np.pi * t / duration
    half = 0.5 * (end - start)
    value = start + half * (1 - np.cos(phase))
    rate = half * np.pi / duration * np.sin(phase)
    accel = half * (np.pi / duration) ** 2 * np.cos(phase)
    return np.stack([value, rate, accel], axis=1)


def _schedule(n: int) -> np.ndarray:
    return np.zeros((n, 6))


def incline(theta_from: float, theta_to: float, duration: float, dt: float) -> np.ndarray:
    """Pitch from *theta_from* to *theta_to* (rad) about the tip."""
    n = max(1, round(duration / dt))
    sched = _schedule(n)
    sched[:, [K.THETA, K.OMEGA, K.ALPHA]] = _cosine_ramp(n, dt, theta_from, theta_to)
    return sched


def shake(theta: float, distance: float, retract_time: float, return_time: float, dt: float) -> np.ndarray:
    """Retract by *distance* mm along the tool axis, then return quickly, at pitch *theta*."""
    n1, n2 = max(1, round(retract_time / dt)), max(1, round(return_time / dt))
    sched = _schedule(n1 + n2)
    sched[:, K.THETA] = theta
    cols = [K.SHIFT, K.SHIFT_V, K.SHIFT_A]
    sched[:n1, cols] = _cosine_ramp(n1, dt, 0.0, -distance)
    sched[n1:, cols] = _cosine_ramp(n2, dt, -distance, 0.0)
    return sched


def hold(theta: float, duration: float, dt: float) -> np.ndarray:
    """Stay at pitch *theta*."""
    sched = _schedule(max(1, round(duration / dt)))
    sched[:, K.THETA] = theta
    return sched
