"""The best design against the standard tool: trained alike, evaluated on the same episodes, kept."""

from __future__ import annotations

from dataclasses import replace

from powder_codesign import ToolDesign
from powder_codesign.search import Registry, run_search
from powder_codesign.search.comparison import compare_with_standard, paired_test
from powder_codesign.search.layout import RunLayout
from powder_codesign.train import TrainingRun, evaluate
from powder_codesign.utils.io import read_json


def test_the_standard_tool_is_trained_like_the_best_and_scored_on_the_same_episodes(tmp_path, tiny):
    config = replace(tiny, total_episodes=2)
    out = tmp_path / "run"
    assert compare_with_standard(out, config, log=lambda m: None) is None  # nothing to compare yet
    run_search(config, out, log=lambda m: None)
    best = Registry(out).best()[0]
    result = compare_with_standard(out, config, episodes_per_material=2, fidelity="low", log=lambda m: None)
    standard = ToolDesign.preset("standard")
    assert result["best"]["key"] == best.key and result["standard"]["key"] == standard.key
    run = TrainingRun(RunLayout(out).comparison_policies, standard, config.seed, task=config.task,
                      settings=config.learner)
    assert run.episodes == best.budget  # as many episodes as the best design's trials gave it
    seed = result["settings"]["seed"]
    again = evaluate(run.controller(), standard, "low", episodes_per_material=2, task=config.task, seed=seed)
    assert result["standard"]["errors"] == again.errors  # the episodes are those of the seed it names
    assert seed != config.seed  # held out from the search's evaluations
    assert set(result["best"]["errors"]) == set(result["standard"]["errors"]) == set(config.task.materials)
    assert result["improvement"] == 1 - result["best"]["error_mg"] / result["standard"]["error_mg"]
    # the paired test pairs the two designs' errors of the same episodes (powder by powder, in episode order)
    pairs = [[e for m in config.task.materials for e in result[name]["errors"][m]] for name in ("best", "standard")]
    assert result["test"] == paired_test(*pairs) and result["test"]["n"] == 2 * len(config.task.materials)
    assert read_json(RunLayout(out).comparison, "a comparison") == result
    assert compare_with_standard(out, config, episodes_per_material=2, fidelity="low",
                                 log=lambda m: (_ for _ in ()).throw(AssertionError(m))) == result  # kept
