"""The arm drivers' tests need the ``franka`` and ``ur`` extras (pylibfranka, ur_rtde); where those are missing
they skip. So that a skip is never silent (issue 31), the session ends with one line counting them, and with
``POWDER_CODESIGN_REQUIRE_ARM_DRIVERS`` such a skip is a failure: ``1`` always, ``auto`` where the dev extras
install them (Linux x86-64, Python < 3.13: the markers in pyproject.toml), ``0`` or unset never. CI
(``.ci/run``) sets ``auto``."""

from __future__ import annotations

import os
import platform
import sys
from typing import Any

ENV = "POWDER_CODESIGN_REQUIRE_ARM_DRIVERS"
#: What the drivers' skips say (tests/deploy/conftest.py, test_franka.py, test_ur.py).
MARK = "extra ("


def wheels_exist() -> bool:
    """Whether ``pip install -e .[dev]`` installs both drivers here (pyproject.toml's markers)."""
    return sys.platform == "linux" and platform.machine() == "x86_64" and sys.version_info < (3, 13)


def required() -> bool:
    """Whether a missing driver must fail the session (the environment variable)."""
    value = os.environ.get(ENV, "0").strip().lower()
    if value not in ("0", "1", "auto", ""):
        raise ValueError(f"{ENV}: {value!r} is not allowed; use 0, 1 or auto")
    return value == "1" or (value == "auto" and wheels_exist())


def is_driver_skip(report: Any) -> bool:
    """A test or module skipped because an arm driver's extra is not installed."""
    if not report.skipped or not isinstance(report.longrepr, tuple):
        return False
    return MARK in str(report.longrepr[-1]) and "is not installed" in str(report.longrepr[-1])


def fail_if_required(report: Any) -> None:
    """Turn a driver skip into a failure when the drivers are required."""
    if is_driver_skip(report) and required():
        reason = str(report.longrepr[-1])
        report.outcome = "failed"
        report.longrepr = f"{reason}, but {ENV}={os.environ.get(ENV)} requires the arm drivers here"


def summary_line(stats: dict[str, list[Any]]) -> str:
    """One line: how many arm-driver tests ran and how many skipped for a missing extra."""
    ran = sum(1 for key in ("passed", "failed") for r in stats.get(key, ())
              if getattr(r, "when", "call") == "call" and _is_driver_test(r.nodeid))
    skipped = sum(1 for r in stats.get("skipped", ()) if is_driver_skip(r))
    state = "required" if required() else "not required"
    return (f"arm-driver tests (franka, ur extras; {state}, {ENV}): {ran} ran, {skipped} skipped for a missing "
            f"extra")


def _is_driver_test(nodeid: str) -> bool:
    return any(name in nodeid for name in ("tests/deploy/test_franka.py", "tests/deploy/test_ur.py",
                                           "tests/deploy/test_deploy_arm_cli.py"))
