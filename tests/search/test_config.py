"""SearchConfig: presets, files, validation."""

from __future__ import annotations

from dataclasses import replace

import pytest

from powder_codesign.search import SearchConfig, preset
from powder_codesign.train.named import DROQ_G09


def test_presets():
    paper = preset("paper")
    assert (paper.eta, paper.b_min, paper.b_max, paper.n_seeds, paper.total_episodes) == (3, 330, 3000, 2, 200_000)
    assert paper.grid_warm_start and paper.rungs == (333, 1000, 3000)
    demo = preset("demo")
    assert demo.rungs == (1, 3, 9) and demo.use_similarity and demo.task == paper.task  # the paper's task
    assert (demo.base_policy, demo.workers, demo.learner.critic_layer_norm) == ("droq-g09-standard", 2, True)
    # every preset trains the measured best learner; those that start from the base without its demonstrations
    assert paper.learner == DROQ_G09 == SearchConfig().learner and paper.base_policy is None
    assert demo.learner == replace(DROQ_G09, demonstration_episodes=0)
    scaled = preset("scaled")
    assert (scaled.eta, scaled.n_seeds, scaled.rungs, scaled.total_episodes) == (3, 2, (30, 90, 270), 1260)
    assert scaled.use_similarity and scaled.grid_warm_start and scaled.grid_episodes == 30
    assert (scaled.learner, scaled.base_policy) == (demo.learner, "droq-g09-standard")
    with pytest.raises(ValueError, match=r"preset: 'fast'.*demo, paper, scaled"):
        preset("fast")


def test_yaml_and_toml_files(tmp_path):
    y = tmp_path / "s.yaml"
    y.write_text("preset: demo\nb_max: 27\nmaterials: [salt, sand]\nlearner:\n  batch_size: 32\n")
    config = SearchConfig.load(y)
    assert config.b_max == 27 and config.task.materials == ("salt", "sand") and config.learner.batch_size == 32
    assert config.learner.net_arch == preset("demo").learner.net_arch  # the rest of the preset's learner settings stay
    t = tmp_path / "s.toml"
    t.write_text("n_seeds = 3\nsigma = 0.9\nload_mg = [6, 8]\n[sac]\nnet_arch = [32, 32]\n")  # the older name
    config = SearchConfig.load(t, base="demo")
    assert (config.n_seeds, config.sigma, config.task.load_mg, config.learner.net_arch) == (3, 0.9, (6, 8), (32, 32))
    assert SearchConfig.from_dict(config.to_dict()) == config


@pytest.mark.parametrize(("data", "message"), [
    ({"b_mn": 3}, r"unknown key\(s\) \['b_mn'\]"),
    ({"learner": {"lr": 1}}, r"learner: unknown field\(s\) \['lr'\]"),
    ({"learner": {"algorithm": "ppo"}}, "algorithm: 'ppo' is not known; allowed are sac, tqc, crossq"),
    ({"learner": {"n_envs": 2}}, "learner.n_envs: 2 is not allowed in a search"),
    ({"eta": 1}, r"eta: 1 must be an integer in \[2, 100\]"),
    ({"b_min": 10, "b_max": 9}, "b_max: 9 is below b_min"),
    ({"sigma": 1.5}, r"sigma: 1.5 is outside the allowed range \(0, 1\]"),
    ({"phi": 0}, "phi: 0 is outside"),
    ({"fidelity": "mid"}, "fidelity: 'mid' is not one of low, high"),
    ({"n_seeds": 1.5}, "n_seeds: 1.5 must be an integer"),
    ({"use_similarity": "yes"}, "use_similarity: 'yes' is not a boolean"),
    ({"similarity_weights": [0.5, 0.5, 0.5]}, "weights"),
    ({"load_mg": [8, 6]}, "load_mg"),
])
def test_validation_names_field_value_and_allowed(data, message):
    with pytest.raises(ValueError, match=message):
        SearchConfig.from_dict(data)


def test_bad_files(tmp_path):
    bad = tmp_path / "s.json"
    bad.write_text("{}")
    with pytest.raises(ValueError, match=r"allowed are \.yaml, \.yml, \.toml"):
        SearchConfig.load(bad)
    y = tmp_path / "s.yaml"
    y.write_text("preset: paper\n")
    with pytest.raises(ValueError, match="names preset 'paper' but 'demo'"):
        SearchConfig.load(y, base="demo")


def test_a_run_file_from_before_donor_buffer_keeps_the_fresh_buffer_it_was_run_with(tmp_path, tiny):
    import json

    from powder_codesign.search.run import prepare_run

    assert SearchConfig().donor_buffer and preset("scaled").donor_buffer
    for job in ("search", "grid"):
        out = tmp_path / job
        prepare_run(out, tiny, job, resume=False)
        saved = json.loads((out / "run.json").read_text())
        del saved["config"]["donor_buffer"]  # as a run started before the field existed wrote it
        (out / "run.json").write_text(json.dumps(saved))
        assert not SearchConfig.from_run_file(saved["config"]).donor_buffer
        if job == "search":  # its later warm starts would differ: refused, naming the field
            with pytest.raises(ValueError, match=r"settings differ .*\(donor_buffer False -> True\)"):
                prepare_run(out, tiny, job, resume=True)
            prepare_run(out, replace(tiny, donor_buffer=False), job, resume=True)
        else:  # a grid never warm-starts from a donor, nor minds the similarity settings
            prepare_run(out, replace(tiny, use_similarity=not tiny.use_similarity, phi=0.5), job, resume=True)
