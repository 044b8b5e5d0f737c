"""``powder-codesign export-policy`` and ``powder-codesign deploy`` (SPEC §7)."""

from __future__ import annotations

import contextlib
from dataclasses import asdict
from pathlib import Path
from typing import Any

import click

from powder_codesign.cli.arm import arm_options, open_real_arm, robot_spec
from powder_codesign.cli.common import (
    JSON_OPTION,
    SEED,
    Bounded,
    count,
    design_options,
    emit,
    fidelity_option,
    powder_options,
    progress,
    resolve_design,
    resolve_powder,
)
from powder_codesign.deploy.balance import BalanceError
from powder_codesign.deploy.sartorius import PARITIES, SartoriusConfig
from powder_codesign.env.task import DEFAULT_TARGET_MG
from powder_codesign.utils import checks

#: The empty vial on the simulated balance's pan (mg); tared before the dose.
VIAL_MG = 12_000.0


@click.command("export-policy")
@click.option("--run", "run_folder", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Folder of a trained run (<root>/<key>/seed-<n>).")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="The ONNX file to write (FILE.onnx); its sidecar FILE.onnx.json goes beside it.")
@click.option("--opset", type=count(20, 17), default=17, show_default=True, help="ONNX opset.")
@JSON_OPTION
def export_policy_command(run_folder: Path, out: Path, opset: int, as_json: bool) -> None:
    """Export a trained policy's deterministic action to ONNX, checked against PyTorch."""
    from powder_codesign.deploy.onnx_export import export_policy
    from powder_codesign.train import TrainingRun

    if out.suffix != ".onnx":
        raise click.BadParameter(f"{str(out)!r} must end in .onnx", param_hint="--out")
    run = TrainingRun.from_folder(run_folder, "--run")
    progress(f"exporting {run_folder} to {out}")
    sidecar = export_policy(run, out, opset=opset)
    result = {"onnx": str(out), "sidecar": str(out) + ".json", "design": sidecar.design_key,
              "run": sidecar.run_folder, "episodes": sidecar.run_state.get("episodes"), "opset": sidecar.opset,
              "max_abs_diff": sidecar.check["max_abs_diff"], "scaling": sidecar.to_dict()["scaling"]}
    emit(result, as_json, lambda r: f"{r['onnx']} (+ {Path(r['sidecar']).name}): design {r['design']}, "
                                    f"{r['episodes']} episodes, opset {r['opset']}, "
                                    f"max |ONNX − torch| {r['max_abs_diff']:.2g}")


def _balance_spec(text: str) -> str | None:
    """``None`` for the simulated balance, else the serial port of ``serial:PORT``."""
    if text == "sim":
        return None
    if text.startswith("serial:") and text[len("serial:"):].strip():
        return text[len("serial:"):].strip()
    raise click.BadParameter(f"{text!r} is not allowed; use 'sim' or 'serial:PORT' (e.g. serial:/dev/ttyUSB0)",
                             param_hint="--balance")


def _step_line(r: dict[str, Any]) -> str:
    return (f"step {r['step']:2d}  reading {r['reading_mg']:8.2f} mg{'' if r['stable'] else ' (unstable)'}  "
            f"pitch {r['pitch_deg']:5.2f}°  action ({r['action_incline']:+.3f}, {r['action_shake']:+.3f})  "
            f"incline {r['incline_deg']:+.2f}°  shake {r['shake_mm']:.2f} mm"
            + (f"  (clamped: {r['clamped_deg']:+.2f}° not sent, the pitch range ends there)"
               if r.get("clamped_deg") else ""))


@click.command("deploy")
@click.option("--policy", "policy_file", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="An exported policy (FILE.onnx with FILE.onnx.json beside it).")
@click.option("--balance", "balance_spec", default="sim", show_default=True, metavar="sim|serial:PORT",
              help="'sim': a simulated Sartorius weighing what the simulated robot dispenses (the twin); "
                   "'serial:PORT': a Sartorius balance (SBI) on a serial port, e.g. serial:/dev/ttyUSB0.")
@click.option("--baud", type=count(4_000_000), default=None,
              help=f"Serial balance: baud rate (default {SartoriusConfig.baudrate}).")
@click.option("--parity", type=click.Choice(PARITIES), default=None,
              help=f"Serial balance: parity (default {SartoriusConfig.parity}).")
@click.option("--robot", "robot_text", default="sim", show_default=True, metavar="sim|franka:HOST|ur:HOST",
              help="'sim': the simulated digital twin; 'franka:HOST': a Franka Research 3 at its FCI address "
                   "(pip install 'powder-codesign[franka]'); 'ur:HOST': a Universal Robots arm (pip install "
                   "'powder-codesign[ur]'). A real arm needs a real balance (--balance serial:PORT).")
@click.option("--dry-run", is_flag=True,
              help="Real arm: connect, read its state and print the trajectories of the largest commands the policy "
                   "can send; nothing moves and no balance is used.")
@arm_options
@click.option("--target-mg", type=Bounded(0, low_open=True), default=DEFAULT_TARGET_MG,
              help=f"Target dose in mg (default {DEFAULT_TARGET_MG:g}).")
@click.option("--steps", type=count(checks.MAX_STEPS), default=None,
              help="Steps of the dose (default: the task's, 10).")
@design_options
@powder_options
@click.option("--load-mg", type=Bounded(0, low_open=True), default=None,
              help="Twin's initial load of the standard tool in mg, scaled with capacity (default: the middle "
                   "of the training range).")
@fidelity_option("Twin's fidelity (default: the policy's training fidelity).", default=None)
@click.option("--seed", type=SEED, default=0, show_default=True, help="Twin's seed.")
@click.option("--stable-timeout", type=Bounded(0, 3600), default=5.0, show_default=True,
              help="Seconds each reading waits for a stable value before taking an unstable one.")
@click.option("--tolerance-mg", type=Bounded(0, low_open=True), default=None,
              help="The dose is done once a stable reading is within this of the target (default: the balance's "
                   "readability × 5); no motion is commanded then, nor above the target.")
@click.option("--log", "log_file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Step log written as it goes: JSON Lines, or CSV for a .csv name.")
@JSON_OPTION
def deploy_command(policy_file, balance_spec, baud, parity, robot_text, dry_run, speed_factor, tcp_mm, tool_axis,
                   arm_limits, target_mg, steps, preset, depth, width, spikes, material, parameter_set, friction,
                   cohesion, wall_friction, library, load_mg, fidelity, seed, stable_timeout, tolerance_mg, log_file,
                   as_json) -> int:
    """Dispense one dose in the closed loop: balance → policy → robot.

    The robot is the twin or a real arm (--robot). Every step is logged. The twin's powder: --material
    (default: the first the policy was trained on) or explicit parameters."""
    from powder_codesign.deploy.onnx_policy import OnnxPolicy

    port = _balance_spec(balance_spec)
    arm, host = robot_spec(robot_text)
    arm_flags = {"--dry-run": dry_run or None, "--speed-factor": speed_factor, "--tcp-mm": tcp_mm,
                 "--tool-axis": tool_axis, "--arm-limits": arm_limits}
    if arm == "sim" and any(v is not None for v in arm_flags.values()):
        given = ", ".join(k for k, v in arm_flags.items() if v is not None)
        raise click.UsageError(f"{given}: only for a real arm (--robot franka:HOST or ur:HOST)")
    if arm != "sim" and port is None and not dry_run:
        raise click.UsageError("a real arm needs a real balance (--balance serial:PORT); the simulated balance "
                               "weighs the twin's powder (or use --dry-run)")
    if port is None and (baud is not None or parity is not None):
        raise click.UsageError("--baud and --parity apply to a serial balance (--balance serial:PORT) only")
    if not target_mg > 0:
        raise click.BadParameter(f"{target_mg!r} must be positive", param_hint="--target-mg")
    config = SartoriusConfig(port=port, baudrate=baud or SartoriusConfig.baudrate,
                             parity=parity or SartoriusConfig.parity) if port is not None else None
    from powder_codesign.deploy.sartorius import SartoriusBalance
    from powder_codesign.deploy.sim_balance import SimulatedSartorius
    from powder_codesign.deploy.sim_robot import SimulatedRobot
    from powder_codesign.env.task import TaskConfig
    from powder_codesign.morphology import ToolDesign
    from powder_codesign.sim.config import Fidelity, fidelity_config
    from powder_codesign.sim.loading import DEFAULT_FILL

    policy = OnnxPolicy(policy_file)
    card = policy.sidecar
    explicit = any(v is not None for v in (preset, depth, width, spikes))
    design = ToolDesign.from_dict(card.design) if not explicit else resolve_design(preset, depth, width, spikes)
    steps = steps or int(card.task.get("steps", 10))
    trained_on = card.task.get("materials") or ["sand"]
    fidelity = fidelity or card.task.get("fidelity") or Fidelity.LOW.value
    params, name = resolve_powder(material, parameter_set, friction, cohesion, wall_friction, library,
                                  default=trained_on[0], fidelity=fidelity)
    powder = f"{name} (parameter set {parameter_set})" if name else f"friction {params.friction_static:g}"
    trained = card.task.get("load_mg")
    load = TaskConfig(fill=tuple(card.task.get("fill") or DEFAULT_FILL),
                      load_mg=load_mg if load_mg is not None else (tuple(trained) if trained else None))
    n_particles = load.middle_load(design)
    tool_load_mg = n_particles * fidelity_config(fidelity).particle_mass_mg
    if arm != "sim":
        return _deploy_arm(arm, host, policy, design, load, steps, config, target_mg, stable_timeout, tolerance_mg,
                           log_file, as_json, dry_run=dry_run, speed_factor=speed_factor or 1.0, tcp_mm=tcp_mm,
                           tool_axis=tool_axis, arm_limits=arm_limits, policy_file=policy_file)
    with contextlib.ExitStack() as stack:
        if config is not None:  # open a real balance first: a wrong port is a bad argument
            try:
                balance = stack.enter_context(SartoriusBalance(config))
            except BalanceError as exc:
                raise click.UsageError(str(exc)) from None
        warnings = []
        if design.key != card.design_key:
            warnings.append(f"the policy was trained for design {card.design_key}, deploying it on {design.key}")
        lo, hi = card.task.get("target_mg", [None, None])
        if lo is not None and not lo <= target_mg <= hi:
            warnings.append(f"target {target_mg:g} mg is outside the policy's training targets [{lo:g}, {hi:g}] mg")
        if config is not None:
            warnings.append("a real balance with the simulated robot: the balance does not see the twin's powder")
        for warning in warnings:
            progress(f"warning: {warning}")
        progress(f"twin: {design.key}, {powder}, {n_particles} particles ({fidelity} fidelity); balance: "
                 f"{'simulated Sartorius' if port is None else port}; target {target_mg:g} mg in {steps} steps")
        robot = stack.enter_context(SimulatedRobot.from_design(design, params, fidelity=fidelity,
                                                               n_particles=n_particles, seed=seed,
                                                               settle_after_incline=False))
        if config is None:
            pan = stack.enter_context(SimulatedSartorius(robot.mass_source(vial_mg=VIAL_MG), decimals=5))
            balance = stack.enter_context(SartoriusBalance(SartoriusConfig(port=pan.port)))

        result = _dose(policy, balance, robot, target_mg, steps, log_file, stable_timeout, tolerance_mg,
                       tool_load_mg, as_json)
        if result is None:
            return 1
    summary = result.to_dict() | {"policy": str(policy_file), "design": design.key, "powder": powder,
                                  "twin": {"fidelity": fidelity, "n_particles": n_particles,
                                           "dispensed_mg": robot.dispensed_mg, "spilled_mg": robot.spilled_mg}}
    emit(summary, as_json, _final_line)
    return 0


def _dose(policy, balance, robot, target_mg: float, steps: int, log_file: Path | None, stable_timeout: float,
          tolerance_mg: float | None, max_jump_mg: float, as_json: bool):
    """The closed loop with each step shown as it happens; ``None`` (the error printed) if it was aborted."""
    from powder_codesign.deploy.loop import DoseAborted, dispense

    def show(record: Any) -> None:
        line = _step_line(asdict(record))
        if as_json:
            progress(line)
        else:
            click.echo(line)

    try:
        return dispense(policy, balance, robot, target_mg, steps, log_file, stable_timeout_s=stable_timeout,
                        on_step=show, tolerance_mg=tolerance_mg, max_jump_mg=max_jump_mg)
    except DoseAborted as exc:
        if as_json:
            emit(exc.to_dict() | {"target_mg": target_mg}, True, str)
        else:
            click.echo(f"powder-codesign: error: {exc}", err=True)
        return None


def _final_line(s: dict[str, Any]) -> str:
    return (f"final {s['final_mg']:.2f} mg{'' if s['final_stable'] else ' (unstable)'}, target {s['target_mg']:g} mg, "
            f"error {s['error_mg']:.2f} mg ({s['end_reason']})" + (f"; log {s['log']}" if s["log"] else ""))


def _deploy_arm(arm: str, host: str, policy, design, load, steps: int, config, target_mg: float,
                stable_timeout: float, tolerance_mg: float | None, log_file: Path | None, as_json: bool, *,
                dry_run: bool, speed_factor: float, tcp_mm: str | None, tool_axis: str | None, arm_limits: Path | None,
                policy_file: Path) -> int:
    """``deploy`` with a real arm: a dry run (connect, read, plan) or the dose on a real balance."""
    from powder_codesign.deploy.arms import dry_run_plans, format_dry_run
    from powder_codesign.deploy.sartorius import SartoriusBalance
    from powder_codesign.sim.loading import load_settings

    tool_load_mg = load.particle_range(design)[1] * load_settings().particle_mass_mg  # the most a full tool holds
    with contextlib.ExitStack() as stack:
        if config is not None and not dry_run:  # open the balance first: a wrong port is a bad argument
            try:
                balance = stack.enter_context(SartoriusBalance(config))
            except BalanceError as exc:
                raise click.UsageError(str(exc)) from None
        robot = stack.enter_context(open_real_arm(arm, host, speed_factor=speed_factor, tcp=tcp_mm,
                                                  tool_axis=tool_axis, arm_limits=arm_limits, dry_run=dry_run))
        if dry_run:
            scaling = policy.sidecar.scaling
            report = dry_run_plans(robot, scaling.max_incline_deg, scaling.max_shake_mm)
            emit(report | {"policy": str(policy_file)}, as_json, format_dry_run)
            return 0
        progress(f"robot: {arm} {host} (speed factor {speed_factor:g}); balance: {config.port}; target "
                 f"{target_mg:g} mg in {steps} steps")
        result = _dose(policy, balance, robot, target_mg, steps, log_file, stable_timeout, tolerance_mg,
                       tool_load_mg, as_json)
        if result is None:
            return 1
        last = robot.last_report
    summary = result.to_dict() | {"policy": str(policy_file), "design": design.key,
                                  "robot": {"kind": arm, "host": host, "speed_factor": speed_factor,
                                            "last_primitive": last.to_dict() if last else None}}
    emit(summary, as_json, _final_line)
    return 0
