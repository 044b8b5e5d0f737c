"""The scripted baseline's gains and their per-design tuning: a deterministic search on shared episodes that
resumes from its file. Tiny: one material, one episode per material, four candidates, a thin load."""

from __future__ import annotations

import dataclasses
import json
import math

import pytest

from powder_codesign.env.task import TaskConfig
from powder_codesign.errors import InputError
from powder_codesign.train import GAIN_BOUNDS, BaselineTuning, ScriptedController, evaluate, tune_baseline
from powder_codesign.train import tuning as tuning_module
from powder_codesign.train.baseline import GAIN_LIMITS
from powder_codesign.train.tuning import ScoredCandidate, candidate_gains, episode_seed
from tests.conftest import fresh_bed_cache

TASK = TaskConfig(load_mg=(6.0, 8.0), target_mg=2.0, materials=("salt",))
SIZE = {"task": TASK, "candidates": 4, "episodes_per_material": 1, "seed": 3}


@pytest.fixture(scope="module", autouse=True)
def _bed_cache(tmp_path_factory):
    yield from fresh_bed_cache(tmp_path_factory)


@pytest.fixture(scope="module")
def tuned() -> BaselineTuning:
    """An uninterrupted tuning of the standard tool (read-only)."""
    return tune_baseline("standard", **SIZE)


class _Counting:
    """Stands in for :func:`evaluate` in the tuning module and counts the candidates it scores."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, *args, **kwargs):
        self.calls += 1
        return evaluate(*args, **kwargs)


# ------------------------------------------------------------------------------------------- gains
def test_gains_by_name_round_trip_and_keep_defaults():
    controller = ScriptedController(0.4, 2.0, 0.3)
    assert controller.gains == {"hold_fraction": 0.4, "ease": 2.0, "overshoot": 0.3}
    assert ScriptedController.from_dict(controller.gains).gains == controller.gains
    assert ScriptedController.from_dict({"ease": 2.5}).gains == {**ScriptedController().gains, "ease": 2.5}
    assert repr(controller) == "ScriptedController(hold_fraction=0.4, ease=2.0, overshoot=0.3)"
    for name, (low, high) in GAIN_BOUNDS.items():  # the search box lies within what the controller takes
        assert GAIN_LIMITS[name][0] <= low < high <= GAIN_LIMITS[name][1]
        assert low <= ScriptedController().gains[name] <= high


@pytest.mark.parametrize(("gains", "message"), [
    ({"gain": 1.0}, r"unknown gain\(s\) \['gain'\]; allowed are \['ease', 'hold_fraction', 'overshoot'\]"),
    ({"ease": 12}, r"ease: 12 must be a number in \[0, 10\]"),
    ({"overshoot": -0.1}, r"overshoot: -0.1 must be a number in \[0, 1\]"),
    ({"hold_fraction": "0.4"}, r"hold_fraction: '0.4' must be a number"),
    ({"hold_fraction": True}, r"hold_fraction: True must be a number"),
    ({"ease": math.nan}, r"ease: nan must be a number"),
    ([0.4, 2.0, 0.3], "expected a mapping of gains, got list"),
])
def test_bad_gains_name_the_field_the_value_and_what_is_allowed(gains, message):
    with pytest.raises(InputError, match=r"^gains: " + message):
        ScriptedController.from_dict(gains)


# --------------------------------------------------------------------------------------- candidates
def test_candidates_are_the_defaults_then_a_seeded_sample_of_the_box_that_extends():
    five = candidate_gains(5, seed=3)
    assert five[0] == ScriptedController().gains
    assert candidate_gains(3, seed=3) == five[:3]  # more candidates keep the first ones
    assert candidate_gains(5, seed=3) == five and candidate_gains(5, seed=4) != five
    for gains in five[1:]:
        assert all(GAIN_BOUNDS[k][0] <= v <= GAIN_BOUNDS[k][1] for k, v in gains.items())
    assert candidate_gains(1) == [ScriptedController().gains]


def test_the_tuning_episodes_are_not_an_evaluation_seed():
    seeds = [episode_seed(s) for s in range(20)]
    assert len(set(seeds)) == 20 and not set(seeds) & set(range(1000))
    assert episode_seed(3) == episode_seed(3)


# ------------------------------------------------------------------------------------------- search
def test_the_best_is_the_lowest_score_and_the_tuned_controller_reproduces_it(tuned):
    assert tuned.complete and len(tuned.scored) == 4 and tuned.episodes == 4
    assert [c.gains for c in tuned.scored] == candidate_gains(4, seed=3)
    scores = [c.score_mg for c in tuned.scored]
    assert tuned.best_score_mg == min(scores) and tuned.best_index == scores.index(min(scores))
    assert tuned.default_score_mg == scores[0]
    assert tuned.best_index != 0  # with seed 3 a sampled candidate wins: the check below is not the defaults'
    assert tuned.controller().gains == tuned.best_gains
    again = evaluate(tuned.controller(), "standard", episodes_per_material=1, task=TASK, seed=tuned.episode_seed)
    assert again.score == tuned.best_score_mg
    assert (tuned.design, tuned.fidelity, tuned.task) == ("d1.00-w1.00-s00000000000000", "low", TASK.to_dict())


def test_ties_go_to_the_earlier_candidate(tuned):
    gains = candidate_gains(3, seed=3)
    tied = dataclasses.replace(tuned, candidates=3, scored=tuple(
        ScoredCandidate(g, s, {"salt": [s]}) for g, s in zip(gains, (0.5, 0.2, 0.2))))
    assert tied.best_index == 1 and tied.best_gains == gains[1]


def test_the_same_seed_gives_the_same_tuning(tuned):
    assert tune_baseline("standard", **SIZE) == tuned


def test_an_interrupted_tuning_resumes_without_rerunning_and_ends_the_same(tuned, tmp_path, monkeypatch):
    path = tmp_path / "tuning.json"

    def interrupt(done: int) -> None:
        if done == 3:  # the third candidate's episode: two candidates are in the file
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        tune_baseline("standard", **SIZE, checkpoint=path, progress=interrupt)
    partial = BaselineTuning.load(path)
    assert len(partial.scored) == 2 and not partial.complete and partial.scored == tuned.scored[:2]
    with pytest.raises(InputError, match="only 2 of 4 candidates are scored"):
        partial.controller()
    counting = _Counting()
    monkeypatch.setattr(tuning_module, "evaluate", counting)
    seen: list[int] = []
    resumed = tune_baseline("standard", **SIZE, checkpoint=path, progress=seen.append)
    assert counting.calls == 2 and seen == [2, 3, 4]  # from where it stopped, never backwards
    assert resumed == tuned and BaselineTuning.load(path) == tuned
    assert tune_baseline("standard", **SIZE, checkpoint=path) == tuned and counting.calls == 2  # done already
    more = tune_baseline("standard", **{**SIZE, "candidates": 5}, checkpoint=path)  # a larger search goes on
    assert counting.calls == 3 and more.scored[:4] == tuned.scored and len(more.scored) == 5


def test_a_file_with_other_settings_is_refused_naming_them(tuned, tmp_path):
    path = tuned.save(tmp_path / "tuning.json")
    with pytest.raises(InputError, match=r"other settings \(episodes_per_material 1 -> 2; seed 3 -> 4\)"):
        tune_baseline("standard", **{**SIZE, "episodes_per_material": 2, "seed": 4}, checkpoint=path)
    with pytest.raises(InputError, match=r"task\.target_mg \[2\.0, 2\.0\] -> \[3\.0, 3\.0\]"):
        tune_baseline("standard", **{**SIZE, "task": TaskConfig(load_mg=(6.0, 8.0), target_mg=3.0,
                                                                materials=("salt",))}, checkpoint=path)
    with pytest.raises(InputError, match=r"design 'd1\.00-w1\.00-s00000000000000' -> 'd1\.10-w0\.70"):
        tune_baseline("config-2", **SIZE, checkpoint=path)
    with pytest.raises(InputError, match="holds 4 scored, more than the 3 asked for"):
        tune_baseline("standard", **{**SIZE, "candidates": 3}, checkpoint=path)
    path.write_text(json.dumps({**tuned.to_dict(), "episode_seed": 7}))
    with pytest.raises(InputError, match="not this search's"):
        tune_baseline("standard", **SIZE, checkpoint=path)


# -------------------------------------------------------------------------------------------- files
def test_json_round_trip_and_clear_errors_for_bad_files(tuned, tmp_path):
    data = json.loads(json.dumps(tuned.to_dict()))
    assert BaselineTuning.from_dict(data) == tuned
    assert data["best_gains"] == tuned.best_gains and data["complete"] is True
    path = tuned.save(tmp_path / "tuning.json")
    assert BaselineTuning.load(path) == tuned
    with pytest.raises(InputError, match=r"missing\.json: not readable as a baseline tuning"):
        BaselineTuning.load(tmp_path / "missing.json")
    path.write_text("{not json")
    with pytest.raises(InputError, match=r"tuning\.json: not readable as a baseline tuning"):
        BaselineTuning.load(path)
    broken = {**data, "scored": [{**data["scored"][0], "gains": {"ease": 99}}]}
    with pytest.raises(InputError, match=r"scored\[0\]\.gains: ease: 99 must be a number in \[0, 10\]"):
        BaselineTuning.from_dict(broken)
    with pytest.raises(InputError, match=r"missing field\(s\) \['seed'\]"):
        BaselineTuning.from_dict({k: v for k, v in data.items() if k != "seed"})
    with pytest.raises(InputError, match="not a baseline tuning"):
        BaselineTuning.from_dict({**data, "scored": [{"gains": {}}]})


@pytest.mark.parametrize(("field", "value"), [("candidates", 0), ("episodes_per_material", 1.5), ("seed", -1)])
def test_bad_search_settings_name_the_field(field, value):
    with pytest.raises(InputError, match=f"{field}: {value!r} (must be an integer|is not a seed)"):
        tune_baseline("standard", **{**SIZE, field: value})
