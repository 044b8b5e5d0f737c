"""``powder-codesign report --run RUN_DIR`` (SPEC §6): the HTML report, figures and tables of a run folder."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from powder_codesign.cli.common import JSON_OPTION, count, emit, progress
from powder_codesign.utils import checks

RUN_DIR = click.Path(exists=True, file_okay=False, path_type=Path)


def human_report(r: dict[str, Any]) -> str:
    status = "partial (" + "; ".join(r["partial_reasons"]) + ")" if r["partial"] else "complete run"
    lines = [f"{r['label']}: {status}", f"{len(r['figures'])} figures, {len(r['tables'])} tables in {r['seconds']} s",
             f"report: {r['html']}"]
    return "\n".join(lines + [f"note: {n}" for n in r["notes"]])


@click.command("report")
@click.option("--run", "run_dir", type=RUN_DIR, required=True,
              help="A grid or search run folder (made by 'grid' or 'search').")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Report folder (default: RUN/report).")
@click.option("--compare", "compare", type=RUN_DIR, multiple=True, metavar="OTHER_RUN",
              help="Another search run whose exploration curve is drawn beside this one (repeatable).")
@click.option("--best", type=count(checks.MAX_REPEATS), default=3, show_default=True,
              help="How many of the best designs are rendered and get learning curves.")
@click.option("--animation/--no-animation", default=True, show_default=True,
              help="Simulate one episode of the best design with its policy and embed it as a GIF.")
@JSON_OPTION
def report_command(run_dir: Path, out: Path | None, compare: tuple[Path, ...], best: int, animation: bool,
                   as_json: bool) -> None:
    """Write a run's self-contained HTML report, figures and tables.

    RUN/report/index.html opens from disk in a browser; the figures are PNG and the tables CSV.

    A run still in progress or interrupted gives a report of what exists, marked partial."""
    from powder_codesign.analysis import report

    emit(report(run_dir, out=out, compare=compare, best=best, animation=animation, log=progress), as_json,
         human_report)
