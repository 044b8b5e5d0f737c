"""``powder-codesign design show|export|list``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import click

from powder_codesign.cli.common import JSON_OPTION, Bounded, design_options, emit, out_option, progress, resolve_design
from powder_codesign.morphology import ToolDesign
from powder_codesign.morphology.presets import PRESETS
from powder_codesign.morphology.space import PRINT_LAYER_HEIGHT
from powder_codesign.utils.io import atomic_write_json


def describe(design: ToolDesign) -> dict[str, Any]:
    """Figures of a design, in mm and mm³."""
    a, b, c = design.semi_axes
    return {
        "key": design.key,
        "design": design.to_dict(),
        "length_mm": 2 * a,
        "width_mm": 2 * b,
        "depth_mm": c,
        "spike_heights_mm": [round(h, 6) for h in design.spike_heights().tolist()],
        "volume_mm3": design.volume(),
        "capacity_mm3": design.capacity(),
        "solid_volume_mm3": design.geometry.solid_volume(),
    }


def _human(info: dict[str, Any]) -> str:
    heights = " ".join(f"{h:.2f}" for h in info["spike_heights_mm"])
    lines = [
        f"design     {info['key']}",
        f"bowl       {info['length_mm']:.2f} × {info['width_mm']:.2f} × {info['depth_mm']:.2f} mm (l × w × h)",
        f"spikes     {heights} mm",
        f"volume V   {info['volume_mm3']:.1f} mm³ (SPEC §1.1)",
        f"capacity   {info['capacity_mm3']:.1f} mm³",
        f"material   {info['solid_volume_mm3']:.1f} mm³ to print",
    ]
    for kind in ("stl", "png", "json"):
        if kind in info:
            lines.append(f"{kind:<10} {info[kind]}")
    return "\n".join(lines)


@click.group()
def design() -> None:
    """Tool designs: show their figures, export STL/PNG/JSON, list the presets."""


@design.command("show")
@design_options
@JSON_OPTION
def show(preset: str | None, depth: float | None, width: float | None, spikes: str | None, as_json: bool) -> None:
    """Print a design's dimensions, spike heights, volume and capacity."""
    emit(describe(resolve_design(preset, depth, width, spikes)), as_json, _human)


def export_design(
    design: ToolDesign, out: Path, layer_height: float | None = PRINT_LAYER_HEIGHT, name: str | None = None
) -> dict[str, Any]:
    """Write ``<name>.stl``, ``<name>.png`` and ``<name>.json`` for *design* into *out*."""
    from powder_codesign.morphology.mesh import printed_spike_heights  # trimesh: only where a mesh is made

    name = name or design.key
    info = describe(design)
    progress(f"exporting {design.key} to {out}/")
    info["printed_spike_heights_mm"] = [round(float(h), 6) for h in printed_spike_heights(design, layer_height)]
    info["stl"] = str(design.to_stl(out / f"{name}.stl", layer_height=layer_height))
    info["png"] = str(design.render(out / f"{name}.png", title=f"{name} ({design.key})"))
    info["json"] = str(out / f"{name}.json")
    atomic_write_json(out / f"{name}.json", design.to_dict())
    return info


@design.command("export")
@design_options
@out_option("designs", "Folder for <key>.stl, <key>.png and <key>.json.")
@click.option(
    "--layer-height",
    type=Bounded(0),
    default=PRINT_LAYER_HEIGHT,
    show_default=True,
    help="Round spike heights to this printer layer height in mm (at most the lowest spike's; the JSON gives "
         "the printed heights); 0 keeps them exact.",
)
@JSON_OPTION
def export(
    preset: str | None,
    depth: float | None,
    width: float | None,
    spikes: str | None,
    out: Path,
    layer_height: float,
    as_json: bool,
) -> None:
    """Write the printable STL, a PNG render (top, side, three-quarter) and the design as JSON."""
    if not 0 <= layer_height < math.inf:  # NaN would round every spike away while the JSON keeps them
        raise click.BadParameter(f"{layer_height} is not allowed; give a finite height ≥ 0 mm (0: exact)",
                                 param_hint="--layer-height")
    chosen = resolve_design(preset, depth, width, spikes)
    emit(export_design(chosen, out, layer_height or None, name=preset), as_json, _human)


@design.command("list")
@JSON_OPTION
def list_presets(as_json: bool) -> None:
    """List the named designs of the paper."""
    presets = {name: d.key for name, d in PRESETS.items()}
    emit({"presets": presets}, as_json, lambda r: "\n".join(f"{name:<24} {key}" for name, key in r["presets"].items()))
