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


README = DOCS.parent / "README.md"


def _flat(path: Path) -> str:
    return " ".join(path.read_text(encoding="utf-8").split())


def test_the_readme_states_the_tasks_action_range_steps_and_pitch_range():
    from powder_codesign.sim.simulator import MAX_PITCH_DEG

    text, task = _flat(README), TaskConfig()
    match = re.search(r"pitch change ±([\d.]+)° and a shake of 0–([\d.]+) mm \(the pitch is kept in \[0°, "
                      r"([\d.]+)°\].*?\); (\d+) steps", text)
    assert match, "the README's task paragraph changed its wording"
    assert (float(match[1]), float(match[2]), float(match[3]), int(match[4])) == (
        task.max_incline_deg, task.max_shake_mm, MAX_PITCH_DEG, task.steps)


def test_the_environments_docstring_states_the_tasks_scaling():
    from powder_codesign.env.weighing import PowderWeighingEnv
    from powder_codesign.sim.simulator import MAX_PITCH_DEG

    text, task = " ".join(PowderWeighingEnv.__doc__.split()), TaskConfig()
    incline = re.search(r"changes the pitch by ``a\[0\] × ([\d.]+)°``", text)
    shake = re.search(r"retraction ``\(a\[1\] \+ 1\) / 2 × ([\d.]+) mm``", text)
    pitch = re.search(r"pitch / ([\d.]+)°", text)
    assert incline and shake and pitch, text
    assert (float(incline[1]), float(shake[1]), float(pitch[1])) == (task.max_incline_deg, task.max_shake_mm,
                                                                     MAX_PITCH_DEG)


def test_the_readme_states_simulates_default_actions_and_step_timing():
    from powder_codesign.sim.motion import MotionConfig
    from powder_codesign.sim.rollout import DEFAULT_ACTIONS

    text, timing = _flat(README), MotionConfig()
    default = re.search(r"the default is (\w+) maximal steps, ([\d.]+)° and ([\d.]+) mm", text)
    times = re.search(r"a ([\d.]+)° incline in ([\d.]+) s, a ([\d.]+) mm shake out and back in ([\d.]+) s each way",
                      text)
    assert default and times
    words = {"ten": 10, "five": 5, "twenty": 20}
    assert [(float(default[2]), float(default[3]))] * words[default[1]] == list(DEFAULT_ACTIONS)
    assert (float(times[2]), float(times[4])) == (timing.incline_time, timing.retract_time) == (
        timing.incline_time, timing.return_time)


def test_the_docs_name_the_settings_a_resume_may_change():
    from powder_codesign.search.config import GRID_UNUSED_FIELDS, RESUMABLE_FIELDS

    text = _flat(DOCS / "search.md")
    match = re.search(r"a resume must match, except ([\w, ]+?): otherwise", text)
    assert match
    assert set(re.split(r", | and ", match[1])) == set(RESUMABLE_FIELDS)
    match = re.search(r"a grid resumes whatever the settings it does not use are: ([\w, ]+?)\)", text)
    assert match and set(re.split(r", | and ", match[1])) == set(GRID_UNUSED_FIELDS)


def test_the_reliability_notes_count_the_bounded_options_as_the_command_tree_has_them():
    from tests.hardening.test_bounds import NUMERIC, _commands

    match = re.search(r"every int/float option of every command \((\d+) in (\d+) commands\)", _flat(DOCS /
                                                                                              "reliability.md"))
    assert match
    assert (int(match[1]), int(match[2])) == (len(NUMERIC), len(list(_commands())))
