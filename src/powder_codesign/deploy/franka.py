"""`FrankaRobot`: a Franka Research 3 driven through pylibfranka, Franka Robotics' own Python binding of
libfranka (``pip install 'powder-codesign[franka]'``; imported only when a FrankaRobot is made).

Each primitive is streamed as Cartesian poses of the end effector, one per 1 kHz control cycle, through
libfranka's external control loop: ``Robot.start_cartesian_pose_control`` returns the active control;
``readOnce()`` blocks until the robot's next state and gives the time since the previous one, ``writeOnce``
sends ``CartesianPose`` (``O_T_EE``, column-major, metres) and the last sample carries ``motion_finished``.
The pose commanded at elapsed time t is the twin's schedule at t (``motion.incline`` / ``motion.shake``
sampled at 1 ms), so the sample of a lost cycle is skipped, not replayed late; the stream starts from the
first cycle's commanded pose ``O_T_EE_c``, the plan applied relative to it. libfranka's active control does
not rate-limit or filter what is written: the robot receives exactly this trajectory, which the ``Robot``
base has checked against the FR3's limits (``MotionLimits``' defaults) beforehand.

The end-effector frame must be the tool's tip: give *tcp* (``NE_T_EE``, the tip in the nominal end-effector
frame configured in Desk) and the driver sets it with ``set_EE`` on connecting, or configure it in Desk.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from powder_codesign.deploy import poses
from powder_codesign.deploy.arm import ArmRobot, import_driver
from powder_codesign.deploy.robot import RobotDisconnected, RobotError, RobotLimits
from powder_codesign.deploy.trajectory import CartesianPlan
from powder_codesign.sim.motion import MotionConfig

#: libfranka's control period (s): one command per robot state, at 1 kHz.
PERIOD_S = 0.001
CONTROLLER_MODES = ("joint_impedance", "cartesian_impedance")
#: Largest distance (mm) and rotation (degrees) between the plan's start and the pose the stream starts from.
START_TOLERANCE_MM = 0.5
START_TOLERANCE_DEG = 0.2


class _Moved(Exception):
    """The commanded pose is not the plan's start."""


class FrankaRobot(ArmRobot):
    """A Franka Research 3 at *host* (the FCI address), holding the tool at the dispensing pose.

    :param tcp: the tool's tip in the nominal end-effector frame (a 4 × 4 pose or a translation in metres);
        ``None`` keeps the end-effector frame configured on the robot, which must then be the tip.
    :param controller_mode: libfranka's internal controller for the pose stream.
    :param realtime: ``True`` requires a real-time kernel (libfranka's ``kEnforce``), as Franka recommends.
    Other parameters: see :class:`~powder_codesign.deploy.arm.ArmRobot`.
    """

    name = "franka"

    def __init__(
        self,
        host: str,
        limits: RobotLimits | None = None,
        *,
        motion: MotionConfig | None = None,
        tcp: np.ndarray | Sequence[float] | None = None,
        tool_axis: Sequence[float] = (0.0, 0.0, 1.0),
        speed_factor: float = 1.0,
        controller_mode: str = "joint_impedance",
        realtime: bool = True,
        dry_run: bool = False,
        tracking_tolerance_mm: float = 1.0,
        tracking_tolerance_deg: float = 0.5,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if controller_mode not in CONTROLLER_MODES:
            raise ValueError(f"controller_mode: {controller_mode!r} is not allowed; use one of {CONTROLLER_MODES}")
        ne_t_ee = _tcp_pose(tcp)
        super().__init__(host, limits, motion or MotionConfig(), period_s=PERIOD_S, tool_axis=tool_axis,
                         speed_factor=speed_factor, dry_run=dry_run, tracking_tolerance_mm=tracking_tolerance_mm,
                         tracking_tolerance_deg=tracking_tolerance_deg, clock=clock)
        lib = import_driver("pylibfranka", "franka")
        self._lib = lib
        self._mode = lib.ControllerMode.JointImpedance if controller_mode == "joint_impedance" \
            else lib.ControllerMode.CartesianImpedance
        config = lib.RealtimeConfig.kEnforce if realtime else lib.RealtimeConfig.kIgnore
        try:
            self._robot: Any = lib.Robot(self.host, config)
            if ne_t_ee is not None:
                self._robot.set_EE(poses.pose_to_column_major(ne_t_ee))
        except Exception as exc:  # the library's NetworkException, IncompatibleVersion, RealtimeException...
            raise RobotDisconnected(f"franka: cannot connect to {self.host}: {exc}") from exc
        self._start()

    def _state(self) -> Any:
        try:
            state = self._robot.read_once()
        except Exception as exc:
            raise RobotDisconnected(f"franka: reading the state of {self.host} failed: {exc}") from exc
        if state.current_errors:
            raise RobotError(f"franka: the robot reports errors: {state.current_errors}")
        return state

    def _read_pose(self) -> np.ndarray:
        return poses.pose_from_column_major(self._state().O_T_EE)

    def _plan_start(self) -> np.ndarray:
        """The last commanded pose (``O_T_EE_c``): a pose stream must start there, or libfranka reports a
        discontinuity."""
        return poses.pose_from_column_major(self._state().O_T_EE_c)

    def _stream(self, plan: CartesianPlan) -> None:
        lib = self._lib
        moves = plan.moves()  # relative to the start: applied to where the stream really starts
        last = len(moves) - 1
        try:
            control = self._robot.start_cartesian_pose_control(self._mode)
            state, period = control.readOnce()  # the first cycle (period 0)
            here = poses.pose_from_column_major(state.O_T_EE_c)
            distance, angle = poses.pose_error(plan.start, here)
            if distance > START_TOLERANCE_MM or angle > START_TOLERANCE_DEG:
                stop = lib.CartesianPose(list(state.O_T_EE_c))
                stop.motion_finished = True
                control.writeOnce(stop)
                raise _Moved(f"franka: the arm moved {distance:.3g} mm and {angle:.3g}° before the {plan.command} "
                             "started; the stream was stopped where it is")
            commands = (here @ moves).transpose(0, 2, 1).reshape(len(moves), 16).tolist()  # column-major rows
            control.writeOnce(lib.CartesianPose(list(state.O_T_EE_c)))
            elapsed = period.to_sec()
            self._record(elapsed, state.O_T_EE[12:15])  # the translation of the column-major pose
            while True:
                state, period = control.readOnce()  # blocks until the next 1 kHz robot state
                elapsed += period.to_sec()
                self._record(elapsed, state.O_T_EE[12:15])  # the translation of the column-major pose
                k = min(max(round(elapsed / self.period_s) - 1, 0), last)  # the sample due now
                command = lib.CartesianPose(commands[k])
                command.motion_finished = k == last
                control.writeOnce(command)
                if k == last:
                    return
        except _Moved as exc:
            raise RobotError(str(exc)) from None
        except Exception as exc:  # ControlException (a reflex), NetworkException...
            raise RobotError(f"franka: the {plan.command} of {plan.value:g} was aborted by the robot: {exc}") from exc

    def _close(self) -> None:
        self._robot = None


def _tcp_pose(tcp: np.ndarray | Sequence[float] | None) -> np.ndarray | None:
    """NE_T_EE from a 4 × 4 pose or a translation (metres)."""
    if tcp is None:
        return None
    m = np.asarray(tcp, dtype=float)
    if m.shape == (3,) and np.all(np.isfinite(m)):
        return poses.translation(m)
    if m.shape == (4, 4) and np.all(np.isfinite(m)) and np.allclose(m[3], [0, 0, 0, 1]) \
            and np.allclose(m[:3, :3].T @ m[:3, :3], np.eye(3), atol=1e-6):
        return m
    raise ValueError(f"tcp: {tcp!r} must be a translation [x, y, z] in metres or a 4 × 4 rigid pose")
