"""Issue 31, item 5: the --help texts and the docs state the code's constants (read from the code, never
copied into the test)."""

from __future__ import annotations

import re
from pathlib import Path

from click.testing import CliRunner

from powder_codesign.cli.main import cli
from powder_codesign.env.task import TaskConfig
from powder_codesign.sim.rollout import action_limits

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_simulate_help_states_the_step_limits_check_actions_enforces():
    text = " ".join(CliRunner().invoke(cli, ["simulate", "--help"]).output.split())
    incline, shake = action_limits()
    match = re.search(r"at most ([\d.]+)° and ([\d.]+) mm a step", text)
    assert match, text
    assert float(match[1]) == float(f"{incline:.3g}") and float(match[2]) == float(f"{shake:.3g}")


def test_deploy_docs_state_the_tasks_action_scaling():
    text = " ".join((DOCS / "deploy.md").read_text(encoding="utf-8").split())
    task = TaskConfig()
    incline = re.search(r"incline = a0 × ([\d.]+)°", text)
    shake = re.search(r"shake = \(a1 \+ 1\) / 2 × ([\d.]+) mm", text)
    assert incline and shake
    assert float(incline[1]) == task.max_incline_deg and float(shake[1]) == task.max_shake_mm


def test_json_output_is_strict_json_without_nan_or_infinity(capsys):
    import json
    import math

    from powder_codesign.cli.common import emit

    emit({"a": math.nan, "b": [1.0, math.inf, {"c": -math.inf}], "d": (2.5,)}, True, str)

    def refuse(name: str):
        raise AssertionError(f"{name} in --json output")

    assert json.loads(capsys.readouterr().out, parse_constant=refuse) == {"a": None, "b": [1.0, None, {"c": None}],
                                                                          "d": [2.5]}
