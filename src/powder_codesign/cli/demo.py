"""``powder-codesign demo``: the most complete job the project has, on its embedded defaults."""

from __future__ import annotations

from pathlib import Path

import click

from powder_codesign.cli.common import JSON_OPTION, SEED, count, emit, out_option
from powder_codesign.cli.design import export_design
from powder_codesign.morphology import ToolDesign, similarity
from powder_codesign.utils import checks

DEMO_DESIGNS = ("standard", "simbohb-b")


@click.command()
@out_option("demo", "Folder for the demo's files.")
@click.option("--designs", "designs_only", is_flag=True,
              help="Only export and render the standard tool and design B (seconds) instead of the search.")
@click.option("--budget-episodes", type=count(checks.MAX_EPISODES), default=None,
              help="Total training episodes of the search (default: the demo preset's).")
@click.option("--seed", type=SEED, default=None, help="Seed of the search (default: the demo settings', 0).")
@click.option("--compare-episodes", type=count(checks.MAX_REPEATS, 0), default=3, show_default=True,
              help="Episodes per powder of the best design against the standard tool in high fidelity (0: none).")
@JSON_OPTION
def demo(out: Path, designs_only: bool, budget_episodes: int | None, seed: int | None, compare_episodes: int,
         as_json: bool) -> None:
    """A short co-design search on its defaults, then its best tool against the standard one.

    The search runs on the ``demo`` settings (about ten minutes on two cores) in OUT/search, resumed if it
    exists: its trials fine-tune the shipped DroQ policy of the standard tool. Then the standard tool is
    trained as the best design was and both are evaluated on the same high-fidelity episodes. Prints the best
    design, its STL, both errors and the run's report.

    With ``--designs``: export and render the standard tool and the paper's design B; print their figures."""
    if not designs_only:
        from powder_codesign.cli.search import human_demo, search_demo

        emit(search_demo(out / "search", budget_episodes, seed, compare_episodes=compare_episodes), as_json,
             human_demo)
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
