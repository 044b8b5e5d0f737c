"""Deployment on the real set-up: the balance (Sartorius SBI driver and a simulated balance), the robot
(interface with safety limits and the simulated digital twin), the exported ONNX policy and the closed loop."""

from powder_codesign.deploy.balance import (
    Balance,
    BalanceDeviceError,
    BalanceDisconnected,
    BalanceError,
    BalanceOverload,
    BalanceProtocolError,
    BalanceTimeout,
    Reading,
)
from powder_codesign.deploy.loop import DoseAborted, DoseResult, StepRecord, dispense, read_log
from powder_codesign.deploy.onnx_export import export_policy
from powder_codesign.deploy.onnx_policy import OnnxPolicy, PolicyFileError, PolicyScaling, PolicySidecar, PolicyStep
from powder_codesign.deploy.robot import Robot, RobotDisconnected, RobotError, RobotLimitError, RobotLimits
from powder_codesign.deploy.sartorius import SartoriusBalance, SartoriusConfig
from powder_codesign.deploy.sim_balance import SimulatedSartorius
from powder_codesign.deploy.sim_robot import SimulatedRobot

__all__ = [
    "Balance",
    "BalanceDeviceError",
    "BalanceDisconnected",
    "BalanceError",
    "BalanceOverload",
    "BalanceProtocolError",
    "BalanceTimeout",
    "DoseAborted",
    "DoseResult",
    "OnnxPolicy",
    "PolicyFileError",
    "PolicyScaling",
    "PolicySidecar",
    "PolicyStep",
    "Reading",
    "Robot",
    "RobotDisconnected",
    "RobotError",
    "RobotLimitError",
    "RobotLimits",
    "SartoriusBalance",
    "SartoriusConfig",
    "SimulatedRobot",
    "SimulatedSartorius",
    "StepRecord",
    "dispense",
    "export_policy",
    "read_log",
]
