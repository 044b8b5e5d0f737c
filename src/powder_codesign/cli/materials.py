"""``powder-codesign materials list|aor|calibrate``: the calibrated powder library (SPEC §2.1)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np

from powder_codesign.cli.common import JSON_OPTION, emit, progress
from powder_codesign.utils.io import writable_folder

PATH_OPTION = click.option(
    "--path",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Library file (default: the one shipped with the package).",
)


def _library_file(path: Path | None) -> Path:
    from powder_codesign.sim.calibrate import default_library_path

    return path if path is not None else default_library_path()


def library_rows(path: Path | None = None) -> list[dict[str, Any]]:
    """One row per material: target and re-measured AoR (mean, min, max) of its parameter sets."""
    from powder_codesign.sim.materials import load_library

    rows = []
    for m in load_library(_library_file(path)).values():
        angles = np.array(m.measured_aor_deg, dtype=float)
        rows.append({
            "name": m.name,
            "target_aor_deg": m.aor_deg,
            "sets": len(m.parameter_sets),
            "measured_mean_deg": round(float(angles.mean()), 2) if len(angles) else None,
            "measured_min_deg": round(float(angles.min()), 2) if len(angles) else None,
            "measured_max_deg": round(float(angles.max()), 2) if len(angles) else None,
            "in_distribution": m.in_distribution,
        })
    return rows


def _table(result: dict[str, Any]) -> str:
    def angle(v: float | None) -> str:
        return "–" if v is None else f"{v:.1f}"

    lines = [f"{'material':<20} {'target':>6} {'sets':>4} {'mean':>6} {'min':>6} {'max':>6}  in distribution"]
    for r in result["materials"]:
        lines.append(f"{r['name']:<20} {r['target_aor_deg']:>6.1f} {r['sets']:>4} {angle(r['measured_mean_deg']):>6} "
                     f"{angle(r['measured_min_deg']):>6} {angle(r['measured_max_deg']):>6}  "
                     f"{'yes' if r['in_distribution'] else 'no'}")
    return "\n".join(lines)


@click.group()
def materials() -> None:
    """Powders: list the calibrated library, run the angle-of-repose test, calibrate a powder."""


@materials.command("list")
@PATH_OPTION
@JSON_OPTION
def list_materials(path: Path | None, as_json: bool) -> None:
    """The library: target AoR and the re-measured AoR of each material's parameter sets (degrees)."""
    emit({"path": str(_library_file(path)), "materials": library_rows(path)}, as_json, _table)


@materials.command("aor")
@click.option("--material", default=None, metavar="NAME", help="A material of the library (see 'materials list').")
@click.option("--set", "set_index", type=int, default=0, show_default=True, help="Which of its parameter sets.")
@click.option("--friction", type=float, default=None, help="Static friction (dynamic: 0.8 ×) instead of --material.")
@click.option("--cohesion", type=float, default=None, help="Cohesion stiffness in [0, 1].")
@click.option("--cohesion-range", type=float, default=None, help="Cohesion range (mm).")
@click.option("--wall-friction", type=float, default=None, help="Static friction against the pedestal/tool.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the pour.")
@click.option("--png", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Heap picture (default: out/aor/<name>.png).")
@PATH_OPTION
@JSON_OPTION
def aor(material: str | None, set_index: int, friction: float | None, cohesion: float | None,
        cohesion_range: float | None, wall_friction: float | None, seed: int, png: Path | None, path: Path | None,
        as_json: bool) -> None:
    """Pour a heap on the fixed-base cone and measure its angle of repose at the production settings."""
    from powder_codesign.sim.aor import measure_aor, plot_heap
    from powder_codesign.sim.calibrate import DYNAMIC_RATIO
    from powder_codesign.sim.materials import ParticleParams, get_material, load_library

    explicit = {"friction_static": friction, "cohesion": cohesion, "cohesion_range": cohesion_range,
                "wall_friction_static": wall_friction}
    given = {k: v for k, v in explicit.items() if v is not None}
    if material is not None:
        if given:
            raise click.UsageError("--material cannot be combined with --friction/--cohesion/--cohesion-range/"
                                   "--wall-friction")
        m = get_material(material, load_library(_library_file(path)))
        if not 0 <= set_index < len(m.parameter_sets):
            raise ValueError(f"set: {set_index} is not a parameter set of {material!r}; choose 0–"
                             f"{len(m.parameter_sets) - 1}")
        params, name, target = m.parameter_sets[set_index], f"{material}-{set_index}", m.aor_deg
    else:
        if not given:
            raise click.UsageError("give --material NAME or particle parameters (--friction, --cohesion, …)")
        if "friction_static" in given:
            given["friction_dynamic"] = DYNAMIC_RATIO * given["friction_static"]
        if "wall_friction_static" in given:
            given["wall_friction_dynamic"] = DYNAMIC_RATIO * given["wall_friction_static"]
        params = ParticleParams(**given)
        name, target = "custom", None
    progress(f"pouring a heap of {name} (seed {seed}) …")
    result = measure_aor(params, seed=seed)
    png = png if png is not None else Path("out/aor") / f"{name}.png"
    title = f"{name}: AoR {result.angle_deg:.1f}°" + (f" (target {target:g}°)" if target is not None else "")
    plot_heap(result, png, title=title)
    info = {"name": name, "aor_deg": round(result.angle_deg, 3),
            "flank_angle_deg": round(result.fit.flank_angle_deg, 3), "target_aor_deg": target,
            "particles": len(result.positions), "poured": result.poured, "seed": seed,
            "params": params.__dict__, "png": str(png), "wall_s": round(result.wall_s, 2)}
    emit(info, as_json, lambda r: (f"{r['name']}: AoR {r['aor_deg']:.1f}° (flank {r['flank_angle_deg']:.1f}°, "
                                   f"{r['particles']} particles, {r['wall_s']:.1f} s)"
                                   + (f", target {r['target_aor_deg']:g}°" if r["target_aor_deg"] is not None else "")
                                   + f"\npng        {r['png']}"))


@materials.command("calibrate")
@click.argument("targets", nargs=-1, required=True, metavar="NAME=AOR...")
@click.option("--budget", type=click.IntRange(min=1), default=None,
              help="AoR tests of Bayesian optimisation each (default: the shipped library's budget).")
@click.option("--k", "k", type=int, default=7, show_default=True, help="Parameter sets kept per material.")
@click.option("--seed", type=int, default=0, show_default=True)
@PATH_OPTION
@JSON_OPTION
def calibrate(targets: tuple[str, ...], budget: int, k: int, seed: int, path: Path | None, as_json: bool) -> None:
    """Calibrate powders to their measured angle of repose (e.g. my_powder=38.5) and merge them into the
    library (other materials are kept; a name already there is replaced)."""
    from powder_codesign.sim.calibrate import BUDGET, SHIPPED, build_library, parse_targets, read_library
    from powder_codesign.sim.config import fidelity_config

    budget = BUDGET if budget is None else budget
    chosen = parse_targets(list(targets))
    file = _library_file(path)
    config = read_library(file)[0] if file.exists() else fidelity_config("low")
    writable_folder(file.parent, "--path")
    notes = {name: f"user powder, measured AoR {aor:g}°" for name, aor in chosen.items() if name not in SHIPPED}
    progress(f"calibrating {', '.join(chosen)} into {file} (budget {budget}, k {k}) …")
    build_library(chosen, file, k=k, budget=budget, seed=seed, config=config, merge=True, notes=notes)
    rows = [r for r in library_rows(file) if r["name"] in chosen]
    emit({"path": str(file), "materials": rows}, as_json, _table)
