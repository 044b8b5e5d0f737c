"""``powder-codesign shake-test``: what a real arm executes of the twin's shake (issue 29, question d)."""

from __future__ import annotations

import statistics
from typing import Any

import click

from powder_codesign.cli.arm import arm_options, open_real_arm, robot_spec
from powder_codesign.cli.common import JSON_OPTION, Bounded, count, emit, progress


@click.command("shake-test")
@click.option("--robot", "robot_text", required=True, metavar="franka:HOST|ur:HOST",
              help="The real arm: 'franka:HOST' (a Franka Research 3 at its FCI address) or 'ur:HOST' (a Universal "
                   "Robots arm).")
@click.option("--distance-mm", type=Bounded(0, low_open=True), default=3.0, show_default=True,
              help="The shake's retraction (mm): the twin's largest shake is 3.")
@click.option("--repeats", type=count(100), default=3, show_default=True, help="Shakes measured.")
@arm_options
@JSON_OPTION
def shake_test_command(robot_text: str, distance_mm: float, repeats: int, speed_factor: float | None,
                       tcp_mm: str | None, tool_axis: str | None, arm_limits, as_json: bool) -> int:
    """Measure the shake a real arm executes: peak acceleration and Γ from its own pose readings, against the twin's.

    The arm must hold the tool at the dispensing pose (any pitch in the allowed range; powder is not needed).
    Each shake is the twin's (retract along the tool axis, return), streamed as ``deploy`` streams it; the arm's
    measured pose at every control cycle gives the executed retraction, peak speed and peak acceleration. The
    median Γ and the shake time at which the twin's cycloid of the same distance reaches it are printed: the
    twin's design effects hinge on Γ (docs/sim.md, "The design effects"), so this is how a bench gives the twin
    its own shake."""
    arm, host = robot_spec(robot_text)
    if arm == "sim":
        raise click.BadParameter("the twin executes its shake exactly; measure a real arm (franka:HOST or ur:HOST)",
                                 param_hint="--robot")
    from powder_codesign.deploy.robot import RobotError

    shakes = []
    with open_real_arm(arm, host, speed_factor=speed_factor, tcp=tcp_mm, tool_axis=tool_axis,
                       arm_limits=arm_limits) as robot:
        progress(f"shake test: {arm} {host}, {repeats} shakes of {distance_mm:g} mm at pitch "
                 f"{robot.pitch_deg:.2f}° (speed factor {speed_factor or 1.0:g})")
        for k in range(repeats):
            try:
                robot.shake(distance_mm)
            except RobotError as exc:
                raise click.ClickException(str(exc)) from None
            executed = robot.last_report.executed if robot.last_report else None
            if executed is None:
                raise click.ClickException(f"{arm}: the driver recorded no poses during the shake")
            shakes.append(executed.to_dict())
            progress(f"shake {k + 1}/{repeats}: " + shake_line(shakes[-1]))
    median = {key: statistics.median(s[key] for s in shakes)
              for key in ("distance_mm", "peak_speed_m_s", "peak_acceleration_m_s2", "gamma", "tracking_ratio",
                          "twin_shake_time_s")}
    report = {"robot": arm, "host": host, "distance_mm": distance_mm, "speed_factor": speed_factor or 1.0,
              "commanded": {k: shakes[0][k] for k in ("commanded_distance_mm", "commanded_peak_speed_m_s",
                                                       "commanded_peak_acceleration_m_s2")},
              "shakes": shakes, "median": median}
    emit(report, as_json, summary_text)
    return 0


def shake_line(s: dict[str, Any]) -> str:
    """One shake: commanded against executed."""
    return (f"commanded {s['commanded_distance_mm']:.2f} mm, {s['commanded_peak_acceleration_m_s2']:.3g} m/s²; "
            f"executed {s['distance_mm']:.2f} mm, {s['peak_speed_m_s']:.3g} m/s, "
            f"{s['peak_acceleration_m_s2']:.3g} m/s² (Γ {s['gamma']:.2f}, {100 * s['tracking_ratio']:.0f} % of the "
            "commanded)")


def summary_text(r: dict[str, Any]) -> str:
    m, c = r["median"], r["commanded"]
    return (f"{r['robot']} {r['host']}: median of {len(r['shakes'])} shakes of {r['distance_mm']:g} mm: executed "
            f"{m['peak_acceleration_m_s2']:.3g} m/s² (Γ {m['gamma']:.2f}) of the commanded "
            f"{c['commanded_peak_acceleration_m_s2']:.3g} m/s², retraction {m['distance_mm']:.2f} mm. The twin's "
            f"cycloid reaches this Γ with a shake time of {m['twin_shake_time_s']:.4f} s each way (MotionConfig "
            "retract_time / return_time; scripts/design_effects.py --shake-time).")
