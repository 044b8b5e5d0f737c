"""``powder-codesign validate``: the twin against real-bench measurements (issue 17)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import click

from powder_codesign.analysis import validation
from powder_codesign.analysis.bench import BenchTable
from powder_codesign.cli.common import (
    JSON_OPTION,
    SEED,
    comma_names,
    count,
    emit,
    fidelity_option,
    out_option,
    progress,
    progress_bar,
)
from powder_codesign.cli.train import env_options, task_from_options
from powder_codesign.env.task import DEFAULT_TARGET_MG, TaskConfig
from powder_codesign.sim.config import Fidelity
from powder_codesign.utils import checks
from powder_codesign.utils.io import atomic_write_bytes, atomic_write_json, atomic_write_text, writable_folder

#: ``--controller`` choices: the helpers of :mod:`powder_codesign.analysis.validation` by their names.
CONTROLLERS = {f.__name__: f for f in (validation.baseline, validation.tuned, validation.policies)}
BASELINE, TUNED, POLICIES = CONTROLLERS
#: The files ``--out`` receives.
FILES = ("validation.json", "validation.csv", "validation.md", "validation.png")


def _list(names: tuple[str, ...] | None) -> list[str] | None:
    return None if names is None else list(names)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _row(name: str, a: dict[str, Any]) -> str:
    def corr(value: float | None, p: float | None) -> str:
        return "undefined" if value is None else f"{value:+.2f}" + ("" if p is None else f" (p {p:.2g})")

    gap = "–" if a["mean_gap_mg"] is None else f"{a['mean_gap_mg']:+.2f} mg (|gap| {a['mean_abs_gap_mg']:.2f})"
    line = f"{name:<28} {_count(a['n'], 'design'):>10}  ρ {corr(a['spearman'], a['spearman_p']):<16} " \
           f"τ {corr(a['kendall'], a['kendall_p']):<16} gap {gap}"
    return line + (f"  [{a['reason']}]" if a["reason"] else "")


def _human(s: dict[str, Any]) -> str:
    common = ", ".join(s["common_materials"]) or "no common powder"
    lines = [f"{_count(len({r['key'] for r in s['rows']}), 'design')} against {s['table']} "
             f"({s['controller']}, {s['fidelity']} fidelity, {s['episodes_per_material']} episode(s) per powder, "
             f"seed {s['seed']}); gap = twin − bench",
             _row(f"overall ({common})", s["overall"])]
    lines += [_row(m, a) for m, a in s["per_material"].items()]
    gap, fails = s["abs_gap"], s["failures"]
    lines.append(f"mean |twin − bench| {gap['mean_mg']:.2f} ± {gap['sd_mg']:.2f} mg over {gap['cells']} cells "
                 f"(the paper's simulator: {gap['paper_mean_mg']:.2f} ± {gap['paper_sd_mg']:.2f} mg)")
    lines.append(f"the bench's failures (≥ {fails['bench_failure_mg']:g} mg): {fails['caught']} of "
                 f"{len(fails['bench_failures'])} fail in the twin (≥ {fails['fails_mg']:g} mg); false failures: "
                 f"{len(fails['false_failures'])} of {fails['bench_good_cells']} cells under {fails['good_mg']:g} mg")
    lines.append(f"files in {s['out']}: {', '.join(FILES)}")
    lines += [f"note: {n}" for n in s["notes"]]
    return "\n".join(lines)


@click.command("validate")
@click.option("--table", "table_file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A bench CSV: design (a named design or a design key) or depth,width,spikes; material; "
                   "error_mg; optional sd_mg, no_dose (docs/reproduction.md). Default: the paper's Table I, "
                   "shipped.")
@click.option("--controller", type=click.Choice(list(CONTROLLERS)), default=BASELINE, show_default=True,
              help=f"What drives each design: the scripted {BASELINE} (default gains), its {TUNED} gains (--gains) "
                   f"or trained {POLICIES} (--runs; the mean over each design's seeds).")
@click.option("--gains", "gains_folder", type=click.Path(file_okay=False, path_type=Path), default=None,
              help=f"With --controller {TUNED}: the folder of 'tune-baseline' files (<DIR>/<design key>.json).")
@click.option("--runs", "runs_root", type=click.Path(file_okay=False, path_type=Path), default=None,
              help=f"With --controller {POLICIES}: the root of training runs (<DIR>/<design key>/seed-<n>, as "
                   "'train --out DIR' writes them, or a search's <run>/policies/<lineage>).")
@click.option("--designs", default=None, metavar="A,B",
              help="Only these designs of the table (their names there, or keys; default: all).")
@click.option("--episodes-per-material", type=count(checks.MAX_REPEATS), default=10, show_default=True,
              help="Episodes E per material.")
@fidelity_option("Simulated fidelity (high: the bench's digital twin).", default=Fidelity.HIGH.value)
@click.option("--seed", type=SEED, default=0, show_default=True, help="Seed of the evaluation episodes.")
@out_option("validate", f"Folder for {', '.join(FILES)}.")
@env_options
@JSON_OPTION
def validate_command(table_file, controller, gains_folder, runs_root, designs, episodes_per_material, fidelity,
                     seed, out, materials, target_mg, load_mg, shake_time, as_json) -> None:
    """The twin against real-bench measurements: Spearman, Kendall and the error gap per powder and overall.

    Runs the chosen controller on the table's designs and powders (E episodes each, high fidelity by default)
    and compares the twin's mean error with the bench's. The shipped table was weighed at a 15 mg target; a
    smaller --target-mg or --load-mg is for tests only (the result then says so)."""
    if (gains_folder is not None) != (controller == TUNED):
        raise click.UsageError(f"--controller {TUNED} needs --gains DIR, and --gains belongs to it alone")
    if (runs_root is not None) != (controller == POLICIES):
        raise click.UsageError(f"--controller {POLICIES} needs --runs DIR, and --runs belongs to it alone")
    table = (BenchTable.shipped() if table_file is None
             else BenchTable.read(table_file))
    table = table.select(_list(comma_names(designs, "--designs", "design")),
                         _list(comma_names(materials, "--materials", "material")))
    extra = {TUNED: {"folder": gains_folder, "name": "--gains"}, POLICIES: {"root": runs_root, "name": "--runs"}}
    choices = CONTROLLERS[controller](table, **extra.get(controller, {}))
    bench_task = TaskConfig(target_mg=table.target_mg or DEFAULT_TARGET_MG)
    task = task_from_options(None, target_mg, load_mg, base=bench_task, shake_time=shake_time)
    writable_folder(out, "--out")
    label = controller + {TUNED: f" ({gains_folder})", POLICIES: f" ({runs_root})"}.get(controller, "")
    progress(f"validating {label} on {_count(len(table.designs), 'design')} × "
             f"{_count(len(table.materials), 'powder')} against "
             f"{table.source} ({fidelity} fidelity)")
    started = time.monotonic()
    with progress_bar(0, "episode", "validate") as bar:
        def advance(done: int, total: int) -> None:
            bar.total = total
            bar.update(done - bar.n)
            if bar.disable and (done == total or done % max(1, total // 10) == 0):  # a log file: a line per tenth
                left = (time.monotonic() - started) / done * (total - done)
                progress(f"validate: {done}/{total} episodes, about {left / 60:.0f} min to go")

        result = validation.validate(table, choices, fidelity=fidelity, episodes_per_material=episodes_per_material,
                                     seed=seed, task=task, progress=advance)
    summary = result.to_dict() | {"controller": label, "out": str(out)}
    atomic_write_json(out / FILES[0], summary)
    atomic_write_text(out / FILES[1], result.csv_text())
    atomic_write_text(out / FILES[2], result.markdown())
    atomic_write_bytes(out / FILES[3], result.figure_png())
    emit(summary, as_json, _human)
