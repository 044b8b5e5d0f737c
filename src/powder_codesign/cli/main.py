"""Entry point of the ``powder-codesign`` command (also ``python -m powder_codesign``).

Subcommands are imported when they run, not when the group is listed: ``powder-codesign --help`` stays fast
(the simulator, torch, matplotlib and the drivers load only for the job that needs them).
"""

from __future__ import annotations

import importlib
import sys

import click

from powder_codesign import __version__
from powder_codesign.cli.common import run_cli

#: name → (module, attribute, one-line help). The one-line help is what ``--help`` lists without importing
#: the module; tests/cli/test_vocabulary.py checks it is the command's own first docstring line.
COMMANDS: dict[str, tuple[str, str, str]] = {
    "demo": ("demo", "demo", "A short co-design search on its defaults, then its best tool against the standard one."),
    "deploy": ("deploy", "deploy_command", "Dispense one dose in the closed loop: balance → policy → robot."),
    "design": ("design", "design", "Tool designs: show their figures, export STL/PNG/JSON, list the presets."),
    "evaluate": ("train", "evaluate_command",
                "Evaluate a trained policy (or the scripted baseline): the error per material and L."),
    "export-policy": ("deploy", "export_policy_command",
                     "Export a trained policy's deterministic action to ONNX, checked against PyTorch."),
    "final": ("final", "final_command",
              "The final protocol: the top designs with more seeds against the standard tool, paired, per powder."),
    "grid": ("search", "grid_command", "Grid search: train every grid design with n seeds, evaluate both fidelities."),
    "materials": ("materials", "materials",
                 "Powders: list the calibrated library, run the angle-of-repose test, calibrate or check powders."),
    "report": ("report", "report_command", "Write a run's self-contained HTML report, figures and tables."),
    "search": ("search", "search_command",
              "BOHB co-design search (SMAC3, Hyperband, n seeds per trial); progress on stderr."),
    "shake-test": ("shake_test", "shake_test_command",
                   "Measure the shake a real arm executes: peak acceleration and Γ from its own pose readings, "
                   "against the twin's."),
    "simulate": ("simulate", "simulate",
                "Run the powder simulator through scripted actions; write the mass curve and an animation."),
    "train": ("train", "train_command",
              "Train (or resume) a policy (SAC, TQC, CrossQ or DroQ) for one design and seed; progress on stderr."),
    "tune-baseline": ("train", "tune_baseline_command",
                      "Tune the scripted baseline's gains for one design by a small search; the best gains and L."),
    "validate": ("validate", "validate_command",
                 "The twin against real-bench measurements: Spearman, Kendall and the error gap per powder and "
                 "overall."),
}


class LazyGroup(click.Group):
    """A group whose subcommands are imported on first use (see :data:`COMMANDS`)."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module, attribute, _ = COMMANDS[name]
        return getattr(importlib.import_module(f"powder_codesign.cli.{module}"), attribute)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, COMMANDS[name][2]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="powder-codesign")
@click.option("-v", "--verbose", count=True, help="More messages (-v: details; with it an internal error shows its "
                                                  "traceback).")
@click.option("-q", "--quiet", is_flag=True, help="Only warnings and errors on stderr (no progress).")
def cli(verbose: int, quiet: bool) -> None:
    """Co-design a powder-dispensing tool and the policy that uses it.

    Units: millimetres, milligrams, seconds, degrees. Exit codes: 0 done, 1 an internal error (or a dose
    that aborted), 2 bad arguments or input.
    """
    from powder_codesign.utils.log import configure

    if verbose and quiet:
        raise click.UsageError("-v and -q exclude each other")
    configure(-1 if quiet else verbose)


def main(argv: list[str] | None = None) -> None:
    sys.exit(run_cli(cli, argv))


if __name__ == "__main__":
    main()
