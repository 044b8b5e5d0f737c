"""Entry point of the ``powder-codesign`` command."""

from __future__ import annotations

import sys

import click

from powder_codesign import __version__
from powder_codesign.cli.common import run_cli
from powder_codesign.cli.demo import demo
from powder_codesign.cli.deploy import deploy_command, export_policy_command
from powder_codesign.cli.design import design
from powder_codesign.cli.materials import materials
from powder_codesign.cli.report import report_command
from powder_codesign.cli.search import grid_command, search_command
from powder_codesign.cli.simulate import simulate
from powder_codesign.cli.train import evaluate_command, train_command


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="powder-codesign")
def cli() -> None:
    """Co-design a powder-dispensing tool and the policy that uses it.

    Units: millimetres, milligrams, seconds, degrees.
    """


cli.add_command(design)
cli.add_command(demo)
cli.add_command(simulate)
cli.add_command(materials)
cli.add_command(train_command)
cli.add_command(evaluate_command)
cli.add_command(grid_command)
cli.add_command(search_command)
cli.add_command(report_command)
cli.add_command(export_policy_command)
cli.add_command(deploy_command)


def main(argv: list[str] | None = None) -> None:
    sys.exit(run_cli(cli, argv))


if __name__ == "__main__":
    main()
