"""Base policies: cold trials start from the most similar base design's networks; the run keeps its copy;
a base of another network shape, or a name that is neither shipped nor a folder, is refused at once."""

from __future__ import annotations

import shutil
from dataclasses import replace

import numpy as np
import pytest

from powder_codesign import ToolDesign, similarity
from powder_codesign.search import Objective, preset
from powder_codesign.search.base_policy import BasePolicies, import_base, shipped_names
from powder_codesign.search.layout import RunLayout
from powder_codesign.search.run import prepare_run
from powder_codesign.train import LearnerSettings, TrainingRun
from powder_codesign.train.named import DROQ_G09
from tests.search.conftest import SALT, TINY_LEARNER

#: No update in a trial's first two episodes: a one-episode trial's policy is exactly where it started.
LATE = replace(TINY_LEARNER, learning_starts_episodes=2)


def _actor(run: TrainingRun) -> np.ndarray:
    return np.concatenate([p.detach().numpy().ravel() for p in run.load_model().policy.actor.parameters()])


@pytest.fixture
def base_root(tmp_path):
    """Trained runs of two designs (seeds 5 and 6: networks that differ): a folder of base policies."""
    root = tmp_path / "bases"
    for seed, name in enumerate(("standard", "config-2"), start=5):
        TrainingRun(root, name, seed=seed, task=SALT, settings=LATE).train(1, progress=False)
    return root


def test_a_cold_trial_starts_from_the_most_similar_base(tmp_path, tiny, base_root):
    config = replace(tiny, use_similarity=False, base_policy=str(base_root), learner=LATE)
    out = tmp_path / "run"
    prepare_run(out, config, "search", False)
    shutil.rmtree(base_root / ToolDesign.preset("standard").key)  # the run holds its own copy
    objective = Objective(config, out)
    design = ToolDesign(1.05, 0.75, ToolDesign.preset("config-2").spikes)
    nearest = max(("standard", "config-2"), key=lambda n: similarity(design, ToolDesign.preset(n)))
    assert nearest == "config-2"
    record = objective(design, 1)
    assert record.status == "ok" and record.base == ToolDesign.preset(nearest).key and record.lineage == "base"
    assert record.warm_start is None and record.episodes == [1]
    trial = objective.training_run(RunLayout(out).lineage("base"), design, config.seed)
    base = TrainingRun.from_folder(out / "base" / ToolDesign.preset(nearest).key / "seed-6")
    assert np.array_equal(_actor(trial), _actor(base))
    # the base's replay buffer came along: its 10 transitions and the trial's own 10
    assert (trial.state()["transitions"], base.state()["transitions"]) == (20, 10)
    assert not np.array_equal(_actor(trial), _actor(TrainingRun.from_folder(
        out / "base" / ToolDesign.preset("standard").key / "seed-5")))
    promoted = objective(design, 3)  # a promotion continues the lineage, not the base
    assert promoted.base is None and promoted.episodes == [2] and promoted.lineage == "base"


def test_a_trial_planned_from_a_base_that_is_gone_crashes_instead_of_training_from_scratch(tmp_path, tiny,
                                                                                          base_root):
    config = replace(tiny, use_similarity=False, base_policy=str(base_root), learner=LATE)
    out = tmp_path / "run"
    prepare_run(out, config, "search", False)
    design = ToolDesign(1.05, 0.75)
    plan = Objective(config, out).plan(design, 1)
    shutil.rmtree(out / "base")
    outcome = Objective(config, out).execute(design, 1, plan)  # as a worker that no longer sees the base
    assert outcome.status == "crashed" and "holds no base policies" in outcome.error
    assert not (RunLayout(out).lineage("base") / design.key).exists()


def test_without_a_base_a_cold_trial_starts_from_scratch(tmp_path, tiny):
    objective = Objective(replace(tiny, use_similarity=False), tmp_path)
    assert objective.base is None
    plan = objective.plan(ToolDesign(), 1)
    assert (plan.lineage, plan.base) == ("scratch", None)


def test_a_base_of_another_shape_is_refused_before_the_run_starts(tmp_path, tiny, base_root):
    config = replace(tiny, base_policy=str(base_root), learner=LearnerSettings(net_arch=(8, 8)))
    out = tmp_path / "run"
    with pytest.raises(ValueError, match=r"base_policy: .* was trained with net_arch \(16, 16\) \(the learner has "
                                         r"\(8, 8\)\)"):
        prepare_run(out, config, "search", False)
    assert not (out / "run.json").exists()
    prepare_run(out, replace(config, learner=LATE), "search", False)  # the same folder, once the base fits


def test_a_base_must_be_shipped_or_a_folder(tmp_path, tiny):
    with pytest.raises(ValueError, match=r"base_policy: 'nowhere' is neither a shipped policy "
                                         r"\(droq-g09-standard, droq-standard\) nor a folder of training runs"):
        prepare_run(tmp_path / "run", replace(tiny, base_policy="nowhere"), "search", False)
    with pytest.raises(ValueError, match="holds no training runs"):
        import_base(str(tmp_path), tmp_path / "copy", TINY_LEARNER)
    with pytest.raises(ValueError, match="base_policy: 3 must be a shipped policy's name or a folder"):
        replace(tiny, base_policy=3)


@pytest.mark.parametrize("name", ["demo", "scaled"])
def test_the_shipped_base_fits_the_presets_learner(tmp_path, name):
    demo = preset(name)
    assert demo.base_policy == "droq-g09-standard" and demo.base_policy in shipped_names()
    import_base(demo.base_policy, tmp_path / "base", demo.learner)
    bases = BasePolicies.read(tmp_path / "base")
    standard = ToolDesign.preset("standard")
    assert [r.design.key for r in bases.runs] == [standard.key]
    assert bases.nearest(standard, demo.similarity_weights) == (standard.key, pytest.approx(1.0))
    assert bases.runs[0].episodes == 330 and bases.runs[0].settings.critic_layer_norm
    # it was trained by the default learner, droq-g09 (the preset's learner is that without demonstrations)
    assert bases.runs[0].settings == DROQ_G09 == replace(demo.learner, demonstration_episodes=10)
    assert bases.runs[0].state()["validation"]["policy_episode"] > 0  # its policy: the re-validated pick
