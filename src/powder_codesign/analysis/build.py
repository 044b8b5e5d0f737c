"""The run report (SPEC §6): the analyses, figures and tables of a run folder and one self-contained HTML
page, written to ``<run>/report/`` (``index.html``, ``figures/*.png|gif``, ``tables/*.csv``, ``report.json``).

A run in progress or interrupted gives a report of what exists, marked partial (:mod:`.runfolder`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from powder_codesign import __version__
from powder_codesign.analysis import html as H
from powder_codesign.analysis import sections as S
from powder_codesign.analysis.runfolder import load_run
from powder_codesign.errors import InputError
from powder_codesign.search.layout import RunLayout
from powder_codesign.sim.config import Fidelity
from powder_codesign.utils.io import atomic_write_json, atomic_write_text
from powder_codesign.utils.log import Log, stderr_log


def report(run_dir: str | Path, out: str | Path | None = None, compare: Sequence[str | Path] = (), best: int = 3,
           animation: bool = True, animation_fidelity: str = Fidelity.HIGH, log: Log = stderr_log) -> dict[str, Any]:
    """Write the report of the run in *run_dir* and return its figures (what ``--json`` prints).

    :param out: report folder (default ``<run_dir>/report``).
    :param compare: other search runs whose exploration curves are drawn beside this run's.
    :param best: how many of the best designs are rendered and get learning curves.
    :param animation: write a rollout GIF of the best design with its policy (one simulated episode).
    :param animation_fidelity: fidelity of that episode (``high`` shows the vial and the balance).
    """
    started = time.monotonic()
    if not (isinstance(best, int) and best >= 1):
        raise InputError(f"best: {best!r} must be an integer ≥ 1")
    Fidelity.parse(animation_fidelity, "animation_fidelity")
    run = load_run(run_dir)
    others = [load_run(c, name="compare") for c in compare]
    for other in others:
        if other.job != "search":
            raise InputError(f"compare: {str(other.path)!r} is a {other.job} run; comparison runs must be search runs")
    out = Path(out) if out is not None else RunLayout(run.path).report
    log(f"report: {run.label}, {len(run.records)} records{' (partial)' if run.partial else ''} → {out}")
    ctx = S.Context(run, run.best(best), S.Writer(out), log)
    ctx.result.update(run=str(run.path), job=run.job, label=run.label, partial=bool(run.partial),
                      partial_reasons=list(run.partial), records=len(run.records))
    sections = [S.overview(ctx), S.best_designs(ctx), S.against_standard(ctx), S.final_protocol(ctx),
                S.animation(ctx, animation, animation_fidelity),
                S.rankings(ctx), S.fidelity_gap(ctx), S.heatmaps(ctx), S.design_map(ctx), S.exploration(ctx, others),
                S.learning(ctx), S.error_tables(ctx)]
    crashed = sum(1 for r in run.records if r.status == "crashed")
    if crashed:
        ctx.notes.append(f"{crashed} trial(s) crashed; they have no score and appear in no table")
    if ctx.notes:
        sections.append(H.Section("Notes", [f"<ul>{''.join(f'<li>{H.esc(n)}</li>' for n in ctx.notes)}</ul>"]))
    generated = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    meta = f"{run.path.resolve()} · generated {generated} by powder-codesign {__version__}"
    index = atomic_write_text(out / "index.html", H.page(f"Run report: {run.label}", meta, run.partial, sections))
    w = ctx.writer
    w.remove_stale()
    result = ctx.result
    result.update(html=str(index), figures={k: str(out / v) for k, v in w.figures.items()},
                  tables={k: str(out / v) for k, v in w.tables.items()}, notes=ctx.notes,
                  seconds=round(time.monotonic() - started, 2))
    atomic_write_json(out / "report.json", result)
    log(f"report: {index} ({len(w.figures)} figures, {len(w.tables)} tables, {result['seconds']} s)")
    return result
