"""Validation during training (``validate_every``): it leaves training unchanged, keeps the best policy, and
resumes to the validations a run never killed would have had."""

from __future__ import annotations

import numpy as np
import pytest

from powder_codesign.env.task import TaskConfig
from powder_codesign.train import LearnerSettings, TrainingRun, evaluate
from powder_codesign.train.validation import REVALIDATION_SEED, VALIDATION_SEED
from tests.train.conftest import policy_weights

SMALL = TaskConfig(load_mg=(6.0, 8.0), target_mg=2.0, materials=("salt", "sand"))
TINY = {"net_arch": (32, 32), "batch_size": 32, "learning_starts_episodes": 1}
VALIDATED = LearnerSettings(validate_every=2, validation_episodes=1, **TINY)


def test_a_validated_run_trains_as_one_that_is_not_and_its_controller_is_the_best_policy(tmp_path):
    plain = TrainingRun(tmp_path / "plain", "standard", seed=2, task=SMALL, settings=LearnerSettings(**TINY))
    plain.train(6, progress=False)
    run = TrainingRun(tmp_path / "validated", "standard", seed=2, task=SMALL, settings=VALIDATED)
    state = run.train(6, progress=False)
    assert run._read_curve() == plain._read_curve()
    assert np.array_equal(policy_weights(run.load_model()), policy_weights(plain.load_model()))
    history = run.validation().history
    assert [episodes for episodes, _ in history] == [2, 4, 6]
    best_episode, best_mg = min(history, key=lambda point: point[1])
    assert state["validation"] == {"validations": 3, "best_episode": best_episode, "best_mg": best_mg}
    again = evaluate(run.controller(), "standard", "low", episodes_per_material=1, task=SMALL, seed=VALIDATION_SEED)
    assert again.score == pytest.approx(best_mg)
    best = run.load_model(best=True)
    assert np.array_equal(policy_weights(best), policy_weights(run.load_model())) == (best_episode == 6)


def test_a_resumed_validated_run_has_the_validations_of_one_never_killed(tmp_path):
    whole = TrainingRun(tmp_path / "whole", "standard", seed=4, task=SMALL, settings=VALIDATED, checkpoint_every=4)
    whole.train(4, progress=False)
    parts = TrainingRun(tmp_path / "parts", "standard", seed=4, task=SMALL, settings=VALIDATED, checkpoint_every=4)
    parts.train(2, progress=False)
    TrainingRun.from_folder(parts.folder).train(4, progress=False)
    assert parts.validation().history == whole.validation().history
    assert np.array_equal(policy_weights(parts.load_model(best=True)), policy_weights(whole.load_model(best=True)))


def test_a_run_without_validation_has_none_and_its_controller_is_the_latest_policy(tmp_path):
    run = TrainingRun(tmp_path, "standard", seed=1, task=SMALL, settings=LearnerSettings(**TINY))
    state = run.train(2, progress=False)
    assert "validation" not in state and run.validation().history == []
    assert np.array_equal(policy_weights(run.load_model(best=True)), policy_weights(run.load_model()))


@pytest.mark.parametrize(("fields", "message"), [
    ({"validate_every": -1}, "validate_every: -1 must be an integer ≥ 0"),
    ({"validation_episodes": 0}, "validation_episodes: 0 must be an integer ≥ 1"),
    ({"validate_every": 3, "n_envs": 2}, r"validate_every: 3 must be a multiple of n_envs \(2\)"),
])
def test_bad_validation_settings_name_the_field(fields, message):
    with pytest.raises(ValueError, match=message):
        LearnerSettings(**fields)


REVALIDATED = LearnerSettings(validate_every=1, validation_episodes=1, revalidate_best=2, revalidation_episodes=1,
                              **TINY)


def test_the_best_candidates_are_revalidated_on_fresh_episodes_and_the_best_of_those_is_the_policy(tmp_path):
    plain = TrainingRun(tmp_path / "plain", "standard", seed=3, task=SMALL, settings=LearnerSettings(**TINY))
    plain.train(4, progress=False)
    run = TrainingRun(tmp_path / "run", "standard", seed=3, task=SMALL, settings=REVALIDATED)
    state = run.train(4, progress=False)
    assert run._read_curve() == plain._read_curve()  # it only reads the policy
    validation = run.validation()
    scores = dict(validation.history)
    assert sorted(validation.candidates) == sorted(sorted(scores, key=lambda e: (scores[e], e))[:2])
    assert set(validation.revalidated) == set(validation.candidates)
    model = run.load_model()
    for episode, weights in validation.candidates.items():
        model.policy.load_state_dict(weights)
        fresh = evaluate(lambda obs: model.predict(obs, deterministic=True)[0], "standard", "low",
                         episodes_per_material=1, task=SMALL, seed=REVALIDATION_SEED)
        assert fresh.score == pytest.approx(validation.revalidated[episode])
    picked = min(sorted(validation.revalidated.items()), key=lambda point: point[1])
    assert (state["validation"]["policy_episode"], state["validation"]["revalidation_mg"]) == picked
    again = evaluate(run.controller(), "standard", "low", episodes_per_material=1, task=SMALL, seed=REVALIDATION_SEED)
    assert again.score == pytest.approx(picked[1])


def test_a_run_resumed_to_a_larger_budget_picks_as_one_trained_there_at_once(tmp_path):
    whole = TrainingRun(tmp_path / "whole", "standard", seed=5, task=SMALL, settings=REVALIDATED)
    whole.train(4, progress=False)
    parts = TrainingRun(tmp_path / "parts", "standard", seed=5, task=SMALL, settings=REVALIDATED)
    parts.train(2, progress=False)
    assert set(parts.validation().revalidated) == {1, 2}  # re-validated at its first budget
    TrainingRun.from_folder(parts.folder).train(4, progress=False)
    a, b = parts.validation(), whole.validation()
    assert (a.history, a.revalidated, sorted(a.candidates)) == (b.history, b.revalidated, sorted(b.candidates))
    assert parts.state()["validation"] == whole.state()["validation"]
    assert np.array_equal(policy_weights(parts.load_model(best=True)), policy_weights(whole.load_model(best=True)))
