"""``powder-codesign final --run RUN`` (SPEC §5.5): a search's top designs against the standard tool."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from powder_codesign.cli.common import JSON_OPTION, count, emit, fidelity_option, progress
from powder_codesign.cli.report import RUN_DIR
from powder_codesign.sim.config import Fidelity
from powder_codesign.utils import checks


def human_final(r: dict[str, Any]) -> str:
    from powder_codesign.search.final import format_p

    s = r["settings"]
    lines = [f"final protocol: seeds {s['seeds']}, {s['fidelity']} fidelity, E = {s['episodes_per_material']} per "
             f"powder (episode seed {s['seed']}); paired t-test against the standard tool on the same episodes"]
    for d in r["designs"]:
        sd = "" if d["seed_sd_mg"] is None else f" ± {d['seed_sd_mg']:.3f}"
        change = "" if d["change"] is None else f" ({100 * d['change']:+.0f} %)"
        lines.append(f"{d['key']} ({d['budget']} episodes): {d['error_mg']:.3f}{sd} mg against {d['standard_mg']:.3f} "
                     f"mg{change}, paired p = {format_p(d['p_value'])} (n = {d['test']['n']})")
        for m, row in d["per_material"].items():
            lines.append(f"    {m:<10} {row['design_mg']:6.3f} mg  standard {row['standard_mg']:6.3f} mg  "
                         f"p = {format_p(row['p_value'])}")
    c = r["chosen"]
    lines += [f"chosen: {c['key']}, its best seed {c['seed']} ({c['error_mg']:.3f} mg)", f"STL:  {c['stl']}",
              f"ONNX: {c['onnx']}"]
    if r.get("report"):
        lines.append(f"report: {r['report']}")
    return "\n".join(lines)


@click.command("final")
@click.option("--run", "run_dir", type=RUN_DIR, required=True, help="A search run folder (made by 'search').")
@click.option("--top", type=count(checks.MAX_REPEATS), default=3, show_default=True,
              help="Designs taken from the search.")
@click.option("--more-seeds", type=count(checks.MAX_REPEATS, 0), default=2, show_default=True,
              help="Seeds trained for each design beyond the search's own.")
@click.option("--episodes-per-material", type=count(checks.MAX_REPEATS), default=10, show_default=True,
              help="Evaluation episodes E per powder and seed.")
@fidelity_option("Evaluation fidelity.", default=Fidelity.HIGH.value)
@click.option("--report/--no-report", "with_report", default=True, show_default=True,
              help="Write the run's report afterwards (it shows the final protocol).")
@JSON_OPTION
def final_command(run_dir: Path, top: int, more_seeds: int, episodes_per_material: int, fidelity: str,
                  with_report: bool, as_json: bool) -> None:
    """The final protocol: the top designs with more seeds against the standard tool, paired, per powder.

    The search's top designs keep their seeds and get --more-seeds more, trained as a cold trial; the standard
    tool is trained alike for every seed; all are evaluated on the same episodes. Writes RUN/final.json and the
    chosen design's STL beside its best seed's ONNX policy (RUN/final/chosen); run again, it resumes."""
    from powder_codesign.analysis import report
    from powder_codesign.errors import InputError
    from powder_codesign.search.config import SearchConfig
    from powder_codesign.search.final import final_protocol
    from powder_codesign.search.layout import RunLayout
    from powder_codesign.utils.io import read_json

    layout = RunLayout(run_dir)
    saved = read_json(layout.run_file, "a run file") if layout.run_file.exists() else None
    if not isinstance(saved, dict) or saved.get("job") != "search" or not isinstance(saved.get("config"), dict):
        raise InputError(f"--run: {run_dir} is not a search run folder (no search run.json)")
    config = SearchConfig.from_run_file(saved["config"], str(layout.run_file))
    result = final_protocol(run_dir, config, top=top, more_seeds=more_seeds,
                            episodes_per_material=episodes_per_material, fidelity=fidelity, log=progress)
    if result is None:
        raise InputError(f"--run: {run_dir} has no finished trial to take designs from")
    if with_report:
        result["report"] = report(run_dir, log=progress)["html"]
    emit(result, as_json, human_final)
