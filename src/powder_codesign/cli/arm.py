"""The real-arm options ``deploy`` and ``shake-test`` share, and opening the arm they name."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from powder_codesign.cli.common import Bounded

#: ``--tool-axis`` choices: the tool's axis (handle to tip) in the TCP frame.
TOOL_AXIS_CHOICES = ["x", "y", "z", "-x", "-y", "-z"]


def arm_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """``--speed-factor``, ``--tcp-mm``, ``--tool-axis`` and ``--arm-limits`` (each ``None`` when not given)."""
    for option in reversed((
        click.option("--speed-factor", type=Bounded(0, 1, low_open=True), default=None,
                     help="Real arm: every primitive's durations are divided by this (default 1: the twin's "
                          "timing); use e.g. 0.1 for the first runs."),
        click.option("--tcp-mm", default=None, metavar="X,Y,Z",
                     help="Real arm: the tool tip in the nominal end-effector frame (Franka) or the flange frame "
                          "(UR), mm (default: the frame configured on the robot, which must then be the tip)."),
        click.option("--tool-axis", type=click.Choice(TOOL_AXIS_CHOICES), default=None,
                     help="Real arm: the tool's axis (handle to tip) in the TCP frame (default z)."),
        click.option("--arm-limits", type=click.Path(dir_okay=False, exists=True, path_type=Path), default=None,
                     help="Real arm: a YAML/JSON file of MotionLimits fields replacing the arm's default speed, "
                          "acceleration and jerk limits."),
    )):
        command = option(command)
    return command


def robot_spec(text: str) -> tuple[str, str | None]:
    """``("sim", None)`` or a real arm's kind and host, from ``--robot``."""
    from powder_codesign.deploy.arms import parse_robot

    try:
        return parse_robot(text)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--robot") from None


def tcp_mm(text: str | None) -> tuple[float, float, float] | None:
    """``--tcp-mm`` as three numbers (mm), or ``None``."""
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.replace(",", " ").split())
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise click.BadParameter(f"{text!r} must be three numbers X,Y,Z in mm (e.g. 0,0,120)", param_hint="--tcp-mm")
    return values  # type: ignore[return-value]


def open_real_arm(arm: str, host: str, *, speed_factor: float | None, tcp: str | None, tool_axis: str | None,
                  arm_limits: Path | None, dry_run: bool = False) -> Any:
    """Connect to the arm the options name (``ArmRobot``, a context manager); a bad option or a failed
    connection is a usage error (exit 2) with the driver's one-line reason."""
    from powder_codesign.deploy.arms import open_arm, read_limits
    from powder_codesign.deploy.robot import RobotError

    offset = tcp_mm(tcp)
    try:
        limits = read_limits(arm_limits) if arm_limits is not None else None
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--arm-limits") from None
    try:
        return open_arm(arm, host, limits=limits, tcp_mm=offset, tool_axis=tool_axis or "z",
                        speed_factor=speed_factor or 1.0, dry_run=dry_run)
    except (RobotError, ValueError) as exc:
        raise click.UsageError(str(exc)) from None
