"""Recording stand-ins for the objects pylibfranka and ur_rtde return once connected to an arm.

No arm is reachable from a test machine, so the tests replace the library's robot classes
(``pylibfranka.Robot``, ``rtde_control.RTDEControlInterface``, ``rtde_receive.RTDEReceiveInterface``) with
these, which have the same method names and arguments (``test_the_fakes_have_the_libraries_methods`` checks
the names against the installed libraries) and record every call. Everything else the drivers use
(``CartesianPose``, ``ControllerMode``, ``RealtimeConfig``) is the real library's. The fakes track perfectly:
the measured pose is the last commanded one, plus ``offset_m`` (a tracking error); a Franka fake with
``lag_s`` > 0 follows the commanded position as a first-order lag of that time constant, one 1 ms cycle per
state read (an arm whose controller smooths a shake).
"""

from __future__ import annotations

import datetime
from types import SimpleNamespace
from typing import ClassVar

import numpy as np

from powder_codesign.deploy import poses

#: The tool at the dispensing pose: tip at (0.5, 0, 0.3) m, the TCP's z axis (the tool) level along the base x.
LEVEL = np.array([[0.0, 0.0, 1.0, 0.5], [0.0, 1.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.3], [0.0, 0.0, 0.0, 1.0]])


def tilted(pitch_deg: float) -> np.ndarray:
    """LEVEL with the tool pitched by *pitch_deg* (tip down positive) about the tip."""
    out = LEVEL.copy()
    out[:3, :3] = poses.rotation(np.array([0.0, 1.0, 0.0]), np.radians(pitch_deg)) @ LEVEL[:3, :3]
    return out


class FakeErrors:
    """``pylibfranka.Errors``: false when there is none, its text names them."""

    def __init__(self, reflex: bool) -> None:
        self.reflex = reflex

    def __bool__(self) -> bool:
        return self.reflex

    def __str__(self) -> str:
        return "[cartesian_reflex]" if self.reflex else "[]"


class FakeDuration:
    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    def to_sec(self) -> float:
        return self.seconds


class FakeActiveControl:
    """``ActiveControlBase``: readOnce gives the state and the time since the last read; writeOnce records."""

    def __init__(self, robot: FakeFrankaRobot) -> None:
        self.robot = robot
        self.cycle = 0

    def readOnce(self):
        if self.robot.fail_at_cycle is not None and self.cycle == self.robot.fail_at_cycle:
            raise RuntimeError("cartesian_reflex: a reflex stopped the motion")
        period = 0.0 if self.cycle == 0 else self.robot.periods.get(self.cycle, 0.001)
        self.cycle += 1
        return self.robot.read_once(), FakeDuration(period)

    def writeOnce(self, command) -> None:
        if self.robot.finished:
            raise RuntimeError("writeOnce must not be called after the motion has finished.")
        self.robot.written.append((list(command.O_T_EE), bool(command.motion_finished)))
        self.robot.commanded = poses.pose_from_column_major(command.O_T_EE)
        self.robot.finished = bool(command.motion_finished)


class FakeFrankaRobot:
    """``pylibfranka.Robot`` after connecting: a state, set_EE, and a Cartesian pose stream."""

    instances: ClassVar[list[FakeFrankaRobot]] = []
    start_pose = LEVEL
    offset_m = (0.0, 0.0, 0.0)
    lag_s = 0.0

    def __init__(self, robot_ip_address: str, realtime_config=None) -> None:
        self.host, self.realtime_config = robot_ip_address, realtime_config
        self.commanded = type(self).start_pose.copy()
        self.position = self.commanded[:3, 3].copy()
        self.ee: list[float] | None = None
        self.written: list[tuple[list[float], bool]] = []
        self.controls: list[str] = []
        self.periods: dict[int, float] = {}
        self.fail_at_cycle: int | None = None
        self.finished = False
        self.errors = False
        type(self).instances.append(self)

    def read_once(self):
        blend = 1.0 if self.lag_s == 0 else 0.001 / (self.lag_s + 0.001)
        self.position += blend * (self.commanded[:3, 3] - self.position)
        measured = self.commanded.copy()
        measured[:3, 3] = self.position + self.offset_m
        return SimpleNamespace(O_T_EE=poses.pose_to_column_major(measured),
                               O_T_EE_c=poses.pose_to_column_major(self.commanded),
                               current_errors=FakeErrors(self.errors))

    def set_EE(self, NE_T_EE) -> None:
        self.ee = list(NE_T_EE)

    def start_cartesian_pose_control(self, control_type):
        self.controls.append(str(control_type))
        self.finished = False
        return FakeActiveControl(self)

    def stop(self) -> None:
        self.controls.append("stop")

    def automatic_error_recovery(self) -> None:
        self.controls.append("recovery")

    @property
    def streamed(self) -> list[np.ndarray]:
        """The poses written, as 4 × 4 matrices."""
        return [poses.pose_from_column_major(m) for m, _ in self.written]


class URState:
    """The arm behind the two RTDE interfaces: the TCP pose, stops, the safety check's answer."""

    def __init__(self, start: np.ndarray) -> None:
        self.pose = poses.pose_to_vector(start)
        self.offset_m = (0.0, 0.0, 0.0)
        self.calls: list[tuple] = []
        self.protective_stop = False
        self.emergency_stop = False
        self.safe = True


class FakeRTDEControl:
    """``rtde_control.RTDEControlInterface`` after connecting."""

    state: URState

    def __init__(self, hostname: str, frequency: float = -1.0, flags: int = 1, ur_cap_port: int = 50002,
                 rt_priority: int = 0) -> None:
        self.arm = type(self).state
        self.arm.calls.append(("control", hostname, frequency))

    def setTcp(self, tcp_offset):
        self.arm.calls.append(("setTcp", list(tcp_offset)))
        return True

    def isPoseWithinSafetyLimits(self, pose):
        self.arm.calls.append(("isPoseWithinSafetyLimits", list(pose)))
        return self.arm.safe

    def initPeriod(self):
        self.arm.calls.append(("initPeriod",))
        return datetime.timedelta(0)

    def waitPeriod(self, t_cycle_start) -> None:
        self.arm.calls.append(("waitPeriod",))

    def servoL(self, pose, speed, acceleration, time, lookahead_time, gain):
        self.arm.calls.append(("servoL", list(pose), speed, acceleration, time, lookahead_time, gain))
        self.arm.pose = list(pose)
        return True

    def servoStop(self, a: float = 10.0):
        self.arm.calls.append(("servoStop", a))
        return True

    def stopScript(self) -> None:
        self.arm.calls.append(("stopScript",))

    def disconnect(self) -> None:
        self.arm.calls.append(("disconnect",))


class FakeRTDEReceive:
    """``rtde_receive.RTDEReceiveInterface`` after connecting."""

    state: URState

    def __init__(self, hostname: str, frequency: float = -1.0, variables=(), verbose: bool = False,
                 use_upper_range_registers: bool = False, rt_priority: int = 0) -> None:
        self.arm = type(self).state
        self.arm.calls.append(("receive", hostname, frequency))

    def getActualTCPPose(self):
        pose = list(self.arm.pose)
        for i in range(3):
            pose[i] += self.arm.offset_m[i]
        return pose

    def isProtectiveStopped(self) -> bool:
        return self.arm.protective_stop

    def isEmergencyStopped(self) -> bool:
        return self.arm.emergency_stop

    def disconnect(self) -> None:
        self.arm.calls.append(("disconnect-receive",))


#: Library calls that move a UR arm: none may happen in a dry run or after a refused command.
UR_MOTION_CALLS = {"servoL", "servoStop"}


def ur_calls(state: URState, name: str) -> list[tuple]:
    return [c for c in state.calls if c[0] == name]
