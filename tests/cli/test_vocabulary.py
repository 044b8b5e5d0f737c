"""One CLI vocabulary: walk the click tree and check that the same thing has the same name, the same help
and the same default root everywhere, that every job takes --seed, and that --help loads nothing heavy."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import click
import pytest

from powder_codesign.cli.common import OUTPUT_ROOT
from powder_codesign.cli.main import COMMANDS, cli

#: Options that mean one thing: the same help text wherever they appear.
SHARED = ("--json", "--preset", "--depth", "--width", "--spikes", "--material", "--parameter-set", "--friction",
          "--cohesion", "--wall-friction", "--library", "--settings", "--config", "--resume", "--materials",
          "--target-mg")
#: Names that were used for things that now have one name.
RETIRED = ("--path", "--set", "--run-dir", "--run-folder")
#: Jobs with random streams: each takes --seed.
JOBS = ("train", "evaluate", "tune-baseline", "search", "grid", "demo", "simulate", "deploy", "materials aor",
        "materials calibrate", "materials check")


def _commands(group: click.Group = cli, prefix: str = "") -> dict[str, click.Command]:
    ctx = click.Context(group)
    found: dict[str, click.Command] = {}
    for name in group.list_commands(ctx):
        command = group.get_command(ctx, name)
        assert command is not None, name
        path = f"{prefix}{name}"
        if isinstance(command, click.Group):
            found.update(_commands(command, f"{path} "))
        else:
            found[path] = command
    return found


COMMANDS_BY_PATH = _commands()


def _options(command: click.Command) -> dict[str, click.Option]:
    return {name: p for p in command.params if isinstance(p, click.Option) for name in p.opts if name.startswith("--")}


def test_the_group_lists_each_command_with_its_own_first_help_line():
    ctx = click.Context(cli)
    for name, (_, _, short) in COMMANDS.items():
        command = cli.get_command(ctx, name)
        assert command.help.strip().splitlines()[0] == short, name


def test_shared_options_have_one_name_and_one_help_text():
    helps: dict[str, set[str]] = {}
    for command in COMMANDS_BY_PATH.values():
        for name, option in _options(command).items():
            if name in SHARED:
                helps.setdefault(name, set()).add(option.help)
            assert name not in RETIRED
    assert {"--json", "--preset", "--material", "--friction", "--library", "--settings"} <= set(helps)
    assert {name: texts for name, texts in helps.items() if len(texts) > 1} == {}


def test_preset_is_a_design_and_settings_a_search_preset():
    for path, command in COMMANDS_BY_PATH.items():
        options = _options(command)
        if "--preset" in options:
            assert "design" in options["--preset"].help, path
        if "--settings" in options:
            assert path in ("search", "grid"), path


def test_every_job_takes_a_seed_and_runs_are_named_by_run():
    for job in JOBS:
        assert "--seed" in _options(COMMANDS_BY_PATH[job]), job
    for path, command in COMMANDS_BY_PATH.items():
        arguments = [p.name for p in command.params if isinstance(p, click.Argument)]
        assert not any("run" in a for a in arguments), path  # a run folder is always --run
    for path in ("evaluate", "export-policy", "report"):
        assert "--run" in _options(COMMANDS_BY_PATH[path]), path


def test_outputs_default_below_one_root():
    for path, command in COMMANDS_BY_PATH.items():
        out = _options(command).get("--out")
        if out is not None and isinstance(out.default, (str, Path)):
            assert Path(out.default).parts[0] == str(OUTPUT_ROOT), path


def test_help_loads_nothing_heavy():
    # its time is measured by benchmarks/cli_startup.py, not asserted here (no wall-clock bounds in tests)
    code = ("import sys\n"
            "from powder_codesign.cli.main import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "heavy = ['torch', 'matplotlib', 'numba', 'stable_baselines3', 'sklearn', 'ConfigSpace', 'smac', "
            "'powder_codesign.sim.kernels', 'powder_codesign.deploy']\n"
            "print([m for m in heavy if m in sys.modules], file=sys.stderr)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "Commands:" in proc.stdout, proc.stderr
    assert proc.stderr.strip() == "[]"


def test_python_m_runs_the_command():
    proc = subprocess.run([sys.executable, "-m", "powder_codesign", "--version"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0 and "powder-codesign" in proc.stdout


@pytest.mark.parametrize("flag", ["-q", "-v"])
def test_verbosity_flags_are_accepted(flag, capsys):
    from powder_codesign.cli.common import run_cli
    from powder_codesign.utils.log import configure

    try:
        assert run_cli(cli, [flag, "design", "show", "--preset", "standard", "--json"]) == 0
    finally:
        configure(0)
    assert capsys.readouterr().out.startswith("{")


def test_bad_input_is_exit_2_not_an_internal_error(capsys, tmp_path):
    from powder_codesign.cli.common import run_cli

    assert run_cli(cli, ["design", "show", "--depth", "9"]) == 2
    assert "depth_scale" in capsys.readouterr().err
    broken = tmp_path / "lib.json"
    broken.write_text('{"version": 1, "settings": {}, "materials": [{"name": "x", "aor_deg": 30, '
                      '"parameter_sets": [], "measured_aor_deg": []}]}')
    # a library powder without parameter sets: an input error, not a crash
    assert run_cli(cli, ["simulate", "--material", "x", "--library", str(broken), "--out", str(tmp_path)]) == 2
    capsys.readouterr()


def test_a_genuine_internal_error_is_exit_1_one_line_and_its_traceback_with_v(capsys, monkeypatch):
    # a bug inside a command (not the user's input): the real entry point turns it into exit code 1 and
    # one line naming the exception; -v puts its traceback above that line (cli/common.py run_cli)
    from powder_codesign.cli import materials
    from powder_codesign.cli.common import run_cli

    def broken_rows(library):
        raise RuntimeError("rows of the library could not be built")

    monkeypatch.setattr(materials, "library_rows", broken_rows)
    assert run_cli(cli, ["materials", "list", "--json"]) == 1
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert lines == ["powder-codesign: internal error: RuntimeError: rows of the library could not be built "
                     "(a bug; rerun with -v for its traceback)"]
    assert run_cli(cli, ["-v", "materials", "list", "--json"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == "Traceback (most recent call last):" and "in broken_rows" in "\n".join(err)
    assert err[-1] == ("powder-codesign: internal error: RuntimeError: rows of the library could not be built "
                       "(a bug; the traceback is above)")
    assert sum(line.startswith("powder-codesign:") for line in err) == 1
    monkeypatch.undo()
    assert run_cli(cli, ["materials", "list", "--json"]) == 0  # and the verbosity is back to the default
    capsys.readouterr()
