"""Deployment on the real set-up: the balance (Sartorius SBI driver and a simulated balance) and the robot
(interface with safety limits and the simulated digital twin)."""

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
]
