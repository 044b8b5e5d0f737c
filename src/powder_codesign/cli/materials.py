"""``powder-codesign materials list|aor|calibrate|check``: the calibrated powder library (SPEC §2.1)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click
import numpy as np

from powder_codesign.cli.common import (
    JSON_OPTION,
    SEED,
    Bounded,
    count,
    emit,
    fidelity_option,
    library_option,
    out_option,
    powder_options,
    progress,
    progress_bar,
    resolve_powder,
)
from powder_codesign.errors import InputError
from powder_codesign.sim.config import FIDELITY_NAMES, Fidelity
from powder_codesign.sim.library import MaterialLibrary, shipped_path, user_path
from powder_codesign.utils import checks
from powder_codesign.utils.io import writable_folder


def library_rows(library: MaterialLibrary) -> list[dict[str, Any]]:
    """One row per material: target and re-measured AoR (mean, min, max) of its parameter sets."""
    rows = []
    for m in library.values():
        angles = np.array(m.measured_aor_deg, dtype=float)
        rows.append({
            "name": m.name,
            "target_aor_deg": m.aor_deg,
            "sets": len(m.parameter_sets),
            "measured_mean_deg": round(float(angles.mean()), 2) if len(angles) else None,
            "measured_min_deg": round(float(angles.min()), 2) if len(angles) else None,
            "measured_max_deg": round(float(angles.max()), 2) if len(angles) else None,
            "in_distribution": m.in_distribution,
            "source": str(library.sources.get(m.name, library.path)),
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
    """Powders: list the calibrated library, run the angle-of-repose test, calibrate or check powders."""


#: ``materials calibrate --fidelity``'s choice of calibrating at each fidelity's stepping in turn.
BOTH = "both"
_FIDELITY_HELP = "Whose library: each fidelity steps the solver its own way and has its own calibrated powders."


@materials.command("list")
@library_option()
@fidelity_option(_FIDELITY_HELP)
@JSON_OPTION
def list_materials(library: Path | None, fidelity: str, as_json: bool) -> None:
    """The library: target AoR and the re-measured AoR of each material's parameter sets (degrees); the
    shipped library's path and the user library's (merged over it)."""
    found = MaterialLibrary.load(library, fidelity)
    user = user_path(fidelity)
    emit({"path": str(library or shipped_path(fidelity)), "user_path": None if library is not None else str(user),
          "user_exists": library is None and user.is_file(), "fidelity": fidelity,
          "materials": library_rows(found)}, as_json, _listing)


def _listing(result: dict[str, Any]) -> str:
    user = result["user_path"]
    where = [f"library  {result['path']} ({result['fidelity']} fidelity)"] + (
        [f"user     {user}{'' if result['user_exists'] else ' (none yet)'}"]
                                               if user else [])
    return "\n".join([*where, _table(result)])


@materials.command("aor")
@powder_options
@click.option("--cohesion-range", type=Bounded(0), default=None,
              help="With explicit parameters: the gap (mm) over which cohesion acts.")
@click.option("--seed", type=SEED, default=0, show_default=True, help="Seed of the pour.")
@click.option("--png", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Heap picture (default: OUT/<name>.png).")
@out_option("aor", "Folder of the heap picture.")
@fidelity_option("Whose stepping the heap is poured at (and, with --material, whose library).")
@JSON_OPTION
def aor(material: str | None, parameter_set: int, friction: float | None, cohesion: float | None,
        wall_friction: float | None, library: Path | None, cohesion_range: float | None, seed: int,
        png: Path | None, out: Path, fidelity: str, as_json: bool) -> None:
    """Pour a heap on the fixed-base cone and measure its angle of repose at a fidelity's settings."""
    from dataclasses import asdict, replace

    from powder_codesign.sim.aor import measure_aor
    from powder_codesign.sim.config import fidelity_config
    from powder_codesign.viz.aor import plot_heap

    if cohesion_range is not None and material is not None:
        raise click.UsageError("--cohesion-range applies to explicit parameters (--friction, --cohesion, …) only")
    params, name = resolve_powder(material, parameter_set, friction, cohesion, wall_friction, library,
                                  fidelity=fidelity)
    if cohesion_range is not None:
        params = replace(params, cohesion_range=cohesion_range)
    target = MaterialLibrary.load(library, fidelity).material(name).aor_deg if name else None
    label = f"{name}-{parameter_set}" if name else "custom"
    progress(f"pouring a heap of {label} (seed {seed}, {fidelity} fidelity) …")
    result = measure_aor(params, fidelity_config(fidelity), seed=seed)
    png = png if png is not None else out / f"{label}.png"
    title = f"{label}: AoR {result.angle_deg:.1f}°" + (f" (target {target:g}°)" if target is not None else "")
    plot_heap(result, png, title=title)
    info = {"name": label, "aor_deg": round(result.angle_deg, 3),
            "flank_angle_deg": round(result.fit.flank_angle_deg, 3), "target_aor_deg": target,
            "particles": len(result.positions), "poured": result.poured, "seed": seed,
            "params": asdict(params), "png": str(png), "wall_s": round(result.wall_s, 2)}
    emit(info, as_json, lambda r: (f"{r['name']}: AoR {r['aor_deg']:.1f}° (flank {r['flank_angle_deg']:.1f}°, "
                                   f"{r['particles']} particles, {r['wall_s']:.1f} s)"
                                   + (f", target {r['target_aor_deg']:g}°" if r["target_aor_deg"] is not None else "")
                                   + f"\npng        {r['png']}"))


def parse_targets(items: list[str]) -> dict[str, float]:
    """``["sand=28", …]`` → ``{"sand": 28.0, …}``; ``ValueError`` names a malformed item."""
    targets: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            aor = float(value)
        except ValueError:
            sep = ""
        if not sep or not name.strip():
            raise InputError(f"materials: {item!r} is not NAME=AOR (e.g. sand=28)")
        name = checks.identifier(name.strip(), "materials")
        if name in targets:
            raise InputError(f"materials: {name!r} is given twice; give each powder once")
        targets[name] = checks.number(aor, f"materials: {name}'s AoR", 0.0, 90.0, low_open=True, high_open=True)
    return targets


@materials.command("calibrate")
@click.argument("targets", nargs=-1, required=True, metavar="NAME=AOR...")
@click.option("--budget", type=count(checks.MAX_REPEATS), default=None,
              help="AoR tests of Bayesian optimisation each (default: the shipped library's budget).")
@click.option("--k", "k", type=count(checks.MAX_REPEATS), default=7, show_default=True,
              help="Parameter sets kept per material.")
@click.option("--seed", type=SEED, default=0, show_default=True, help="Seed of the optimiser and the pours.")
@library_option()
@click.option("--fidelity", type=click.Choice([BOTH, *FIDELITY_NAMES]), default=BOTH, show_default=True,
              help="Whose stepping to calibrate at, into whose library (both: each in turn, into both user "
                   "libraries, once where they step alike; with --library and two steppings, name one).")
@JSON_OPTION
def calibrate(targets: tuple[str, ...], budget: int, k: int, seed: int, library: Path | None, fidelity: str,
              as_json: bool) -> None:
    """Calibrate powders to their measured angle of repose (e.g. my_powder=38.5) and merge them into the
    user libraries (other materials are kept; a name already there is replaced); a user library is merged
    over the shipped one of its fidelity wherever powders are looked up, and survives a reinstall."""
    from powder_codesign.sim.calibrate import BUDGET, SHIPPED, calibrate_library
    from powder_codesign.sim.library import calibration_settings, library_file

    # high fidelity first: its stricter bed check chooses how a powder reaches its angle (friction or
    # cohesion), and low fidelity's calibration follows its namesake there (calibrate_library's like); a
    # fidelity that steps as high fidelity does shares its library, calibrated once
    wanted = (Fidelity.HIGH, Fidelity.LOW) if fidelity == BOTH else (Fidelity.parse(fidelity),)
    groups: dict[str, list[Fidelity]] = {}
    for name in wanted:
        groups.setdefault(library_file(name), []).append(name)
    if library is not None and len(groups) > 1:
        raise click.UsageError("--library names one file, of one stepping, and the fidelities step differently: "
                               "give --fidelity low or --fidelity high with it")
    budget = BUDGET if budget is None else budget
    chosen = parse_targets(list(targets))
    plans = []
    for names in groups.values():  # check every target file before the first calibration starts
        file = library if library is not None else user_path(names[0])
        base = (MaterialLibrary.read(file) if file.exists()
                else MaterialLibrary(settings=calibration_settings(names[0]), path=file))
        base.check(calibration_settings(names[0]))
        if file.exists() or library is not None:
            writable_folder(file.parent, "--library")
        plans.append((names, file, base))
    notes = {name: f"user powder, measured AoR {aor:g}°" for name, aor in chosen.items() if name not in SHIPPED}
    results = []
    like = None
    for names, file, base in plans:
        own_low = names == [Fidelity.LOW]  # low fidelity at a stepping of its own
        if own_low and like is None:
            like = MaterialLibrary.load(fidelity=Fidelity.HIGH)
        label = " and ".join(map(str, names))
        progress(f"calibrating {', '.join(chosen)} at {label} fidelity's stepping into {file} (budget {budget}, "
                 f"k {k}) …")
        with progress_bar(len(chosen), "powder", f"calibrate ({label})") as bar:
            done = calibrate_library(chosen, base, file, k=k, budget=budget, seed=seed, notes=notes,
                                     on_material=lambda m: bar.update(1), like=like if own_low else None)
        like = done if Fidelity.HIGH in names else like
        results.append({"fidelities": [str(n) for n in names], "path": str(file),
                        "materials": [r for r in library_rows(done) if r["name"] in chosen]})
    emit({"libraries": results}, as_json, lambda r: "\n\n".join(
        f"{' and '.join(x['fidelities'])} fidelity: {x['path']}\n{_table(x)}" for x in r["libraries"]))


@materials.command("check")
@click.argument("names", nargs=-1, metavar="[NAME...]")
@click.option("--repeats", type=count(checks.MAX_REPEATS), default=3, show_default=True,
              help="AoR tests averaged per parameter set.")
@click.option("--seed", type=SEED, default=20_000, show_default=True, help="First seed of the re-measurements.")
@library_option()
@fidelity_option(_FIDELITY_HELP)
@JSON_OPTION
def check(names: tuple[str, ...], repeats: int, seed: int, library: Path | None, fidelity: str,
          as_json: bool) -> int:
    """Re-measure every parameter set of the library's powders (all, or NAME...) with fresh seeds at its
    stepping and print a Markdown table; exit 1 if a set is more than 2° from its target."""
    from powder_codesign.sim.calibrate import check_library

    found = MaterialLibrary.load(library, fidelity)
    for name in names:
        found.material(name)
    chosen = list(names) or list(found)
    with progress_bar(len(chosen), "powder", "check") as bar:
        rows = check_library(found, chosen, seed=seed, repeats=repeats, on_material=lambda r: bar.update(1))
    result = {"path": str(found.path), "ok": all(r.ok for r in rows),
              "materials": [{"name": r.name, "target_aor_deg": r.target_deg, "angles_deg": list(r.angles_deg),
                             "worst_error_deg": r.worst_error_deg, "ok": r.ok} for r in rows]}
    emit(result, as_json, lambda _: check_table(rows))
    return 0 if result["ok"] else 1


def check_table(rows) -> str:
    """A Markdown table of re-measured libraries (:func:`~powder_codesign.sim.calibrate.check_library`'s rows)."""
    lines = ["| material | target AoR (°) | mean | min | max | worst error | within ±2° |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        a = np.array(r.angles_deg)
        lines.append(f"| {r.name} | {r.target_deg:g} | {a.mean():.1f} | {a.min():.1f} | {a.max():.1f} | "
                     f"{r.worst_error_deg:.1f} | {'yes' if r.ok else 'NO'} |")
    return "\n".join(lines)
