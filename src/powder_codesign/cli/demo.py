"""``powder-codesign demo``: the most complete job the project has, on its embedded defaults."""

from __future__ import annotations

from pathlib import Path

import click

from powder_codesign.cli.common import JSON_OPTION, emit
from powder_codesign.cli.design import export_design
from powder_codesign.morphology import ToolDesign, similarity

DEMO_DESIGNS = ("standard", "simbohb-b")


@click.command()
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("out/demo"),
    show_default=True,
    help="Folder for the demo's files.",
)
@click.option("--search", "run_search", is_flag=True,
              help="Run a short similarity-BOHB search on the demo preset instead (minutes; OUT/search).")
@JSON_OPTION
def demo(out: Path, run_search: bool, as_json: bool) -> None:
    """Export and render the standard tool and the paper's design B; print their figures.

    With ``--search``: a short similarity-BOHB search; prints the best design, its error and its STL."""
    if run_search:
        from powder_codesign.cli.search import human_demo, search_demo

        emit(search_demo(out / "search"), as_json, human_demo)
        return
    designs = {name: ToolDesign.preset(name) for name in DEMO_DESIGNS}
    exported = {name: export_design(d, out, name=name) for name, d in designs.items()}
    result = {"designs": exported, "similarity": similarity(*designs.values())}

    def human(r: dict) -> str:
        lines = []
        for name, info in r["designs"].items():
            lines.append(
                f"{name:<10} {info['key']}  V = {info['volume_mm3']:7.1f} mm³  "
                f"capacity = {info['capacity_mm3']:7.1f} mm³  STL {info['stl']}"
            )
        lines.append(f"similarity S({', '.join(r['designs'])}) = {r['similarity']:.4f}")
        return "\n".join(lines)

    emit(result, as_json, human)
