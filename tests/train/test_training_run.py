"""Training runs: budgets in episodes, atomic checkpoints, resume, warm start; evaluation and baseline."""

from __future__ import annotations

import numpy as np
import pytest

import powder_codesign  # noqa: F401
from powder_codesign.train import (
    CheckpointError,
    LearnerSettings,
    ScriptedController,
    TrainingRun,
    checkpoint,
    evaluate,
    resume,
)
from tests.train.conftest import policy_weights

SMALL = {"load_mg": (6.0, 8.0), "target_mg": 2.0, "materials": ["salt"]}
TINY_NET = LearnerSettings(net_arch=(32, 32), batch_size=32, learning_starts_episodes=1)


def test_resume_to_a_larger_budget_continues_the_same_run(tmp_path):
    run = TrainingRun(tmp_path, "standard", seed=1, env_kwargs=SMALL, settings=TINY_NET, checkpoint_every=2)
    state = run.train(3, progress=False)
    assert (state["episodes"], state["transitions"], state["timesteps"]) == (3, 30, 30)
    after_3 = policy_weights(run.load_model())
    fresh = policy_weights(TrainingRun(tmp_path / "other", "standard", seed=2, env_kwargs=SMALL,
                                 settings=TINY_NET)._new_model(run.make_env()))
    resumed = TrainingRun(tmp_path, "standard", seed=1, env_kwargs=SMALL, settings=TINY_NET, checkpoint_every=2)
    assert resumed.train(3, progress=False)["episodes"] == 3  # already there: nothing to do
    state = resumed.train(9, progress=False)
    assert (state["episodes"], state["transitions"], state["timesteps"]) == (9, 90, 90)
    model = resumed.load_model()
    resume.load_buffer(model.replay_buffer, checkpoint.file(resumed.folder, "replay_buffer.npz"))
    assert model.replay_buffer.size() == 90
    after_9 = policy_weights(model)
    # six more episodes of small gradient steps moved the networks a little; a new network is far away
    assert 0 < np.linalg.norm(after_9 - after_3) < 0.2 * np.linalg.norm(fresh - after_3)
    with pytest.raises(ValueError, match="budget_episodes"):
        resumed.train(5, progress=False)


def test_warm_start_copies_the_networks_and_starts_a_fresh_buffer(tmp_path):
    donor = TrainingRun(tmp_path, "standard", seed=0, env_kwargs=SMALL, settings=TINY_NET)
    donor.train(3, progress=False)
    no_updates = LearnerSettings(net_arch=(32, 32), batch_size=32, learning_starts_episodes=10)
    run = TrainingRun(tmp_path, "config-2", seed=0, env_kwargs=SMALL, settings=no_updates)
    state = run.train(1, warm_start=donor, progress=False)
    assert state["warm_start"] == str(donor.folder) and state["transitions"] == 10
    assert np.array_equal(policy_weights(run.load_model()), policy_weights(donor.load_model()))


def test_a_corrupt_or_partial_checkpoint_is_detected(tmp_path):
    run = TrainingRun(tmp_path, "standard", seed=0, env_kwargs=SMALL, settings=TINY_NET)
    run.train(1, progress=False)
    model = checkpoint.file(run.folder, "model.zip")
    original = model.read_bytes()
    data = bytearray(original)
    data[len(data) // 2] ^= 0xFF
    model.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match=r"model\.zip.*do not match"):
        run.train(2, progress=False)
    model.write_bytes(original)
    assert run.state()["episodes"] == 1
    checkpoint.file(run.folder, "replay_buffer.npz").unlink()
    with pytest.raises(CheckpointError, match="missing"):
        run.state()


def test_evaluation_protocol_and_the_scripted_baseline():
    idle = evaluate(lambda obs: np.array([-1.0, -1.0]), "standard", episodes_per_material=2, **SMALL)
    assert idle.errors == {"salt": [2.0, 2.0]}  # nothing dispensed: the whole target is missing
    assert idle.score == pytest.approx(2.0)
    scripted = evaluate(ScriptedController(), "standard", episodes_per_material=2, **SMALL)
    assert scripted.score < idle.score
    assert scripted.per_material["salt"]["mean_mg"] == pytest.approx(np.mean(scripted.errors["salt"]))


@pytest.mark.parametrize(("field", "value"), [("ent_coef", "often"), ("ent_coef", -0.1), ("ent_coef", "auto_x"),
                                              ("target_entropy", "low"), ("gradient_steps", 0)])
def test_bad_sac_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        LearnerSettings(**{field: value})


def test_entropy_settings_reach_the_sac_model(tmp_path):
    fixed = TrainingRun(tmp_path, "standard", env_kwargs=SMALL,
                        settings=LearnerSettings(net_arch=(16, 16), ent_coef=0.01))
    assert fixed._new_model(fixed.make_env()).ent_coef_tensor.item() == pytest.approx(0.01)
    learnt = TrainingRun(tmp_path, "standard", env_kwargs=SMALL,
                         settings=LearnerSettings(net_arch=(16, 16), target_entropy=-6.0))
    assert learnt._new_model(learnt.make_env()).target_entropy == -6.0


def test_a_checkpoint_from_before_a_task_field_resumes_and_another_task_is_refused(tmp_path):
    """A task field added since a checkpoint was written (``shake_time_s``) takes its default when that run
    resumes; a resume on another task names the field that differs."""
    import json

    from powder_codesign.env.task import TaskConfig

    task = TaskConfig(load_mg=(6.0, 8.0), target_mg=2.0, materials=("salt",))
    run = TrainingRun(tmp_path, "standard", seed=0, task=task, settings=TINY_NET)
    run.train(1, progress=False)
    manifest = run.folder / checkpoint.MANIFEST
    data = json.loads(manifest.read_text())
    del data["state"]["task"]["shake_time_s"]  # as written before the field existed
    manifest.write_text(json.dumps(data))
    assert TrainingRun(tmp_path, "standard", seed=0, task=task, settings=TINY_NET).train(2, progress=False)[
        "episodes"] == 2
    slower = TaskConfig(load_mg=(6.0, 8.0), target_mg=2.0, materials=("salt",), shake_time_s=0.1)
    with pytest.raises(ValueError, match=r"task: shake_time_s 0.05 -> 0.1 differ"):
        TrainingRun(tmp_path, "standard", seed=0, task=slower, settings=TINY_NET).train(3, progress=False)
