"""The twin against the bench (issue 17): the simulated weighing errors of the designs a real bench measured,
compared with the bench's.

A :class:`BenchTable` holds the bench's measurements: the mean weighing error (and its spread) of a design
with a powder. :meth:`BenchTable.shipped` is the paper's Table I (the standard tool and Config 1–9, seven
powders, a 15 mg target, 10 runs each); :meth:`BenchTable.read` reads a user's own CSV. :func:`validate` runs
a controller per design (the scripted baseline, its tuned gains, or trained policies: :func:`baseline`,
:func:`tuned`, :func:`policies`) on those designs and powders with the evaluation protocol of SPEC §4 (E
episodes per powder, high fidelity by default) and reports how well the twin agrees with the bench
(:class:`ValidationResult`):

- per (design, powder): the simulated mean ± sd beside the bench's, and the gap simulated − bench;
- per powder, over the designs measured with it, and overall, over the designs' mean errors on the powders
  every design was measured with (the *common* powders): Spearman's ρ and Kendall's τ of the two orders with
  their p-values (:mod:`powder_codesign.analysis.agreement`; ``None`` with the reason for fewer than three
  designs or a constant side), the mean gap (positive: the twin is worse than the bench) and the mean
  absolute gap.

``no_dose`` rows (the bench dispensed nothing; the paper's "*", error = the whole target) stay in every
ranking and gap with their error as measured: a tool that dispenses nothing is a real, bad outcome of that
design, and dropping it would flatter exactly the designs the twin should recognise as bad. They are marked
in the table and the figure.

The bench's numbers belong to its task: the shipped table was weighed at the default 15 mg target, which the
validation simulates unless told otherwise; a smaller target or load (tests) compares the twin with a bench
that did not weigh it, so the result then carries a note saying so.

The bench table and its CSV format: :mod:`powder_codesign.analysis.bench`.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from powder_codesign.analysis.agreement import Agreement, agreement
from powder_codesign.analysis.bench import BenchTable
from powder_codesign.env.task import DEFAULT_TARGET_MG, TaskConfig
from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim.config import Fidelity

Controller = Callable[[np.ndarray], np.ndarray]

#: The paper's sim-to-real gap |simulated − real| (mg, mean ± sd over the in-distribution cells of Table I,
#: high fidelity), the figure the twin's gap is compared with.
PAPER_ABS_GAP_MG = (1.78, 1.94)
#: A bench cell at or above this error failed (the target is 15 mg); a twin cell at or above FAILS_MG fails;
#: a bench cell below GOOD_MG dosed well, and a twin failure there is a false failure.
BENCH_FAILURE_MG, FAILS_MG, GOOD_MG = 10.0, 5.0, 3.0

@dataclass(frozen=True)
class ControllerChoice:
    """How a design is driven in a validation: a label and one factory per seed (a trained policy per seed;
    the baseline: one), each making a fresh controller when its episodes start.

    :param label: what drives it (``baseline``, ``tuned baseline (FILE)``, ``policies (ROOT, seeds 0, 1)``).
    :param factories: zero-argument callables that return a controller (observation → action).
    :param task: the task the controller was tuned or trained on, where it has one (a validation with another
        target says so in its notes).
    """

    label: str
    factories: tuple[Callable[[], Controller], ...]
    task: TaskConfig | None = None

    @property
    def seeds(self) -> int:
        return len(self.factories)


ControllerSpec = ControllerChoice | Controller


def _design_options(design: ToolDesign, name: str) -> str:
    """The command-line options that name *design* (its preset, else its parameters)."""
    from powder_codesign.morphology.presets import PRESETS

    if name.lower() in PRESETS and PRESETS[name.lower()] == design:
        return f"--preset {name.lower()}"
    spikes = ",".join({0: "0", 1: "1/3", 2: "2/3", 3: "1"}[round(level * 3)] for level in design.spikes)
    return f"--depth {design.depth_scale:g} --width {design.width_scale:g} --spikes {spikes}"


def baseline(table: BenchTable) -> dict[str, ControllerChoice]:
    """The scripted baseline with its default (untuned) gains, for every design of *table*."""
    from powder_codesign.train.baseline import ScriptedController

    return {key: ControllerChoice("baseline", (ScriptedController,)) for key in table.designs}


def tuned(table: BenchTable, folder: str | Path, name: str = "gains") -> dict[str, ControllerChoice]:
    """The scripted baseline with each design's tuned gains, from a folder of ``tune-baseline`` files
    (``<folder>/<design key>.json``); a design without one is an :class:`InputError` naming the command
    that makes it (*name*: what the folder is called in messages)."""
    from powder_codesign.train.baseline import ScriptedController
    from powder_codesign.train.tuning import BaselineTuning

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{name}: {str(folder)!r} is not a folder of baseline tunings (<folder>/<design key>.json, "
                         "written by 'powder-codesign tune-baseline --out FOLDER')")
    choices = {}
    for key, label in table.designs.items():
        path = folder / f"{key}.json"
        if not path.is_file():
            raise InputError(f"{name}: {folder} has no tuning of {label} ({path.name}); make it with "
                             f"'powder-codesign tune-baseline {_design_options(table.design(key), label)} --out "
                             f"{folder}'")
        tuning = BaselineTuning.load(path)
        if tuning.design != key:
            raise InputError(f"{name}: {path} tuned the design {tuning.design}, not {key} ({label})")
        controller = tuning.controller()  # an incomplete tuning is refused here, before any episode
        choices[key] = ControllerChoice(f"tuned baseline ({path})",
                                        (functools.partial(ScriptedController.from_dict, controller.gains),),
                                        TaskConfig.from_dict(tuning.task))
    return choices


def policies(table: BenchTable, root: str | Path, name: str = "runs") -> dict[str, ControllerChoice]:
    """Each design's trained policies, from a root of training runs (``<root>/<design key>/seed-<n>``, as
    ``powder-codesign train --out ROOT`` writes them, or a search's ``<run>/policies/<lineage>``): every seed
    found; the design's error is the mean over its seeds (SPEC §4). A design without a run is an
    :class:`InputError` naming the command that trains it."""
    from powder_codesign.train.run import TrainingRun

    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{name}: {str(root)!r} is not a folder of training runs (<root>/<design key>/seed-<n>)")
    choices = {}
    for key, label in table.designs.items():
        folders = sorted((p for p in (root / key).glob("seed-*") if p.is_dir() and p.name[5:].isdigit()),
                         key=lambda p: int(p.name[5:]))
        if not folders:
            raise InputError(f"{name}: {root} has no training run of {label} ({key}/seed-<n>); train it with "
                             f"'powder-codesign train {_design_options(table.design(key), label)} --out {root}'")
        runs = [TrainingRun.from_folder(p, f"{name}: {p}") for p in folders]
        seeds = ", ".join(str(r.seed) for r in runs)
        choices[key] = ControllerChoice(f"policies ({root / key}, seed{'s' if len(runs) > 1 else ''} {seeds})",
                                        tuple(r.controller for r in runs), runs[0].task)
    return choices


# ---------------------------------------------------------------------------------------------- the result
@dataclass(frozen=True)
class ValidationRow:
    """One (design, powder): the bench's error and the twin's.

    :param design: the design's name in the table (else its key).
    :param key: the design's key.
    :param material: the powder.
    :param bench_mg, bench_sd_mg, no_dose: the bench's measurement.
    :param sim_mg: the simulated mean error over every episode of every seed (mg).
    :param sim_sd_mg: their standard deviation (over episodes and seeds).
    :param seed_means_mg: the simulated mean error of each seed.
    :param episodes: episodes per seed.
    :param controller: what drove the design.
    """

    design: str
    key: str
    material: str
    bench_mg: float
    bench_sd_mg: float | None
    no_dose: bool
    sim_mg: float
    sim_sd_mg: float
    seed_means_mg: tuple[float, ...]
    episodes: int
    controller: str

    @property
    def gap_mg(self) -> float:
        """Simulated − bench (positive: the twin is worse than the bench)."""
        return self.sim_mg - self.bench_mg

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["seed_means_mg"] = list(self.seed_means_mg)
        d["gap_mg"] = self.gap_mg
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ValidationRow:
        values = {f.name: data[f.name] for f in dataclasses.fields(cls)}
        values["seed_means_mg"] = tuple(values["seed_means_mg"])
        return cls(**values)


@dataclass(frozen=True)
class ValidationResult:
    """The twin against the bench (see the module's description); the agreements are computed from the rows.

    :param rows: one per (design, powder) of the table, in its order.
    :param fidelity: the simulated fidelity.
    :param episodes_per_material: E, per seed.
    :param seed: the evaluation seed (the same episodes for every design).
    :param task: the simulated task's plain form (its materials: the table's).
    :param table: where the bench's numbers come from.
    :param bench_target_mg: the dose the bench weighed, where known.
    :param notes: what the reader should know (a target other than the bench's, a controller's own task).
    """

    rows: tuple[ValidationRow, ...]
    fidelity: str = Fidelity.HIGH.value
    episodes_per_material: int = 0
    seed: int = 0
    task: dict[str, Any] = field(default_factory=dict)
    table: str = "bench table"
    bench_target_mg: float | None = None
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "rows", tuple(self.rows))
        object.__setattr__(self, "notes", tuple(self.notes))

    @property
    def designs(self) -> dict[str, str]:
        """Design key → its name, in the table's order."""
        return {row.key: row.design for row in self.rows}

    @property
    def materials(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(row.material for row in self.rows))

    @property
    def common_materials(self) -> tuple[str, ...]:
        """The powders every design was measured with (the overall agreement is on these)."""
        measured = {key: {r.material for r in self.rows if r.key == key} for key in self.designs}
        return tuple(m for m in self.materials if all(m in ms for ms in measured.values()))

    @property
    def per_material(self) -> dict[str, Agreement]:
        """Per powder, the agreement over the designs measured with it."""
        return {m: agreement([r.sim_mg for r in self.rows if r.material == m],
                             [r.bench_mg for r in self.rows if r.material == m]) for m in self.materials}

    def per_design(self) -> dict[str, dict[str, float]]:
        """Per design (its name): the simulated and the bench's mean error over the common powders."""
        common = self.common_materials
        out = {}
        for key, label in self.designs.items():
            rows = [r for r in self.rows if r.key == key and r.material in common]
            if rows:
                out[label] = {"sim_mg": float(np.mean([r.sim_mg for r in rows])),
                              "bench_mg": float(np.mean([r.bench_mg for r in rows]))}
        return out

    @property
    def overall(self) -> Agreement:
        """The agreement of the designs' mean errors over the common powders (a point per design)."""
        means = self.per_design()
        found = agreement([m["sim_mg"] for m in means.values()], [m["bench_mg"] for m in means.values()])
        if not means:
            found = dataclasses.replace(found, reason="no powder was measured with every design")
        return found

    def abs_gap(self) -> dict[str, float]:
        """Mean and sd of |twin − bench| over the (design, powder) cells, beside the paper's
        (:data:`PAPER_ABS_GAP_MG`)."""
        gaps = np.abs([r.gap_mg for r in self.rows])
        return {"mean_mg": float(gaps.mean()) if len(gaps) else float("nan"),
                "sd_mg": float(gaps.std(ddof=1)) if len(gaps) > 1 else 0.0, "cells": len(gaps),
                "paper_mean_mg": PAPER_ABS_GAP_MG[0], "paper_sd_mg": PAPER_ABS_GAP_MG[1]}

    def failures(self) -> dict[str, Any]:
        """The bench's failures (error ≥ :data:`BENCH_FAILURE_MG`) against the twin's (≥ :data:`FAILS_MG`),
        and the twin's false failures: cells the bench dosed well (< :data:`GOOD_MG`) that fail in the twin."""
        failed = [r for r in self.rows if r.bench_mg >= BENCH_FAILURE_MG]
        false = [r for r in self.rows if r.bench_mg < GOOD_MG and r.sim_mg >= FAILS_MG]

        def cell(r: ValidationRow) -> dict[str, Any]:
            return {"design": r.design, "material": r.material, "bench_mg": r.bench_mg, "sim_mg": r.sim_mg,
                    "twin_fails": r.sim_mg >= FAILS_MG}

        return {"bench_failure_mg": BENCH_FAILURE_MG, "fails_mg": FAILS_MG, "good_mg": GOOD_MG,
                "bench_failures": [cell(r) for r in failed], "caught": sum(r.sim_mg >= FAILS_MG for r in failed),
                "false_failures": [cell(r) for r in false],
                "bench_good_cells": sum(r.bench_mg < GOOD_MG for r in self.rows)}

    # ------------------------------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types; the agreements and per-design means too (for the reader: recomputed when read)."""
        return {"rows": [r.to_dict() for r in self.rows],
                "per_material": {m: a.to_dict() for m, a in self.per_material.items()},
                "overall": self.overall.to_dict(), "common_materials": list(self.common_materials),
                "per_design": self.per_design(), "abs_gap": self.abs_gap(), "failures": self.failures(),
                "fidelity": self.fidelity,
                "episodes_per_material": self.episodes_per_material, "seed": self.seed, "task": self.task,
                "table": self.table, "bench_target_mg": self.bench_target_mg, "notes": list(self.notes)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ValidationResult:
        """From :meth:`to_dict`'s form."""
        try:
            return cls(tuple(ValidationRow.from_dict(r) for r in data["rows"]), data["fidelity"],
                       data["episodes_per_material"], data["seed"], dict(data["task"]), data["table"],
                       data.get("bench_target_mg"), tuple(data.get("notes", ())))
        except (KeyError, TypeError, AttributeError) as exc:
            raise InputError(f"validation: not a validation result ({type(exc).__name__}: {exc})") from None

    def csv_text(self) -> str:
        """One line per (design, powder)."""
        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(["design", "key", "material", "bench_mg", "bench_sd_mg", "no_dose", "sim_mg", "sim_sd_mg",
                         "gap_mg", "seeds", "episodes", "controller"])
        for r in self.rows:
            writer.writerow([r.design, r.key, r.material, f"{r.bench_mg:.6g}",
                             "" if r.bench_sd_mg is None else f"{r.bench_sd_mg:.6g}", int(r.no_dose),
                             f"{r.sim_mg:.6g}", f"{r.sim_sd_mg:.6g}", f"{r.gap_mg:.6g}", len(r.seed_means_mg),
                             r.episodes, r.controller])
        return text.getvalue()

    def markdown(self) -> str:
        """The rows and the agreement as Markdown tables."""
        lines = ["| design | powder | bench (mg) | twin (mg) | twin − bench (mg) |", "|---|---|---|---|---|"]
        for r in self.rows:
            bench = f"{r.bench_mg:.2f}" + (" ± " + f"{r.bench_sd_mg:.2f}" if r.bench_sd_mg is not None else "")
            lines.append(f"| {r.design} | {r.material} | {bench}{' (no dose)' if r.no_dose else ''} | "
                         f"{r.sim_mg:.2f} ± {r.sim_sd_mg:.2f} | {r.gap_mg:+.2f} |")
        lines += ["", "| powders | designs | Spearman ρ (p) | Kendall τ (p) | mean gap (mg) | mean abs. gap (mg) |",
                  "|---|---|---|---|---|---|"]
        common = ", ".join(self.common_materials) or "none"
        for name, a in [*self.per_material.items(), (f"overall (mean over {common})", self.overall)]:
            lines.append(f"| {name} | {a.n} | {_correlation(a.spearman, a.spearman_p, a.reason)} | "
                         f"{_correlation(a.kendall, a.kendall_p, a.reason)} | {_mg(a.mean_gap_mg, '+.2f')} | "
                         f"{_mg(a.mean_abs_gap_mg, '.2f')} |")
        gap, fails = self.abs_gap(), self.failures()
        lines += ["", f"Mean |twin − bench| over {gap['cells']} cells: {gap['mean_mg']:.2f} ± {gap['sd_mg']:.2f} mg "
                      f"(the paper's simulator: {gap['paper_mean_mg']:.2f} ± {gap['paper_sd_mg']:.2f} mg).", "",
                  f"The bench's failures (error ≥ {fails['bench_failure_mg']:g} mg): {fails['caught']} of "
                  f"{len(fails['bench_failures'])} fail in the twin (≥ {fails['fails_mg']:g} mg); "
                  f"{len(fails['false_failures'])} of the bench's {fails['bench_good_cells']} cells under "
                  f"{fails['good_mg']:g} mg fail in the twin.", "",
                  "| design | powder | bench (mg) | twin (mg) | fails in the twin |", "|---|---|---|---|---|"]
        for c in fails["bench_failures"] + fails["false_failures"]:
            lines.append(f"| {c['design']} | {c['material']} | {c['bench_mg']:.2f} | {c['sim_mg']:.2f} | "
                         f"{'yes' if c['twin_fails'] else 'no'} |")
        return "\n".join([*lines, *(f"\nNote: {note}" for note in self.notes)]) + "\n"

    def figure_png(self) -> bytes:
        """The twin's error against the bench's, a point per (design, powder), a colour per powder, hollow
        where the bench dispensed nothing; the line twin = bench."""
        from powder_codesign.viz import style

        fig = style.figure(5.6, 4.8)
        ax = fig.add_subplot(111)
        values = [v for r in self.rows for v in (r.bench_mg, r.sim_mg)]
        lo, hi = min(0.0, min(values)), max(values)
        pad = 0.05 * (hi - lo) if hi > lo else 0.5
        ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], color="0.6", lw=1, ls="--", label="twin = bench")
        colours = {m: f"C{i % 10}" for i, m in enumerate(dict.fromkeys(r.material for r in self.rows))}
        for material, colour in colours.items():
            rows = [r for r in self.rows if r.material == material]
            for no_dose in (False, True):
                group = [r for r in rows if r.no_dose == no_dose]
                if group:
                    ax.scatter([r.bench_mg for r in group], [r.sim_mg for r in group], s=32, zorder=3,
                               facecolors="none" if no_dose else colour, edgecolors=colour,
                               label=None if no_dose else material)
        if len(self.rows) <= 12:
            for r in self.rows:
                ax.annotate(r.design, (r.bench_mg, r.sim_mg), xytext=(4, 3), textcoords="offset points", fontsize=7)
        ax.set_xlim(lo - pad, hi + pad)
        ax.set_ylim(lo - pad, hi + pad)
        ax.set_xlabel("bench error (mg)")
        ax.set_ylabel(f"twin error, {self.fidelity} fidelity (mg)")
        a = self.overall
        rho = "undefined" if a.spearman is None else f"{a.spearman:.2f}"
        tau = "undefined" if a.kendall is None else f"{a.kendall:.2f}"
        ax.set_title(f"{len(self.designs)} designs; overall Spearman ρ = {rho}, Kendall τ = {tau}\n"
                     "(hollow: the bench dispensed nothing)", fontsize=9)
        ax.legend(fontsize=7, frameon=False, loc="upper left")
        return style.png(fig)


def _mg(value: float | None, spec: str) -> str:
    return "–" if value is None else format(value, spec)


def _correlation(value: float | None, p: float | None, reason: str | None) -> str:
    if value is None:
        return f"undefined ({reason})" if reason else "undefined"
    return f"{value:.2f}" + ("" if p is None else f" ({p:.2g})")


# ---------------------------------------------------------------------------------------------- validate
def _choice(spec: ControllerSpec, key: str) -> ControllerChoice:
    if isinstance(spec, ControllerChoice):
        if not spec.factories:
            raise InputError(f"controllers[{key!r}]: no controller (a choice needs at least one factory)")
        return spec
    if callable(spec):
        return ControllerChoice(getattr(spec, "__name__", type(spec).__name__), (lambda: spec,))
    raise InputError(f"controllers[{key!r}]: {spec!r} is neither a controller nor a ControllerChoice")


def _target(task: TaskConfig) -> str:
    low, high = task.target_mg  # type: ignore[misc]
    return f"{low:g} mg" if low == high else f"{low:g}–{high:g} mg"


def validate(table: BenchTable, controllers: Mapping[str, ControllerSpec], *,
             fidelity: str | Fidelity = Fidelity.HIGH, episodes_per_material: int = 10, seed: int = 0,
             task: TaskConfig | None = None, progress: Callable[[int, int], None] | None = None
             ) -> ValidationResult:
    """Simulate every design of *table* on the powders it was measured with and compare with the bench.

    :param controllers: design key → its controller (observation → action; used as it is) or a
        :class:`ControllerChoice` (:func:`baseline`, :func:`tuned`, :func:`policies`); a design of the table
        without one is an :class:`InputError`, keys the table does not hold are not used.
    :param fidelity: the simulated fidelity (default: high, the bench's twin).
    :param episodes_per_material: E, per seed and powder (SPEC §4's protocol).
    :param seed: the evaluation seed: every design and seed runs the same episodes.
    :param task: the simulated task's target and load; its materials are replaced by each design's (default:
        the default task at the bench's target).
    :param progress: called with (episodes done, episodes in all) after each episode.
    """
    from powder_codesign.train.evaluate import evaluate

    missing = [label for key, label in table.designs.items() if key not in controllers]
    if missing:
        raise InputError(f"controllers: no controller for {', '.join(missing)} of {table.source}")
    choices = {key: _choice(controllers[key], key) for key in table.designs}
    fidelity = Fidelity.parse(fidelity)
    base = task or TaskConfig(target_mg=table.target_mg or DEFAULT_TARGET_MG)
    notes = []
    if table.target_mg is not None and tuple(base.target_mg) != (table.target_mg, table.target_mg):  # type: ignore[arg-type]
        notes.append(f"the bench weighed {table.target_mg:g} mg and the twin {_target(base)}: the errors compare "
                     f"different doses (a test size?)")
    own_targets = {key: c.task for key, c in choices.items()
                   if c.task is not None and c.task.target_mg != base.target_mg}
    if own_targets:
        names = ", ".join(f"{table.designs[k]} ({_target(t)})" for k, t in own_targets.items())
        notes.append(f"controllers of another target than the validation's {_target(base)}: {names}")
    total = sum(len(table.materials_of(k)) * c.seeds * episodes_per_material for k, c in choices.items())
    done = 0
    rows = []
    for key, choice in choices.items():
        design_task = dataclasses.replace(base, materials=table.materials_of(key))
        errors: dict[str, list[list[float]]] = {m: [] for m in design_task.materials}
        for factory in choice.factories:
            before = done
            result = evaluate(factory(), table.design(key), fidelity, episodes_per_material=episodes_per_material,
                              task=design_task, seed=seed,
                              progress=None if progress is None else lambda n, b=before: progress(b + n, total))
            done = before + sum(len(e) for e in result.errors.values())
            for material, values in result.errors.items():
                errors[material].append(values)
        for material, per_seed in errors.items():
            bench = table.measurement(key, material)
            every = np.concatenate(per_seed)
            rows.append(ValidationRow(bench.label, key, material, bench.error_mg, bench.sd_mg, bench.no_dose,
                                      float(every.mean()), float(every.std()),
                                      tuple(float(np.mean(v)) for v in per_seed), episodes_per_material, choice.label))
    return ValidationResult(tuple(rows), fidelity.value, episodes_per_material, seed,
                            dataclasses.replace(base, materials=table.materials).to_dict(), table.source,
                            table.target_mg, tuple(notes))
