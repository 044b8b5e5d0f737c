"""The learners (SAC, TQC, CrossQ, DroQ), environments stepped in subprocesses, callbacks, and that learning
happens at a small scale."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback

from powder_codesign.env.task import TaskConfig
from powder_codesign.sim.library import MaterialLibrary, user_path
from powder_codesign.sim.materials import Material, ParticleParams
from powder_codesign.train import LearnerSettings, TrainingRun, evaluate
from powder_codesign.train.learners import DroQCritic
from tests.train.conftest import policy_weights

SMALL = TaskConfig(load_mg=(6.0, 8.0), target_mg=2.0, materials=("salt",))
TINY = {"net_arch": (32, 32), "batch_size": 32, "learning_starts_episodes": 1}
LEARNERS = {
    "tqc": LearnerSettings(algorithm="tqc", n_quantiles=10, **TINY),
    "crossq": LearnerSettings(algorithm="crossq", **TINY),
    "droq": LearnerSettings(critic_dropout=0.01, critic_layer_norm=True, gradient_steps=2, **TINY),
}


@pytest.mark.parametrize("name", list(LEARNERS))
def test_each_learner_resumes_to_the_run_it_would_have_been(tmp_path, name):
    settings = LEARNERS[name]
    whole = TrainingRun(tmp_path / "whole", "standard", seed=3, task=SMALL, settings=settings, checkpoint_every=4)
    whole.train(4, progress=False)
    parts = TrainingRun(tmp_path / "parts", "standard", seed=3, task=SMALL, settings=settings, checkpoint_every=2)
    parts.train(2, progress=False)
    state = TrainingRun.from_folder(parts.folder).train(4, progress=False)
    assert state["settings"]["algorithm"] == settings.algorithm and state["transitions"] == 40
    assert np.array_equal(policy_weights(whole.load_model()), policy_weights(parts.load_model()))


def test_the_algorithms_build_their_own_critics(tmp_path):
    run = TrainingRun(tmp_path, "standard", task=SMALL, settings=LEARNERS["droq"])
    critic = run._new_model(run.make_env()).policy.critic
    assert isinstance(critic, DroQCritic)
    layers = [type(m) for m in critic.qf0]
    assert layers[:4] == [torch.nn.Linear, torch.nn.Dropout, torch.nn.LayerNorm, torch.nn.ReLU]
    run = TrainingRun(tmp_path, "standard", task=SMALL, settings=LEARNERS["tqc"])
    model = run._new_model(run.make_env())
    assert type(model).__name__ == "TQC" and model.critic.quantiles_total == 2 * 10
    run = TrainingRun(tmp_path, "standard", task=SMALL, settings=LEARNERS["crossq"])
    assert type(run._new_model(run.make_env())).__name__ == "CrossQ"


@pytest.mark.slow
def test_two_environments_in_subprocesses_are_reproducible_and_resume(tmp_path):
    settings = LearnerSettings(n_envs=2, **TINY)
    whole = TrainingRun(tmp_path / "whole", "standard", seed=5, task=SMALL, settings=settings)
    assert whole.checkpoint_every == 6  # the default 5, rounded up to a multiple of the environments
    state = whole.train(4, progress=False)
    assert (state["episodes"], state["transitions"]) == (4, 40)
    parts = TrainingRun(tmp_path / "parts", "standard", seed=5, task=SMALL, settings=settings, checkpoint_every=2)
    parts.train(2, progress=False)
    TrainingRun.from_folder(parts.folder).train(4, progress=False)
    assert np.array_equal(policy_weights(whole.load_model()), policy_weights(parts.load_model()))
    assert whole._read_curve() == parts._read_curve()
    one = TrainingRun(tmp_path / "one", "standard", seed=5, task=SMALL, settings=LearnerSettings(**TINY))
    one.train(4, progress=False)
    assert not np.array_equal(policy_weights(one.load_model()), policy_weights(whole.load_model()))  # another run


def test_budgets_and_checkpoints_must_be_multiples_of_the_environments(tmp_path):
    settings = LearnerSettings(n_envs=2, **TINY)
    with pytest.raises(ValueError, match=r"checkpoint_every: 3 must be a positive multiple of n_envs \(2\)"):
        TrainingRun(tmp_path, "standard", task=SMALL, settings=settings, checkpoint_every=3)
    with pytest.raises(ValueError, match=r"budget_episodes: 3 must be a positive multiple of n_envs \(2\)"):
        TrainingRun(tmp_path, "standard", task=SMALL, settings=settings).train(3, progress=False)


def test_a_callback_sees_every_step_and_can_stop_training(tmp_path):
    class StopAfter(BaseCallback):
        def __init__(self, steps: int):
            super().__init__()
            self.steps, self.calls = steps, 0

        def _on_step(self) -> bool:
            self.calls += 1
            return self.calls < self.steps

    stop = StopAfter(15)  # in the second episode: training stops at the checkpoint after it, not inside it
    run = TrainingRun(tmp_path, "standard", task=SMALL, settings=LearnerSettings(**TINY), checkpoint_every=2)
    state = run.train(6, progress=False, callbacks=[stop])
    assert stop.calls == 20 and state["episodes"] == 2 and state["timesteps"] == 20
    assert run.train(4, progress=False)["episodes"] == 4  # and it resumes from there
    with pytest.raises(ValueError, match=r"callbacks: .* must be a stable_baselines3 BaseCallback"):
        run.train(6, progress=False, callbacks=[lambda: None])


def test_a_warm_start_needs_networks_of_the_same_shape(tmp_path):
    donor = TrainingRun(tmp_path, "standard", task=SMALL, settings=LearnerSettings(**TINY))
    donor.train(1, progress=False)
    run = TrainingRun(tmp_path, "config-2", task=SMALL, settings=LEARNERS["tqc"])
    with pytest.raises(ValueError, match=r"warm_start: .* was trained with algorithm 'sac', this run has 'tqc'"):
        run.train(1, warm_start=donor, progress=False)


@pytest.mark.parametrize(("fields", "message"), [
    ({"algorithm": "ppo"}, "algorithm: 'ppo' is not known; allowed are sac, tqc, crossq"),
    ({"algorithm": "tqc", "critic_dropout": 0.01}, "only for algorithm 'sac'"),
    ({"critic_dropout": 1.0}, r"critic_dropout: 1.0 must be a number in \[0, 1\)"),
    ({"critic_layer_norm": "yes"}, "critic_layer_norm: 'yes' must be true or false"),
    ({"n_quantiles": 2, "top_quantiles_to_drop": 2}, "top_quantiles_to_drop: 2 must be below n_quantiles"),
    ({"n_envs": 0}, "n_envs: 0 must be an integer ≥ 1"),
])
def test_bad_learner_settings_name_the_field(fields, message):
    with pytest.raises(ValueError, match=message):
        LearnerSettings(**fields)


def test_settings_files_round_trip_and_name_bad_fields(tmp_path):
    path = tmp_path / "tqc.yaml"
    path.write_text("learner:\n  algorithm: tqc\n  net_arch: [64, 64]\n  gradient_steps: 4\n")
    assert LearnerSettings.load(path) == LearnerSettings(algorithm="tqc", net_arch=(64, 64), gradient_steps=4)
    assert LearnerSettings.load(path).label == "tqc 64x64 g4"
    path.write_text("algorithm: sac\nlr: 0.1\n")
    with pytest.raises(ValueError, match=r"tqc.yaml: unknown field\(s\) \['lr'\]"):
        LearnerSettings.load(path)


def test_learning_happens_at_a_small_scale(tmp_path, monkeypatch):
    """A free-flowing powder (it pours from a few degrees of pitch, so random actions dose and are rewarded):
    after 25 episodes the deterministic policy errs far less than the untrained one, which stays level and
    doses nothing (measured: 1.28 mg after 15 episodes, 0.07 after 25, 0.15 after 35; with shock propagation,
    before issue 29, the powder poured more slowly and 15 episodes sufficed)."""
    monkeypatch.setenv("POWDER_CODESIGN_DATA", str(tmp_path / "data"))
    slick = Material("slick", 15.0, parameter_sets=(ParticleParams.from_friction(0.02, 0.0, 0.1),),
                     in_distribution=False, note="a test powder")
    MaterialLibrary.shipped().updated([slick], path=user_path()).write()
    task = TaskConfig(load_mg=(6.0, 8.0), target_mg=2.0, materials=("slick",))
    settings = LearnerSettings(net_arch=(64, 64), batch_size=64, learning_starts_episodes=3, gradient_steps=8)
    run = TrainingRun(tmp_path / "runs", "standard", seed=0, task=task, settings=settings, checkpoint_every=25)
    untrained = run._new_model(run.make_env())
    protocol = {"task": task, "episodes_per_material": 3, "seed": 7}
    before = evaluate(lambda o: untrained.predict(o, deterministic=True)[0], "standard", **protocol).score
    run.train(25, progress=False)
    after = evaluate(run.controller(), "standard", **protocol).score
    assert before == pytest.approx(2.0, abs=0.05)  # dispensed (next to) nothing
    assert after < 0.6 * before


def test_demonstrations_fill_the_buffer_count_as_episodes_and_resume(tmp_path):
    settings = LearnerSettings(demonstration_episodes=2, learning_starts_episodes=0, **{
        k: v for k, v in TINY.items() if k != "learning_starts_episodes"})
    whole = TrainingRun(tmp_path / "whole", "standard", seed=4, task=SMALL, settings=settings, checkpoint_every=4)
    state = whole.train(4, progress=False)
    assert (state["episodes"], state["transitions"], state["timesteps"]) == (4, 40, 20)  # 2 of them demonstrated
    curve = whole._read_curve()
    assert [e for e, _, _ in curve] == [1, 2, 3, 4] and max(err for _, _, err in curve[:2]) < 2.0  # they dosed
    parts = TrainingRun(tmp_path / "parts", "standard", seed=4, task=SMALL, settings=settings, checkpoint_every=3)
    parts.train(3, progress=False)
    TrainingRun.from_folder(parts.folder).train(4, progress=False)
    assert np.array_equal(policy_weights(whole.load_model()), policy_weights(parts.load_model()))
    with pytest.raises(ValueError, match=r"budget_episodes: 1 is below demonstration_episodes \(2\)"):
        TrainingRun(tmp_path / "short", "standard", task=SMALL, settings=settings).train(1, progress=False)
    with pytest.raises(ValueError, match=r"demonstration_episodes: 3 must be a multiple of n_envs \(2\)"):
        LearnerSettings(demonstration_episodes=3, n_envs=2)
    # a warm-started run copies a policy that doses already: it plays no demonstrations, all episodes learn
    warm = TrainingRun(tmp_path / "warm", "config-2", task=SMALL, settings=settings)
    state = warm.train(1, warm_start=whole, progress=False)
    assert (state["episodes"], state["transitions"], state["timesteps"]) == (1, 10, 10)
    # with the donor's buffer: its 40 transitions (demonstrations included) before the run's own 10
    along = TrainingRun(tmp_path / "along", "config-2", task=SMALL, settings=settings)
    assert along.train(1, warm_start=whole, progress=False, warm_start_buffer=True)["transitions"] == 50
    buffer = along._resume_model(along.make_training_env(), along.state()).replay_buffer
    donor = whole._resume_model(whole.make_training_env(), whole.state()).replay_buffer
    assert np.array_equal(buffer.observations[:40], donor.observations[:40])
