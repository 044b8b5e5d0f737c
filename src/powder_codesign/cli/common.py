"""Shared CLI plumbing: one-line errors with exit code 2, ``--json`` output, design options."""

from __future__ import annotations

import json
import math
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.morphology.space import parse_levels
from powder_codesign.utils import checks


class Seed(click.ParamType):
    """A ``--seed``: :func:`powder_codesign.utils.checks.seed` (0 … 2³²−1), the check configs and the API use."""

    name = "SEED"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> int:
        if checks.is_integer(value):
            number = value
        else:
            try:
                number = int(str(value).strip(), 10)
            except ValueError:
                self.fail(f"{value!r} is not an integer; allowed are 0 … {checks.MAX_SEED}", param, ctx)
        try:
            return checks.seed(number, "seed")
        except InputError as error:
            self.fail(str(error).removeprefix("seed: "), param, ctx)


#: The type of every subcommand's ``--seed``.
SEED = Seed()


class Bounded(click.ParamType):
    """A numeric option checked by :func:`powder_codesign.utils.checks.number`, the check configs and the API
    use: finite (no NaN or ±inf, which click's ranges let through) and within its bounds; with *integer* a
    count (``0x``, ``1.5`` or ``1e3`` are refused)."""

    def __init__(self, low: float = -math.inf, high: float = math.inf, *, integer: bool = False,
                 low_open: bool = False, high_open: bool = False):
        self.name = "INTEGER" if integer else "FLOAT"
        self.low, self.high, self.integer, self.low_open, self.high_open = low, high, integer, low_open, high_open

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> float | int:
        value_ok = checks.is_integer(value) if self.integer else checks.is_number(value)
        if not value_ok:
            text = str(value).strip()
            try:
                value = int(text, 10) if self.integer else float(text)
            except ValueError:
                self.fail(f"{text!r} is not {'an integer' if self.integer else 'a number'}", param, ctx)
        try:
            return checks.number(value, "value", self.low, self.high, low_open=self.low_open,
                                 high_open=self.high_open, integer=self.integer)
        except InputError as error:
            self.fail(str(error).removeprefix("value: "), param, ctx)

    def get_metavar(self, param: click.Parameter, ctx: click.Context | None = None) -> str:
        """The kind and its range in ``--help``, e.g. ``INTEGER [1, 100000]``."""
        if self.low == -math.inf and self.high == math.inf:
            return self.name
        return f"{self.name} {checks.interval(self.low, self.high, self.low_open, self.high_open)}"

    def __repr__(self) -> str:
        return f"Bounded({self.low}, {self.high}, integer={self.integer})"


def count(high: int, low: int = 1) -> Bounded:
    """The type of a count option: an integer in *low* … *high* (a ``checks.MAX_*`` bound)."""
    return Bounded(low, high, integer=True)


def comma_names(text: str | None, option: str, what: str = "name") -> tuple[str, ...] | None:
    """A comma-separated list option (``--materials a,b``): ``None`` when not given; empty, with an empty
    item or an item twice it is refused (never read as "all")."""
    if text is None:
        return None
    try:
        return checks.comma_list(text, option, what)
    except InputError as error:
        raise click.BadParameter(str(error).removeprefix(f"{option}: "), param_hint=option) from None


def fidelity_option(help: str, default: str | None = "training") -> Callable[..., Any]:
    """Every subcommand's ``--fidelity``: one of the fidelity names (default: the training fidelity)."""
    from powder_codesign.sim.config import FIDELITY_NAMES

    default = FIDELITY_NAMES[0] if default == "training" else default
    return click.option("--fidelity", type=click.Choice(FIDELITY_NAMES), default=default,
                        show_default=default is not None, help=help)

JSON_OPTION = click.option(
    "--json", "as_json", is_flag=True, help="Print exactly one JSON object on stdout (progress goes to stderr)."
)


#: The one default output root: every job writes below it unless told otherwise (``runs/<job>``).
OUTPUT_ROOT = Path("runs")


def out_option(job: str, help: str) -> Callable[..., Any]:
    """Every subcommand's ``--out FOLDER``, defaulting to ``runs/<job>``."""
    return click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=OUTPUT_ROOT / job,
                        show_default=True, help=help)


def progress_bar(total: int, unit: str, desc: str):
    """A progress bar with its rate and ETA on stderr (tqdm); silent under ``-q`` or when stderr is not a
    terminal and nothing asked for it (a log file then gets the lines of :func:`progress` instead)."""
    import sys

    from tqdm import tqdm

    from powder_codesign.utils.log import verbosity

    return tqdm(total=total, unit=unit, desc=desc, file=sys.stderr, dynamic_ncols=True, leave=False,
                disable=verbosity() < 0 or not sys.stderr.isatty())


def json_safe(value: Any) -> Any:
    """*value* with every NaN or infinite number replaced by ``null``: ``--json`` prints strict JSON, which has
    no NaN or Infinity (a missing value reads as ``null``)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def emit(result: dict[str, Any], as_json: bool, human: Callable[[dict[str, Any]], str]) -> None:
    """Print *result* as one JSON object, or as the human-readable text *human* makes of it."""
    if as_json:
        click.echo(json.dumps(json_safe(result), sort_keys=True, allow_nan=False))
    else:
        click.echo(human(result))


def progress(message: str) -> None:
    """A progress line on stderr (never on stdout, which ``--json`` keeps clean), through the package's
    logger: ``-q`` silences it."""
    from powder_codesign.utils.log import stderr_log

    stderr_log(message)


def design_options(func: Callable[..., Any]) -> Callable[..., Any]:
    """Options that choose a design: ``--preset`` or ``--depth/--width/--spikes``."""
    options = [
        click.option(
            "--preset",
            default=None,
            metavar="NAME",
            help="A named design (see 'design list'), e.g. standard, config-2, simbohb-b.",
        ),
        click.option("--depth", type=Bounded(), default=None, help="Depth scale in [0.7, 1.5] (default 1)."),
        click.option("--width", type=Bounded(), default=None, help="Width scale in [0.7, 1.5] (default 1)."),
        click.option(
            "--spikes",
            default=None,
            metavar="LEVELS",
            help="14 spike levels from the tip counter-clockwise, each 0, 1/3, 2/3 or 1 "
            "(0.33/0.66 accepted), comma-separated (default: no spikes).",
        ),
    ]
    for option in reversed(options):
        func = option(func)
    return func


def resolve_design(preset: str | None, depth: float | None, width: float | None, spikes: str | None) -> ToolDesign:
    """The design the options describe (a preset excludes the explicit parameters)."""
    if preset is not None:
        if depth is not None or width is not None or spikes is not None:
            raise click.UsageError("--preset cannot be combined with --depth/--width/--spikes")
        return ToolDesign.preset(preset)
    levels = parse_levels(spikes) if spikes is not None else (0.0,) * 14
    return ToolDesign(1.0 if depth is None else depth, 1.0 if width is None else width, levels)


def library_option() -> Callable[..., Any]:
    """Every subcommand's ``--library FILE``."""
    return click.option("--library", type=click.Path(dir_okay=False, path_type=Path), default=None,
                        help="Material library file (default: read the shipped library with the user's merged over "
                             "it; write the user library; see 'materials list').")


def powder_options(func: Callable[..., Any]) -> Callable[..., Any]:
    """Options that choose a powder: ``--material`` and ``--parameter-set``, or explicit parameters
    (``--friction``, ``--cohesion``, ``--wall-friction``), with ``--library``: the same names and meanings in
    every subcommand."""
    options = [
        click.option("--material", default=None, metavar="NAME", help="A powder of the material library."),
        click.option("--parameter-set", type=count(checks.MAX_REPEATS, 0), default=0, show_default=True,
                     help="Which calibrated parameter set of --material."),
        click.option("--friction", type=Bounded(0), default=None,
                     help="Instead of --material: static friction between particles (dynamic 0.8 ×); the other "
                          "parameters keep their defaults."),
        click.option("--cohesion", type=Bounded(0, 1), default=None,
                     help="Instead of --material: cohesion stiffness in [0, 1] (default 0)."),
        click.option("--wall-friction", type=Bounded(0), default=None,
                     help="Instead of --material: static friction against the tool (dynamic 0.8 ×; default 0.5)."),
        library_option(),
    ]
    for option in reversed(options):
        func = option(func)
    return func


def resolve_powder(material: str | None, parameter_set: int, friction: float | None, cohesion: float | None,
                   wall_friction: float | None, library: Path | None, default: str | None = None,
                   fidelity: str | None = None):
    """The particle parameters :func:`powder_options` ask for and a label (``sand (parameter set 0)`` or
    ``None`` for explicit parameters); *default*: the material when none is given; a material's parameters
    are *fidelity*'s (default: the training fidelity's; its library, which must be calibrated at its stepping)."""
    from powder_codesign.sim.config import FIDELITY_NAMES, fidelity_config
    from powder_codesign.sim.materials import ParticleParams, load_library

    fidelity = fidelity or FIDELITY_NAMES[0]

    explicit = {"--friction": friction, "--cohesion": cohesion, "--wall-friction": wall_friction}
    if any(v is not None for v in explicit.values()):
        if material is not None:
            raise click.UsageError("give at most one of --material and --friction/--cohesion/--wall-friction")
        return ParticleParams.from_friction(friction, cohesion, wall_friction), None
    name = material or default
    if name is None:
        raise click.UsageError("give --material NAME or particle parameters (--friction, --cohesion, "
                               "--wall-friction)")
    try:
        found_library = load_library(library, fidelity)
        found_library.check(fidelity_config(fidelity))
        found = found_library.material(name)
    except FileNotFoundError as exc:
        raise click.UsageError(f"--material {name}: {exc}, or give --friction/--cohesion instead") from None
    if not found.parameter_sets:
        raise InputError(f"material: {name!r} has no calibrated parameter sets; run 'powder-codesign materials "
                         "calibrate' or give --friction/--cohesion")
    if parameter_set >= len(found.parameter_sets):
        raise click.BadParameter(f"{parameter_set} is not a parameter set of {name!r}; choose 0–"
                                 f"{len(found.parameter_sets) - 1}", param_hint="--parameter-set")
    return found.parameter_sets[parameter_set], name


def one_line(text: str) -> str:
    """*text* on one line (an error message is one line on stderr)."""
    return " ".join(text.split())


def run_cli(group: click.Group, argv: list[str] | None = None) -> int:
    """Run *group*. Bad arguments and bad input (click's errors, :class:`~powder_codesign.errors.InputError`,
    a file that cannot be read or written) are one line on stderr and exit code 2; any other exception is an
    internal error: one line and exit code 1, its traceback on stderr with ``-v``."""
    from powder_codesign.utils.log import verbosity

    try:
        result = group.main(args=argv, prog_name="powder-codesign", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.exceptions.Abort:
        click.echo("powder-codesign: aborted", err=True)
        return 130
    except click.ClickException as exc:
        click.echo(f"powder-codesign: error: {exc.format_message()}", err=True)
        return 2
    except InputError as exc:  # CheckpointError, PolicyFileError and MotionLimitError are ones too
        click.echo(f"powder-codesign: error: {one_line(str(exc))}", err=True)
        return 2
    except OSError as exc:  # an unwritable output, a missing input: the file and the reason, no traceback
        where = f"{exc.filename}: " if exc.filename else ""
        click.echo(f"powder-codesign: error: {where}{one_line(exc.strerror or str(exc))}", err=True)
        return 2
    except Exception as exc:  # a bug, not the user's input
        if verbosity() > 0:
            traceback.print_exc()
        click.echo(f"powder-codesign: internal error: {type(exc).__name__}: {one_line(str(exc))[:500]} (a bug; "
                   f"{'the traceback is above' if verbosity() > 0 else 'rerun with -v for its traceback'})", err=True)
        return 1
    return result if isinstance(result, int) else 0
