"""Property-based tests over the public entry points (issue #15): whatever the input, the result is valid or
a ``ValueError`` (a ``BalanceError`` for balance lines), never another exception or a crash. Small sizes:
the whole module runs in well under a minute."""

from __future__ import annotations

import json
import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import powder_codesign  # noqa: F401  (registers the environment)
from powder_codesign.deploy import sbi
from powder_codesign.deploy.balance import BalanceError
from powder_codesign.env.task import TaskConfig
from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.search import Registry, SearchConfig
from powder_codesign.train import CheckpointError, LearnerSettings, checkpoint

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**6, 10**6))
SCALARS = st.one_of(NUMBERS, st.text(max_size=5), st.booleans(), st.none())
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=4), st.tuples(SCALARS, SCALARS),
                   st.dictionaries(st.text(max_size=3), SCALARS, max_size=2))


@pytest.fixture(scope="module")
def env():
    mp = pytest.MonkeyPatch()
    import tempfile

    with tempfile.TemporaryDirectory() as cache:
        mp.setenv("POWDER_CODESIGN_CACHE", cache)
        environment = gym.make("PowderWeighing-v0", load_mg=(2.0, 2.0), target_mg=1.0, materials=["salt"])
        environment.reset(seed=0)
        yield environment
    mp.undo()


@SETTINGS
@given(action=st.one_of(VALUES, st.lists(NUMBERS, min_size=0, max_size=3),
                        st.lists(st.lists(NUMBERS, min_size=2, max_size=2), min_size=1, max_size=2)))
def test_env_step_takes_two_finite_numbers_or_raises_value_error(env, action):
    if env.unwrapped.steps_done >= env.unwrapped.task.steps:
        env.reset(seed=1)
    before = env.unwrapped.steps_done
    try:
        obs, reward, *_ = env.step(action)
    except ValueError as exc:
        assert str(exc).startswith("action: ") and env.unwrapped.steps_done == before
        return
    a = np.asarray(action, dtype=float)
    assert a.size == 2 and np.isfinite(a).all()
    assert np.isfinite(obs).all() and math.isfinite(reward)


@SETTINGS
@given(field=st.sampled_from(["target_mg", "fill", "load_mg", "materials", "steps", "max_incline_deg",
                              "max_shake_mm", "shake_time_s"]), value=VALUES)
def test_task_fields_are_valid_or_a_value_error_naming_them(field, value):
    try:
        task = TaskConfig(**{field: value})
    except ValueError as exc:
        assert str(exc).startswith(f"{field}: ")
        return
    assert task.load_mg is None or field == "load_mg"  # the load is a fill unless a mass is given
    for lo, hi in (task.target_mg, task.fill) + ((task.load_mg,) if task.load_mg is not None else ()):
        assert math.isfinite(lo) and math.isfinite(hi) and lo <= hi
    assert all(isinstance(m, str) for m in task.materials) and isinstance(task.steps, int)


@SETTINGS
@given(depth=VALUES, width=VALUES, spikes=st.one_of(VALUES, st.lists(NUMBERS, min_size=14, max_size=14)))
def test_designs_are_valid_or_a_value_error(depth, width, spikes):
    try:
        design = ToolDesign(depth, width, spikes)
    except ValueError:
        return
    assert 0.7 <= design.depth_scale <= 1.5 and 0.7 <= design.width_scale <= 1.5 and len(design.spikes) == 14
    assert all(math.isfinite(h) for h in design.spike_heights())


SEARCH_FIELDS = ["b_min", "b_max", "eta", "n_seeds", "total_episodes", "use_similarity", "sigma", "phi",
                 "similarity_weights", "eval_episodes", "fidelity", "load_mg", "target_mg", "materials", "seed",
                 "workers", "checkpoint_every", "grid_fidelities", "learner", "sac", "nope"]


@SETTINGS
@given(data=st.dictionaries(st.sampled_from(SEARCH_FIELDS), VALUES, max_size=3))
def test_search_configs_are_valid_or_a_value_error(data):
    try:
        config = SearchConfig.from_dict(data)
    except InputError as exc:  # refused: the message names a field that was given
        named = {"learner" if k == "sac" else k for k in data}
        assert any(k in str(exc) for k in named), (data, str(exc))
        return
    # accepted: the file form reads back as the same configuration, and it still holds the given values
    assert SearchConfig.from_dict(config.to_dict()) == config
    assert "nope" not in data


@SETTINGS
@given(data=st.dictionaries(st.sampled_from(["net_arch", "learning_rate", "batch_size", "gradient_steps",
                                             "learning_starts_episodes", "gamma", "tau", "ent_coef",
                                             "target_entropy", "torch_threads", "algorithm", "critic_dropout",
                                             "critic_layer_norm", "n_quantiles", "top_quantiles_to_drop",
                                             "n_critics", "n_envs"]), VALUES, max_size=3))
def test_learner_settings_are_valid_or_a_value_error(data):
    try:
        s = LearnerSettings(**data)
    except ValueError:
        return
    assert 0 < s.learning_rate < math.inf and 0 < s.gamma <= 1 and all(isinstance(n, int) for n in s.net_arch)


@SETTINGS
@given(lines=st.lists(st.one_of(st.binary(max_size=40), st.just(b"{}"), st.just(b'{"index": 0}')), max_size=4),
       torn=st.booleans())
def test_a_damaged_trials_file_reads_or_raises_value_error(tmp_path_factory, lines, torn):
    folder = tmp_path_factory.mktemp("run")
    (folder / Registry.FILENAME).write_bytes(b"\n".join(lines) + (b"" if torn else b"\n"))
    try:
        Registry(folder, repair=False)
    except ValueError as exc:
        assert Registry.FILENAME in str(exc)


@SETTINGS
@given(manifest=st.one_of(st.binary(max_size=60), st.builds(json.dumps, st.dictionaries(
    st.sampled_from(["files", "state", "folder"]), VALUES, max_size=3)).map(str.encode)))
def test_a_damaged_checkpoint_manifest_is_a_checkpoint_error(tmp_path_factory, manifest):
    folder = tmp_path_factory.mktemp("ckpt")
    (folder / checkpoint.MANIFEST).write_bytes(manifest)
    try:
        state = checkpoint.read(folder)
    except CheckpointError as exc:
        assert isinstance(exc, ValueError) and str(folder) in str(exc)
        return
    assert isinstance(state, dict)


@SETTINGS
@given(line=st.one_of(st.binary(max_size=30), st.text(max_size=30),
                      st.builds(lambda s, v, u: f"{s}{v:>9} {u:<3}\r\n", st.sampled_from(["+", "-", " ", "x"]),
                                st.text("0123456789.,", max_size=9), st.sampled_from(["g", "mg", "kg", "", "zz"]))))
def test_balance_lines_parse_or_raise_a_balance_error(line):
    try:
        reading = sbi.parse_line(line)
    except BalanceError:
        return
    assert math.isfinite(reading.mass_mg)
