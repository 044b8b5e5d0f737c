"""Issue 31, item 2: every input validated where it enters, by one check per kind (``utils/checks.py``):
seeds, comma lists, material libraries, the environment's reset options, learner settings and the API's
entry points. On the command line: exit 2 and one line naming the option; in the API: an ``InputError``
(a ``ValueError``) naming the field."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from powder_codesign import ToolDesign
from powder_codesign.env.weighing import PowderWeighingEnv
from powder_codesign.errors import InputError
from powder_codesign.morphology.similarity import similarity
from powder_codesign.search import SearchConfig
from powder_codesign.sim.library import MaterialLibrary
from powder_codesign.sim.materials import Material, ParticleParams
from powder_codesign.train import LearnerSettings, ScriptedController, TrainingRun, evaluate
from powder_codesign.utils.checks import MAX_SEED
from tests.hardening.conftest import TINY, cli_run, one_line_error

BAD_SEEDS = ["-1", str(MAX_SEED + 1), "1.5", "abc", ""]
SEEDED = [
    ["simulate", "--preset", "standard", "--friction", "0.5", "--particles", "10", "--actions", "0,0", "--no-gif"],
    ["deploy", "--steps", "1"],
    ["train", "--episodes", "1", *TINY],
    ["search", "--settings", "demo"],
    ["grid", "--settings", "demo"],
    ["evaluate", "--baseline", "--episodes-per-material", "1"],
    ["tune-baseline", "--candidates", "1"],
    ["demo"],
    ["validate"],
    ["materials", "aor", "--friction", "0.5"],
    ["materials", "check"],
]


@pytest.mark.parametrize("seed", BAD_SEEDS)
@pytest.mark.parametrize("args", SEEDED, ids=lambda a: " ".join(a[:2]))
def test_every_seed_option_refuses_what_is_not_a_seed_and_leaves_no_folder(capsys, tmp_path, args, seed):
    out = tmp_path / "out"
    takes_out = args[0] != "deploy" and args[:2] != ["materials", "check"]
    code, _, err = cli_run(capsys, *args, "--seed", seed, *(["--out", out] if takes_out else []))
    line = one_line_error(code, err)
    assert "--seed" in line and str(MAX_SEED) in line, line
    assert not out.exists()  # refused before anything was made


@pytest.mark.parametrize("make", [
    lambda seed: SearchConfig(seed=seed),
    lambda seed: TrainingRun("unused", "standard", seed),
    lambda seed: PowderWeighingEnv("standard").reset(seed=seed),
    lambda seed: evaluate(ScriptedController(), "standard", episodes_per_material=1, seed=seed),
], ids=["SearchConfig", "TrainingRun", "env.reset", "evaluate"])
@pytest.mark.parametrize("seed", [-1, MAX_SEED + 1, 1.0, True, "0"])
def test_the_api_refuses_what_is_not_a_seed(make, seed):
    with pytest.raises(InputError, match="seed"):
        make(seed)


def test_a_search_refuses_a_seed_whose_later_seeds_overflow():
    SearchConfig(seed=MAX_SEED - 2, n_seeds=3, grid_seeds=3)
    with pytest.raises(InputError, match=r"seed: .* seed \+ 2 ≤ .* its 3 seeds"):
        SearchConfig(seed=MAX_SEED - 1, n_seeds=2, grid_seeds=3)


@pytest.mark.parametrize("args, option", [
    (["train", "--episodes", "1", "--materials", ""], "--materials"),
    (["train", "--episodes", "1", "--materials", "salt,salt"], "--materials"),
    (["train", "--episodes", "1", "--materials", "salt,,sand"], "--materials"),
    (["train", "--episodes", "1", "--materials", " , "], "--materials"),
    (["evaluate", "--baseline", "--materials", ""], "--materials"),
    (["grid", "--settings", "demo", "--designs", ""], "--designs"),
    (["grid", "--settings", "demo", "--designs", "standard,standard"], "--designs"),
    (["validate", "--materials", ""], "--materials"),
])
def test_empty_and_duplicated_lists_are_refused_not_read_as_all(capsys, tmp_path, args, option):
    code, _, err = cli_run(capsys, *args, "--out", tmp_path / "out")
    line = one_line_error(code, err)
    assert option in line, line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("materials, problem", [
    ([{"name": "salt", "aor_deg": 30}, {"name": "salt", "aor_deg": 31}], "twice"),
    ([{"name": 7, "aor_deg": 30}], "name"),
    ([{"name": "../evil", "aor_deg": 30}], "name"),
    ([{"name": "a/b", "aor_deg": 30}], "name"),
    ([{"name": "", "aor_deg": 30}], "name"),
    ([{"name": "x", "aor_deg": float("nan")}], "aor_deg"),
    ([{"name": "x", "aor_deg": "30"}], "aor_deg"),
    ([{"name": "x", "aor_deg": 30, "parameter_sets": [{}], "measured_aor_deg": [float("nan")]}], "measured"),
    ([{"name": "x", "aor_deg": 30, "in_distribution": "false"}], "in_distribution"),
    ([{"name": "x", "aor_deg": 30, "parameter_sets": [{"cohesion": True}]}], "cohesion"),
])
def test_a_library_holds_unique_identifier_names_and_finite_values(capsys, tmp_path, materials, problem):
    path = tmp_path / "lib.json"
    path.write_text(json.dumps({"version": 1, "materials": materials}))  # json writes NaN as NaN
    with pytest.raises(InputError, match=problem):
        MaterialLibrary.read(path)
    code, _, err = cli_run(capsys, "materials", "list", "--library", path, "--json")
    assert problem in one_line_error(code, err)


def test_a_library_built_in_python_refuses_a_name_twice():
    salt = Material("salt", 30.0, (ParticleParams(),), (30.0,))
    with pytest.raises(InputError, match="twice"):
        MaterialLibrary((salt, salt))


@pytest.fixture(scope="module")
def env():
    e = PowderWeighingEnv("standard", materials=["salt"], load_mg=(6.0, 8.0), target_mg=2.0)
    yield e
    e.close()


@pytest.mark.parametrize("options, field", [
    ({"target_mg": 0}, "target_mg"), ({"target_mg": -5}, "target_mg"), ({"target_mg": math.nan}, "target_mg"),
    ({"target_mg": math.inf}, "target_mg"), ({"target_mg": "2"}, "target_mg"), ({"target_mg": 5000}, "target_mg"),
    ({"parameter_set": 99}, "parameter_set"), ({"parameter_set": -1}, "parameter_set"),
    ({"parameter_set": 1.5}, "parameter_set"), ({"n_particles": 2.5}, "n_particles"),
    ({"n_particles": 0}, "n_particles"), ({"material": 3}, "material"), ({"material": "nope"}, "material"),
    ({"targt_mg": 2.0}, "targt_mg"), ("material=salt", "options"),
])
def test_reset_options_are_checked_as_strictly_as_the_constructor(env, options, field):
    with pytest.raises(InputError, match=field):
        env.reset(seed=0, options=options)
    env.reset(seed=0, options={"target_mg": 2.0, "parameter_set": 0})  # the env is still usable
    _, reward, *_ = env.step(np.array([1.0, 1.0]))
    assert math.isfinite(reward) and reward <= 1.0


@pytest.mark.parametrize("name, value", [("learning_rate", 3e30), ("learning_rate", 1.5), ("net_arch", (10**6,)),
                                         ("batch_size", 10**9), ("gradient_steps", 10**6), ("ent_coef", 1e9),
                                         ("n_envs", 10**4)])
def test_learner_settings_are_bounded(capsys, tmp_path, name, value):
    with pytest.raises(InputError, match=name):
        LearnerSettings(**{name: value})
    text = ",".join(map(str, value)) if isinstance(value, tuple) else str(value)
    code, _, err = cli_run(capsys, "train", "--episodes", "1", "--out", tmp_path / "out", "--learner",
                           f"{name}={text}")
    assert name in one_line_error(code, err)


@pytest.mark.parametrize("call, field", [
    (lambda: similarity("standard", ToolDesign()), "a"),
    (lambda: similarity(ToolDesign(), None), "b"),
    (lambda: similarity(ToolDesign(), ToolDesign(), weights=(math.nan, 0.5, 0.5)), "weights"),
    (lambda: similarity(ToolDesign(), ToolDesign(), weights="abc"), "weights"),
    (lambda: evaluate(ScriptedController(), "standard", episodes_per_material="1"), "episodes_per_material"),
    (lambda: evaluate(ScriptedController(), "standard", episodes_per_material=0), "episodes_per_material"),
    (lambda: evaluate(ScriptedController(), 3, episodes_per_material=1), "design"),
    (lambda: evaluate(None, "standard", episodes_per_material=1), "controller"),
    (lambda: ToolDesign().sdf([0, 0]), "points"),
    (lambda: ToolDesign().sdf([[0, 0, math.nan]]), "points"),
    (lambda: ToolDesign().sdf("abc"), "points"),
])
def test_api_entry_points_name_the_field(call, field):
    with pytest.raises(InputError, match=rf"^{field}\b"):
        call()


def test_sdf_still_takes_one_point_or_many():
    design = ToolDesign()
    assert design.sdf([0.0, 0.0, 0.0]).shape == (1,)
    assert design.sdf(np.zeros((4, 3))).shape == (4,)
