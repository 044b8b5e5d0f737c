"""Shared CLI plumbing: one-line errors with exit code 2, ``--json`` output, design options."""

from __future__ import annotations

import json
from collections.abc import Callable
from fractions import Fraction
from typing import Any

import click

from powder_codesign.morphology import ToolDesign

JSON_OPTION = click.option(
    "--json", "as_json", is_flag=True, help="Print exactly one JSON object on stdout (progress goes to stderr)."
)


def emit(result: dict[str, Any], as_json: bool, human: Callable[[dict[str, Any]], str]) -> None:
    """Print *result* as one JSON object, or as the human-readable text *human* makes of it."""
    if as_json:
        click.echo(json.dumps(result, sort_keys=True))
    else:
        click.echo(human(result))


def progress(message: str) -> None:
    """A progress line on stderr (never on stdout, which ``--json`` keeps clean)."""
    click.echo(message, err=True)


def parse_levels(text: str) -> tuple[float, ...]:
    """Spike levels from ``"0,0.33,0.66,1,…"`` (commas or spaces; fractions like 1/3 allowed)."""
    parts = [p for p in text.replace(",", " ").split() if p]
    try:
        return tuple(float(Fraction(p)) for p in parts)
    except (ValueError, ZeroDivisionError):
        raise ValueError(f"spikes: {text!r} is not a list of 14 numbers such as '0,0.33,0.66,1,…'") from None


def design_options(func: Callable[..., Any]) -> Callable[..., Any]:
    """Options that choose a design: ``--preset`` or ``--depth/--width/--spikes``."""
    options = [
        click.option(
            "--preset",
            default=None,
            metavar="NAME",
            help="A named design (see 'design list'), e.g. standard, config-2, simbohb-b.",
        ),
        click.option("--depth", type=float, default=None, help="Depth scale in [0.7, 1.5] (default 1)."),
        click.option("--width", type=float, default=None, help="Width scale in [0.7, 1.5] (default 1)."),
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


def one_line(text: str) -> str:
    """*text* on one line (an error message is one line on stderr)."""
    return " ".join(text.split())


def run_cli(group: click.Group, argv: list[str] | None = None) -> int:
    """Run *group*; bad arguments and invalid values become one line on stderr and exit code 2."""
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
    except ValueError as exc:  # CheckpointError is one too
        click.echo(f"powder-codesign: error: {one_line(str(exc))}", err=True)
        return 2
    except OSError as exc:  # an unwritable output, a missing input: the file and the reason, no traceback
        where = f"{exc.filename}: " if exc.filename else ""
        click.echo(f"powder-codesign: error: {where}{one_line(exc.strerror or str(exc))}", err=True)
        return 2
    return result if isinstance(result, int) else 0
