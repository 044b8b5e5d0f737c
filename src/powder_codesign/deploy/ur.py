"""`URRobot`: a Universal Robots arm (e-Series or CB3) driven through ur_rtde (SDU Robotics' RTDE client;
``pip install 'powder-codesign[ur]'``; imported only when a URRobot is made).

Each primitive is streamed as tool-centre-point poses ``[x, y, z, rx, ry, rz]`` (metres, rotation vector in
radians, base frame) with ``servoL`` once per control period (500 Hz on e-Series, 125 Hz on CB3), each call
framed by ``initPeriod()`` / ``waitPeriod()``; the last pose is held for the servo's lookahead time and then
``servoStop``. The poses are the twin's schedule sampled at that period. ``servoL``'s own speed and
acceleration arguments are unused by the controller (ur_rtde's documentation), so the limits are enforced
before streaming: by the ``Robot`` base against ``UR_LIMITS`` (or the limits given), and by the controller's
``isPoseWithinSafetyLimits`` for the move's extreme poses. ``setTcp`` puts the tool centre point at the tip.

The servo filter (``lookahead_time`` ≥ 0.03 s, ``gain`` ≤ 2000) smooths what it tracks: over a 0.05 s shake
the arm lags the stream, so the measured pose after each primitive is checked and reported.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from powder_codesign.deploy import poses
from powder_codesign.deploy.arm import ArmRobot, import_driver
from powder_codesign.deploy.robot import RobotDisconnected, RobotError, RobotLimitError, RobotLimits
from powder_codesign.deploy.trajectory import CartesianPlan
from powder_codesign.sim.motion import MotionConfig, MotionLimits

#: A UR's limits at the tool centre point. Universal Robots publish the speeds, not Cartesian accelerations
#: or jerks (their own ROS description: "Acceleration limits are not publicly available"), so those are
#: conservative choices of ours; measure on the bench before raising them (docs/deploy.md).
UR_LIMITS = MotionLimits(
    max_speed_m_s=1.0,  # "typical TCP speed 1 m/s" (UR3e/UR5e/UR10e technical specifications)
    max_acceleration_m_s2=1.2,  # the default tool acceleration of movel (URScript) and of ur_rtde's moveL
    max_jerk_m_s3=120.0,  # ours: the acceleration limit reached in 10 ms
    max_angular_speed_rad_s=math.pi,  # 180°/s, the joints' maximum speed (UR5e user manual)
    max_angular_acceleration_rad_s2=1.4,  # the default joint acceleration of movej (URScript), ur_rtde's moveJ
    max_angular_jerk_rad_s3=140.0,  # ours: the acceleration limit reached in 10 ms
)
#: The servo's parameter ranges (URScript servoj / ur_rtde servoL).
LOOKAHEAD_RANGE = (0.03, 0.2)
GAIN_RANGE = (100.0, 2000.0)
FREQUENCIES = (125.0, 500.0)


class URRobot(ArmRobot):
    """A Universal Robots arm at *host*, holding the tool at the dispensing pose.

    :param tcp_offset: the tip in the flange frame, ``[x, y, z, rx, ry, rz]`` (m, rad) or a translation
        ``[x, y, z]`` (m), set with ``setTcp``; ``None`` keeps the installation's active TCP.
    :param frequency: the RTDE control frequency, 500 Hz (e-Series) or 125 Hz (CB3).
    :param lookahead_time, gain: the servo's smoothing (s) and proportional gain.
    Other parameters: see :class:`~powder_codesign.deploy.arm.ArmRobot`; *motion*'s limits default to
    :data:`UR_LIMITS`.
    """

    name = "ur"

    def __init__(
        self,
        host: str,
        limits: RobotLimits | None = None,
        *,
        motion: MotionConfig | None = None,
        tcp_offset: Sequence[float] | None = None,
        tool_axis: Sequence[float] = (0.0, 0.0, 1.0),
        speed_factor: float = 1.0,
        frequency: float = 500.0,
        lookahead_time: float = 0.03,
        gain: float = 2000.0,
        dry_run: bool = False,
        tracking_tolerance_mm: float = 1.0,
        tracking_tolerance_deg: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if frequency not in FREQUENCIES:
            raise ValueError(f"frequency: {frequency!r} is not allowed; use 500 (e-Series) or 125 (CB3) Hz")
        _in_range("lookahead_time", lookahead_time, LOOKAHEAD_RANGE)
        _in_range("gain", gain, GAIN_RANGE)
        offset = _tcp_offset(tcp_offset)
        super().__init__(host, limits, motion or MotionConfig(limits=UR_LIMITS), period_s=1.0 / frequency,
                         tool_axis=tool_axis, speed_factor=speed_factor, dry_run=dry_run,
                         tracking_tolerance_mm=tracking_tolerance_mm, tracking_tolerance_deg=tracking_tolerance_deg,
                         clock=clock)
        self.frequency = float(frequency)
        self.lookahead_time = float(lookahead_time)
        self.gain = float(gain)
        control = import_driver("rtde_control", "ur")
        receive = import_driver("rtde_receive", "ur")
        try:
            self._receive: Any = receive.RTDEReceiveInterface(self.host, self.frequency)
            self._control: Any = control.RTDEControlInterface(self.host, self.frequency)
            if offset is not None and not self._control.setTcp(offset):
                raise RobotError(f"setTcp({offset}) was refused")
        except Exception as exc:  # RuntimeError from the library: no connection, not in remote control...
            raise RobotDisconnected(f"ur: cannot connect to {self.host}: {exc}") from exc
        try:
            self._check_stops()
        except RobotError:
            self._close()
            raise
        self._start()

    def _check_stops(self) -> None:
        if self._receive.isEmergencyStopped():
            raise RobotError("ur: the robot is emergency-stopped; release the stop and power it on again")
        if self._receive.isProtectiveStopped():
            raise RobotError("ur: the robot is protective-stopped; unlock it on the teach pendant")

    def _read_pose(self) -> np.ndarray:
        try:
            return poses.pose_from_vector(self._receive.getActualTCPPose())
        except ValueError as exc:
            raise RobotDisconnected(f"ur: no valid TCP pose from {self.host}: {exc}") from exc

    def _stream(self, plan: CartesianPlan) -> None:
        targets = [poses.pose_to_vector(p) for p in plan.poses]
        far = targets[int(np.argmax(np.linalg.norm(plan.poses[:, :3, 3] - plan.start[:3, 3], axis=1)))]
        for target in {tuple(far), tuple(targets[-1])}:
            if not self._control.isPoseWithinSafetyLimits(list(target)):
                raise RobotLimitError(
                    f"{plan.command}: the pose {list(target)} is outside the robot's safety limits (safety planes, "
                    "tool orientation or reach: isPoseWithinSafetyLimits); nothing was commanded",
                    command=plan.command, value=plan.value, allowed=(math.nan, math.nan))
        self._check_stops()
        lim = self.motion.limits
        hold = math.ceil((self.lookahead_time + 0.05) / self.period_s)
        c = self._control
        try:
            self._record(0.0, self._receive.getActualTCPPose()[:3])  # [x, y, z, rx, ry, rz]: the position
            for k, target in enumerate(targets + [targets[-1]] * hold):
                start = c.initPeriod()
                if not c.servoL(target, lim.max_speed_m_s, lim.max_acceleration_m_s2, self.period_s,
                                self.lookahead_time, self.gain):
                    raise RobotError(f"servoL({target}) was refused")
                c.waitPeriod(start)
                self._record((k + 1) * self.period_s, self._receive.getActualTCPPose()[:3])
        except Exception as exc:
            c.servoStop(lim.max_acceleration_m_s2)
            raise RobotError(f"ur: the {plan.command} of {plan.value:g} was aborted: {exc}") from exc
        c.servoStop(lim.max_acceleration_m_s2)

    def _close(self) -> None:
        for step in (self._control.stopScript, self._control.disconnect, self._receive.disconnect):
            with contextlib.suppress(Exception):  # closing: the connection may already be gone
                step()


def _in_range(field: str, value: Any, allowed: tuple[float, float]) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not allowed[0] <= value <= allowed[1]:
        raise ValueError(f"{field}: {value!r} is not allowed; it must be in [{allowed[0]:g}, {allowed[1]:g}]")


def _tcp_offset(tcp: Sequence[float] | None) -> list[float] | None:
    """A UR pose for ``setTcp`` from ``[x, y, z]`` or ``[x, y, z, rx, ry, rz]`` (m, rad)."""
    if tcp is None:
        return None
    values = np.asarray(tcp, dtype=float)
    if values.shape not in ((3,), (6,)) or not np.all(np.isfinite(values)):
        raise ValueError(f"tcp_offset: {tcp!r} must be [x, y, z] (m) or [x, y, z, rx, ry, rz] (m, rad)")
    return [float(v) for v in np.concatenate([values, np.zeros(6 - len(values))])]
