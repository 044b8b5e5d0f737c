"""A bench's measurements of weighing errors (:class:`BenchTable`): the paper's Table I shipped with the package
(:meth:`BenchTable.shipped`: the standard tool and Config 1–9, seven powders, a 15 mg target, 10 runs each)
or a user's own CSV (:meth:`BenchTable.read`), for :mod:`powder_codesign.analysis.validation`.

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
import io
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from powder_codesign.env.task import DEFAULT_TARGET_MG
from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.morphology.space import N_SPIKES, parse_levels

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
