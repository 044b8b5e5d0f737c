"""``powder-codesign simulate``: a scripted rollout of the powder simulator, with an animation and the
dispensed-mass curve."""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import click

from powder_codesign.cli.common import (
    JSON_OPTION,
    SEED,
    Bounded,
    count,
    design_options,
    emit,
    fidelity_option,
    out_option,
    powder_options,
    progress,
    resolve_design,
    resolve_powder,
)
from powder_codesign.sim.rollout import (
    DEFAULT_ACTIONS,
    MAX_FRAMES_PER_STEP,
    action_limits,
    parse_actions,
    rollout,
    summary,
)
from powder_codesign.sim.simulator import MAX_PITCH_DEG
from powder_codesign.utils import checks
from powder_codesign.utils.io import atomic_write_json, writable_folder

DEFAULT_MATERIAL = "sand"
#: The fastest animation: a GIF's frame delays are in hundredths of a second.
MAX_FPS = 100.0


def _actions_text(actions: tuple[tuple[float, float], ...]) -> str:
    return ";".join(f"{i:g},{s:g}" for i, s in actions)


def _human(r: dict[str, Any]) -> str:
    lines = [f"design      {r['design']}",
             f"powder      {r['material'] or 'explicit parameters'} ({r['n_particles']} particles, "
             f"{r['load_mg']:g} mg), {r['fidelity']} fidelity"]
    for i, s in enumerate(r["steps"], start=1):
        lines.append(f"step {i:>2}     pitch {s['pitch_deg']:5.1f}°  dispensed {s['dispensed_mg']:6.2f} mg  "
                     f"reading {s['reading_mg']:6.2f} mg  spilled {s['spilled_mg']:5.2f} mg  t {s['time_s']:5.2f} s"
                     + (f"  (clamped: {s['clamped_deg']:+g}° of the incline not applied, the pitch is kept in "
                        f"[0°, {MAX_PITCH_DEG:g}°])" if s["clamped_deg"] else ""))
    lines.append(f"motion      peaks {r['peak_acceleration_m_s2']:.2f} m/s², {r['peak_jerk_m_s3']:.0f} m/s³, "
                 f"{r['peak_angular_acceleration_rad_s2']:.1f} rad/s² (within the arm's limits)")
    for kind, path in r["files"].items():
        lines.append(f"{kind:<11} {path}")
    return "\n".join(lines)


#: The largest incline and shake of a step (the help states them; :func:`check_actions` refuses more).
_MOST = action_limits()


@click.command()
@design_options
@powder_options
@fidelity_option("low: training simulator; high: vial on a balance.")
@click.option("--actions", default=_actions_text(DEFAULT_ACTIONS), show_default=True,
              help="Per step 'incline_deg,shake_mm', steps separated by ';' (within the arm's limits: "
                   f"at most {_MOST[0]:.3g}° and {_MOST[1]:.3g} mm a step with the default timings).")
@click.option("--particles", type=count(checks.MAX_PARTICLES), default=None,
              help="Particles in the initial load (default: 90 % of the tool's measured capacity, a scoop).")
@click.option("--frames-per-step", type=count(MAX_FRAMES_PER_STEP), default=4, show_default=True,
              help="Instants recorded per step (1: only the ends of the steps, exactly as an episode).")
@click.option("--seed", type=SEED, default=0, show_default=True, help="Seed of the load and the balance noise.")
@out_option("simulate", "Folder for rollout.gif, mass.csv, mass.png and summary.json.")
@click.option("--gif/--no-gif", default=True, show_default=True, help="Write the animation.")
@click.option("--fps", type=Bounded(0, MAX_FPS, low_open=True), default=8.0, show_default=True,
              help="Frames per second of the animation.")
@click.option("--top-view/--no-top-view", default=True, show_default=True, help="Add the top view to the frames.")
@JSON_OPTION
def simulate(preset: str | None, depth: float | None, width: float | None, spikes: str | None, material: str | None,
             parameter_set: int, friction: float | None, cohesion: float | None, wall_friction: float | None,
             library: Path | None, fidelity: str,
             actions: str, particles: int | None, frames_per_step: int, seed: int, out: Path, gif: bool, fps: float,
             top_view: bool, as_json: bool) -> None:
    """Run the powder simulator through scripted actions; write the mass curve and an animation.

    The pictures are drawn by powder_codesign.viz. The powder: --material (default sand) or explicit parameters."""
    from powder_codesign.viz.rollout import write_mass_plot, write_rollout_gif

    design = resolve_design(preset, depth, width, spikes)
    steps = parse_actions(actions)
    params, name = resolve_powder(material, parameter_set, friction, cohesion, wall_friction, library,
                                  default=DEFAULT_MATERIAL, fidelity=fidelity)
    writable_folder(out, "--out")
    progress(f"simulating {design.key} with {name or 'explicit parameters'}, {fidelity} fidelity, "
             f"{len(steps)} steps")
    clock = time.perf_counter()

    def on_step(i: int, result) -> None:
        clamped = f" (clamped at {result.pitch_deg:g}°)" if result.pitch_clamped else ""
        progress(f"step {i}/{len(steps)}: pitch {result.pitch_deg:.1f}°{clamped}, dispensed {result.dispensed_mg:.2f} "
                 f"mg, reading {result.reading_mg:.2f} mg ({time.perf_counter() - clock:.1f} s)")

    ro = rollout(design, params, steps, fidelity, particles, frames_per_step, seed, on_step=on_step)
    title = f"{design.key} · {name or 'friction ' + format(params.friction_static, 'g')} · {fidelity} fidelity"
    files = {"csv": str(ro.write_csv(out / "mass.csv")), "png": str(write_mass_plot(ro, out / "mass.png", title))}
    render_s = 0.0
    if gif:
        progress(f"rendering {len(ro.snapshots)} frames")
        start = time.perf_counter()
        files["gif"] = str(write_rollout_gif(ro, out / "rollout.gif", fps=fps, top=top_view, title=title))
        render_s = time.perf_counter() - start
    files["json"] = str(out / "summary.json")
    result = summary(ro)
    result.update(material=name, parameter_set=parameter_set if name else None, params=asdict(params),
                  render_wall_s=render_s, files=files)
    atomic_write_json(out / "summary.json", result)
    emit(result, as_json, _human)
