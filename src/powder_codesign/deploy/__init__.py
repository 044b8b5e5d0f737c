"""Deployment on the real set-up: the balance (Sartorius SBI driver and a simulated balance)."""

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
from powder_codesign.deploy.sartorius import SartoriusBalance, SartoriusConfig
from powder_codesign.deploy.sim_balance import SimulatedSartorius

__all__ = [
    "Balance",
    "BalanceDeviceError",
    "BalanceDisconnected",
    "BalanceError",
    "BalanceOverload",
    "BalanceProtocolError",
    "BalanceTimeout",
    "Reading",
    "SartoriusBalance",
    "SartoriusConfig",
    "SimulatedSartorius",
]
