"""Issue 31, item 2: every numeric option and count is bounded by one mechanism (``utils.checks.number`` /
``count``; on the command line the click type ``cli.common.Bounded``), and every seed that enters the Python
API goes through ``utils.checks.seed``. The options are found by walking the real command tree, so a new
option without a bound fails here."""

from __future__ import annotations

import math

import click
import numpy as np
import pytest

from powder_codesign.cli.common import Bounded
from powder_codesign.cli.main import cli
from powder_codesign.deploy import SimulatedRobot
from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.search import SearchConfig
from powder_codesign.sim import PowderSim, fidelity_config
from powder_codesign.sim.aor import measure_aor
from powder_codesign.sim.calibrate import calibrate_library, calibrate_material, check_library
from powder_codesign.sim.materials import ParticleParams, load_library
from powder_codesign.sim.rollout import rollout
from powder_codesign.train import ScriptedController, TrainingRun, evaluate
from powder_codesign.train.tuning import tune_baseline
from powder_codesign.utils import checks
from tests.hardening.conftest import cli_run, one_line_error


def _commands(group: click.Group = cli, path: tuple[str, ...] = ()):
    ctx = click.Context(group)
    for name in group.list_commands(ctx):  # the lazy group imports each command here
        command = group.get_command(ctx, name)
        if isinstance(command, click.Group):
            yield from _commands(command, (*path, name))
        else:
            yield (*path, name), command


def _numeric_options():
    for path, command in _commands():
        for param in command.params:
            if isinstance(param, click.Option) and isinstance(param.type, Bounded):
                yield path, param


NUMERIC = list(_numeric_options())


def test_every_numeric_option_is_bounded_by_the_one_check():
    plain = [(" ".join(path), p.opts[0]) for path, command in _commands() for p in command.params
             if isinstance(p.type, (click.types.IntParamType, click.types.FloatParamType))
             and not isinstance(p.type, Bounded)]
    assert plain == [], f"options typed int/float or a click range, not Bounded: {plain}"
    unbounded = [p.opts[0] for _, p in NUMERIC if p.type.integer and not math.isfinite(p.type.high)]
    assert len(NUMERIC) >= 30 and unbounded == []  # every count has an upper bound


def _beyond(option: click.Option) -> list[str]:
    """Values just outside the option's range, and those no range may hold."""
    t = option.type
    huge = "9" * 400  # beyond a float's range: an OverflowError once
    values = ["nan", "inf", "-inf", "abc", "", huge] if not t.integer else ["1.5", "1e3", "abc", "", "9" * 30, huge]
    if math.isfinite(t.high):
        values.append(str(int(t.high) + 1 if t.integer else t.high * 1.01))
    if math.isfinite(t.low):
        values.append(str(int(t.low) - 1 if t.integer else t.low - 0.5) if not t.low_open else str(t.low))
    return values


@pytest.mark.parametrize("path, option", NUMERIC, ids=lambda v: v.opts[0] if isinstance(v, click.Option)
                         else " ".join(v))
def test_every_numeric_option_refuses_what_is_outside_its_range_in_one_line(capsys, tmp_path, path, option):
    for value in _beyond(option):
        code, _, err = cli_run(capsys, *path, option.opts[0], value, "--out", tmp_path / "out") \
            if "--out" in _opts(path) else cli_run(capsys, *path, option.opts[0], value)
        line = one_line_error(code, err)
        assert option.opts[0] in line, (value, line)
        if value not in ("abc", "", "1.5", "1e3"):
            assert checks.interval(option.type.low, option.type.high, option.type.low_open,
                                   option.type.high_open) in line, (value, line)
    assert not (tmp_path / "out").exists()


def _opts(path: tuple[str, ...]) -> set[str]:
    command = dict(_commands())[path]
    return {o for p in command.params for o in getattr(p, "opts", ())}


def test_the_bounds_are_what_help_shows(capsys):
    code, out, _ = cli_run(capsys, "simulate", "--help")
    text = " ".join(out.split())
    assert code == 0 and f"--particles INTEGER [1, {checks.MAX_PARTICLES}]" in text


def test_a_value_within_the_range_reaches_the_command(capsys, tmp_path):
    # the largest allowed frames per step and the smallest load pass the parser and run
    code, out, err = cli_run(capsys, "simulate", "--friction", "0.5", "--particles", "1", "--actions", "1,0",
                             "--frames-per-step", "50", "--no-gif", "--out", tmp_path, "--json")
    assert code == 0, err
    assert '"n_particles": 1' in out


# ------------------------------------------------------------------------------ the Python API
FREE = ParticleParams()


@pytest.mark.parametrize("call, field", [
    (lambda: SearchConfig(total_episodes=checks.MAX_EPISODES + 1), "total_episodes"),
    (lambda: SearchConfig(workers=checks.MAX_WORKERS + 1), "workers"),
    (lambda: SearchConfig(eval_episodes=10**9), "eval_episodes"),
    (lambda: SearchConfig(n_initial=0), "n_initial"),
    (lambda: SearchConfig(grid_budget=1.5), "grid_budget"),
    (lambda: TrainingRun("unused", "standard").train(checks.MAX_EPISODES + 1), "budget_episodes"),
    (lambda: evaluate(ScriptedController(), "standard", episodes_per_material=checks.MAX_REPEATS + 1),
     "episodes_per_material"),
    (lambda: rollout(ToolDesign(), FREE, n_particles=checks.MAX_PARTICLES + 1), "n_particles"),
    (lambda: rollout(ToolDesign(), FREE, frames_per_step=51), "frames_per_step"),
    (lambda: tune_baseline("standard", candidates=checks.MAX_REPEATS + 1), "candidates"),
    (lambda: calibrate_material("x", 30.0, budget=10**9), "budget"),
    (lambda: SimulatedRobot.from_design("standard", FREE, n_particles=checks.MAX_PARTICLES + 1), "n_particles"),
], ids=lambda v: v if isinstance(v, str) else "")
def test_the_apis_counts_are_bounded(call, field):
    with pytest.raises(InputError, match=rf"^{field}: .* in \["):
        call()


@pytest.mark.parametrize("seed", [-1, checks.MAX_SEED + 1, 1.5, True, "0", np.float64(2.0)])
@pytest.mark.parametrize("make", [
    lambda seed: rollout(ToolDesign(), FREE, n_particles=1, seed=seed),
    lambda seed: PowderSim(ToolDesign(), fidelity_config("low"), seed=seed),
    lambda seed: measure_aor(FREE, seed=seed),
    lambda seed: calibrate_material("x", 30.0, budget=1, seed=seed),
    lambda seed: check_library(load_library(), names=["salt"], seed=seed),
    lambda seed: tune_baseline("standard", candidates=1, seed=seed),
    lambda seed: SimulatedRobot.from_design("standard", FREE, n_particles=1, seed=seed),
], ids=["rollout", "PowderSim", "measure_aor", "calibrate_material", "check_library", "tune_baseline",
        "SimulatedRobot.from_design"])
def test_every_seeded_entry_point_takes_only_seeds(make, seed):
    with pytest.raises(InputError, match=rf"^seed: .* {checks.MAX_SEED - 0}"):
        make(seed)


def test_a_calibration_refuses_a_seed_whose_later_powders_overflow(tmp_path):
    library = load_library()
    with pytest.raises(InputError, match=r"seed: .* seed \+ 1 ≤ .* its 2 seeds"):
        calibrate_library({"a": 30.0, "b": 35.0}, library, tmp_path / "lib.json", seed=checks.MAX_SEED)
    assert not (tmp_path / "lib.json").exists()


def test_powder_sim_still_takes_no_seed_or_a_numpy_integer():
    PowderSim(ToolDesign(), fidelity_config("low"))
    PowderSim(ToolDesign(), fidelity_config("low"), seed=np.int64(7))
