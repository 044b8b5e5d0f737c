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

CSV format of :meth:`BenchTable.read` (a header line; ``#`` lines and blank lines are skipped)::

    design,material,error_mg,sd_mg,no_dose
    config-2,sand,0.67,0.63,0
    d1.10-w0.70-s00011111111000,salt,1.01,0.54,0

or, instead of ``design``, ``depth,width,spikes`` (spikes: the key's 14 digits in thirds, e.g.
``00011111111000``, or 14 levels separated by spaces, or quoted commas); a row may leave ``design`` empty and
give the parameters. ``material`` is a powder of the material library; ``sd_mg`` and ``no_dose`` (0/1) are
optional.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from powder_codesign.analysis.agreement import Agreement, agreement
from powder_codesign.env.task import DEFAULT_TARGET_MG, TaskConfig
from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.morphology.space import N_SPIKES, parse_levels
from powder_codesign.sim.config import Fidelity

Controller = Callable[[np.ndarray], np.ndarray]

#: The shipped table: the paper's Table I, a data file of the package.
SHIPPED_TABLE = "data/paper_table1.csv"
#: The columns a bench CSV may have; ``material`` and ``error_mg`` are required, and either ``design`` or
#: all of ``depth``, ``width``, ``spikes``.
COLUMNS = ("design", "depth", "width", "spikes", "material", "error_mg", "sd_mg", "no_dose")
PARAMETER_COLUMNS = ("depth", "width", "spikes")
_FLAGS = {"": False, "0": False, "1": True, "false": False, "true": True, "no": False, "yes": True}


# ---------------------------------------------------------------------------------------------- the bench
@dataclass(frozen=True)
class BenchMeasurement:
    """One bench measurement: the mean weighing error of *design* with *material*.

    :param design: the tool.
    :param material: the powder (a name of the material library).
    :param error_mg: mean |target − dose| over the bench's runs (mg).
    :param sd_mg: its standard deviation over the runs (``None``: not given).
    :param no_dose: the bench dispensed nothing (the error is then the whole target).
    :param name: what the table called the design (a preset name such as ``config-2``; ``None``: its key).
    """

    design: ToolDesign
    material: str
    error_mg: float
    sd_mg: float | None = None
    no_dose: bool = False
    name: str | None = None

    @property
    def key(self) -> str:
        return self.design.key

    @property
    def label(self) -> str:
        """The design's name in the table, else its key."""
        return self.name or self.design.key


@dataclass(frozen=True)
class BenchTable:
    """Bench measurements, at most one per (design, material).

    :param rows: the measurements, in the table's order.
    :param source: where they come from (a file, or the shipped table).
    :param target_mg: the dose the bench weighed (mg), where known (the shipped table: the default 15 mg).
    """

    rows: tuple[BenchMeasurement, ...]
    source: str = "bench table"
    target_mg: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "rows", tuple(self.rows))
        if not self.rows:
            raise InputError(f"{self.source}: no measurements; give at least one row")
        seen: dict[tuple[str, str], BenchMeasurement] = {}
        for row in self.rows:
            other = seen.setdefault((row.key, row.material), row)
            if other is not row:
                raise InputError(f"{self.source}: ({row.label}, {row.material}) is measured twice (as "
                                 f"{other.label} and {row.label}); give one row per design and material")

    # ------------------------------------------------------------------------------------------ reading
    @classmethod
    def shipped(cls) -> BenchTable:
        """The paper's Table I: the standard tool and Config 1–9 with seven powders, at a 15 mg target."""
        text = resources.files("powder_codesign").joinpath(SHIPPED_TABLE).read_text(encoding="utf-8")
        return cls.parse(text, f"the paper's Table I ({SHIPPED_TABLE})", target_mg=DEFAULT_TARGET_MG)

    @classmethod
    def read(cls, path: str | Path, target_mg: float | None = None, library: Any = None) -> BenchTable:
        """A user's bench CSV (the module's description gives the columns); an unreadable file or a bad row
        is an :class:`InputError` naming the file, the line and the field.

        :param target_mg: the dose the bench weighed, where known.
        :param library: the material library the powders must be in (default: the shipped one and the
            user's, :func:`~powder_codesign.sim.materials.load_library`).
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError) as exc:
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise InputError(f"{path}: not readable as a bench table ({reason})") from None
        return cls.parse(text, str(path), target_mg=target_mg, library=library)

    @classmethod
    def parse(cls, text: str, source: str, target_mg: float | None = None, library: Any = None) -> BenchTable:
        """The table in the CSV *text*; *source* names it in error messages (see :meth:`read`)."""
        from powder_codesign.sim.materials import load_library

        materials = list(library if library is not None else load_library())
        lines = [(n, line) for n, line in enumerate(text.splitlines(), 1)
                 if line.strip() and not line.lstrip().startswith("#")]
        if not lines:
            raise InputError(f"{source}: no header line; the columns are {', '.join(COLUMNS)}")
        header_line, header_text = lines[0]
        header = [name.strip().lower() for name in next(csv.reader([header_text]))]
        where = f"{source}, line {header_line}"
        unknown = [name for name in header if name not in COLUMNS]
        if unknown or len(set(header)) != len(header):
            raise InputError(f"{where}: header {header_text.strip()!r}: "
                             + (f"unknown column(s) {', '.join(map(repr, unknown))}" if unknown
                                else "a column is named twice") + f"; the columns are {', '.join(COLUMNS)}")
        has_parameters = all(name in header for name in PARAMETER_COLUMNS)
        missing = [name for name in ("material", "error_mg") if name not in header]
        if "design" not in header and not has_parameters:
            missing.append("design (or depth, width, spikes)")
        if missing:
            raise InputError(f"{where}: missing column(s) {', '.join(missing)}; the columns are "
                             f"{', '.join(COLUMNS)}")
        rows = []
        lines_of: dict[tuple[str, str], int] = {}
        for number, line in lines[1:]:
            cells = next(csv.reader([line]))
            where = f"{source}, line {number}"
            if len(cells) != len(header):
                raise InputError(f"{where}: {len(cells)} cells where the header has {len(header)} "
                                 f"({', '.join(header)}); quote a field that holds commas")
            row = dict(zip(header, (c.strip() for c in cells)))
            measurement = _measurement(row, where, has_parameters, materials)
            first = lines_of.setdefault((measurement.key, measurement.material), number)
            if first != number:
                raise InputError(f"{where}: ({measurement.label}, {measurement.material}) is measured again "
                                 f"(first on line {first}); give one row per design and material")
            rows.append(measurement)
        if not rows:
            raise InputError(f"{source}: a header but no measurements")
        return cls(tuple(rows), source, target_mg)

    def csv_text(self) -> str:
        """The table as a bench CSV that :meth:`read` reads back (designs by their names, else keys)."""
        text = io.StringIO()
        writer = csv.writer(text, lineterminator="\n")
        writer.writerow(["design", "material", "error_mg", "sd_mg", "no_dose"])
        for row in self.rows:
            writer.writerow([row.label, row.material, repr(row.error_mg),
                             "" if row.sd_mg is None else repr(row.sd_mg), int(row.no_dose)])
        return text.getvalue()

    # ------------------------------------------------------------------------------------------ views
    @property
    def designs(self) -> dict[str, str]:
        """Design key → its name in the table, in the table's order."""
        return {row.key: row.label for row in self.rows}

    @property
    def materials(self) -> tuple[str, ...]:
        """The powders, in the order they first appear."""
        return tuple(dict.fromkeys(row.material for row in self.rows))

    def design(self, key: str) -> ToolDesign:
        return next(row.design for row in self.rows if row.key == key)

    def materials_of(self, key: str) -> tuple[str, ...]:
        """The powders the design *key* was measured with."""
        return tuple(row.material for row in self.rows if row.key == key)

    def measurement(self, key: str, material: str) -> BenchMeasurement:
        return next(row for row in self.rows if row.key == key and row.material == material)

    def select(self, designs: Sequence[str] | None = None, materials: Sequence[str] | None = None) -> BenchTable:
        """The measurements of some designs (their names in the table or keys) and some powders; a name the
        table does not hold is an :class:`InputError` that lists the table's."""
        keys = list(self.designs)
        if designs is not None:
            by_name = {**{label.lower(): k for k, label in self.designs.items()}, **{k.lower(): k for k in keys}}
            unknown = [d for d in designs if d.strip().lower() not in by_name]
            if unknown:
                raise InputError(f"designs: {', '.join(map(repr, unknown))} not in {self.source}; choose from "
                                 f"{', '.join(self.designs.values())}")
            keys = list(dict.fromkeys(by_name[d.strip().lower()] for d in designs))
        chosen = list(self.materials)
        if materials is not None:
            unknown = [m for m in materials if m not in self.materials]
            if unknown:
                raise InputError(f"materials: {', '.join(map(repr, unknown))} not in {self.source}; choose from "
                                 f"{', '.join(self.materials)}")
            chosen = list(materials)
        rows = tuple(row for key in keys for row in self.rows if row.key == key and row.material in chosen)
        if not rows:
            raise InputError(f"{self.source}: no measurement of the designs {', '.join(keys)} with "
                             f"{', '.join(chosen)}")
        return dataclasses.replace(self, rows=rows)


def _number(row: Mapping[str, str], name: str, where: str, required: bool = True) -> float | None:
    text = row.get(name, "")
    if not text and not required:
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value < 0:
        raise InputError(f"{where}: {name}: {text!r} is not a number ≥ 0 (mg)")
    return value


def _design(row: Mapping[str, str], where: str, has_parameters: bool) -> tuple[ToolDesign, str | None]:
    """The design of a CSV row and its name (a preset's; ``None`` for a key or parameters)."""
    from powder_codesign.morphology.presets import PRESETS

    name = row.get("design", "")
    given = [p for p in PARAMETER_COLUMNS if row.get(p)]
    if name and given:
        raise InputError(f"{where}: design {name!r} and {', '.join(given)} both given; give a design name or key, "
                         f"or depth, width and spikes")
    if name:
        if name.lower() in PRESETS:
            return PRESETS[name.lower()], name.lower()
        if not re.fullmatch(r"d[\d.]+-w[\d.]+-s\d+", name):
            raise InputError(f"{where}: design: {name!r} is neither a named design ({', '.join(PRESETS)}) nor a "
                             f"design key like 'd1.10-w0.70-s00011111111000'")
        try:
            return ToolDesign.from_key(name), None
        except InputError as exc:
            raise InputError(f"{where}: design: {exc}") from None
    if not has_parameters or len(given) < len(PARAMETER_COLUMNS):
        raise InputError(f"{where}: no design; give a design name or key, or depth, width and spikes")
    spikes = row["spikes"]
    try:
        if re.fullmatch(rf"\d{{{N_SPIKES}}}", spikes):  # the key's digits, in thirds
            levels: tuple[float, ...] = tuple(int(c) / 3 for c in spikes)
        else:
            levels = parse_levels(spikes.replace(";", " "), "spikes")
        return ToolDesign(row["depth"], row["width"], levels), None  # type: ignore[arg-type]  (checked there)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def _measurement(row: Mapping[str, str], where: str, has_parameters: bool, materials: Sequence[str]
                 ) -> BenchMeasurement:
    design, name = _design(row, where, has_parameters)
    material = row["material"]
    if material not in materials:
        raise InputError(f"{where}: material: {material!r} is not in the material library; choose one of "
                         f"{', '.join(materials)} (or add it: 'powder-codesign materials calibrate')")
    flag = row.get("no_dose", "").lower()
    if flag not in _FLAGS:
        raise InputError(f"{where}: no_dose: {row['no_dose']!r} must be 0 or 1 (or empty)")
    error = _number(row, "error_mg", where)
    assert error is not None
    return BenchMeasurement(design, material, error, _number(row, "sd_mg", where, required=False),
                            _FLAGS[flag], name)


# ---------------------------------------------------------------------------------------------- controllers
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

    # ------------------------------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types; the agreements and per-design means too (for the reader: recomputed when read)."""
        return {"rows": [r.to_dict() for r in self.rows],
                "per_material": {m: a.to_dict() for m, a in self.per_material.items()},
                "overall": self.overall.to_dict(), "common_materials": list(self.common_materials),
                "per_design": self.per_design(), "fidelity": self.fidelity,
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
