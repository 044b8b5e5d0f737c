"""``powder-codesign train`` and ``evaluate`` through the real entry point."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from powder_codesign.train import LearnerSettings


def run(*args: str, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powder_codesign.cli.main", *args], capture_output=True,
                          text=True, timeout=600, env=env)


@pytest.mark.slow
def test_train_then_resume_then_evaluate(tmp_path):
    env = dict(os.environ, POWDER_CODESIGN_CACHE=str(tmp_path / "cache"))
    common = ["--materials", "salt", "--target-mg", "2", "--load-mg", "6,8"]
    sac = ["--learner-name", "sac", "--sac", "net_arch=16,16", "--sac", "batch_size=16", "--sac", "ent_coef=0.02"]
    proc = run("train", "--preset", "standard", "--episodes", "2", "--out", str(tmp_path / "runs"), *common, *sac,
               "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    state = json.loads(proc.stdout)
    assert state["episodes"] == 2 and state["transitions"] == 20
    assert state["settings"]["net_arch"] == [16, 16] and state["settings"]["ent_coef"] == 0.02
    assert "episode 2/2" in proc.stderr
    # a resume with other SAC settings is refused, naming them
    proc = run("train", "--preset", "standard", "--episodes", "3", "--out", str(tmp_path / "runs"), *common,
               *sac[:4], "--json", env=env)
    assert proc.returncode != 0 and "ent_coef 0.02 -> 0.01" in proc.stderr
    proc = run("train", "--preset", "standard", "--episodes", "3", "--out", str(tmp_path / "runs"), *common, *sac,
               "--json", env=env)
    assert json.loads(proc.stdout)["episodes"] == 3
    # a warm start that takes the donor's replay buffer along: its 30 transitions and this run's 10
    proc = run("train", "--preset", "config-2", "--episodes", "1", "--out", str(tmp_path / "runs"), *common, *sac,
               "--warm-start", state["folder"], "--warm-start-buffer", "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["transitions"] == 40
    out = tmp_path / "eval"
    proc = run("evaluate", "--run", state["folder"], "--episodes-per-material", "1", "--out", str(out), *common,
               "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert set(summary["per_material"]) == {"salt"} and 0 <= summary["score_mg"] <= 2.0
    assert (out / "evaluation.json").exists() and (out / "errors.csv").read_text().startswith("material,")


def test_evaluate_needs_exactly_one_controller():
    proc = run("evaluate")
    assert proc.returncode == 2 and "exactly one of --run" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_train_refuses_unknown_or_bad_sac_settings():
    proc = run("train", "--sac", "alpha=0.1")
    assert proc.returncode == 2 and "unknown field(s) ['alpha']" in proc.stderr and "ent_coef" in proc.stderr
    proc = run("train", "--sac", "ent_coef=-1")
    assert proc.returncode == 2 and "ent_coef: -1 must be a positive number" in proc.stderr
    proc = run("train", "--sac", "net_arch=wide")
    assert proc.returncode == 2 and "net_arch: 'wide' must be comma-separated" in proc.stderr
    proc = run("train", "--warm-start-buffer")
    assert proc.returncode == 2 and "--warm-start-buffer needs --warm-start DIR" in proc.stderr


def test_train_takes_a_learner_config_file_and_pairs_over_it(tmp_path):
    env = dict(os.environ, POWDER_CODESIGN_CACHE=str(tmp_path / "cache"))
    config = tmp_path / "tqc.yaml"
    config.write_text("learner:\n  algorithm: tqc\n  net_arch: [16, 16]\n  batch_size: 64\n  n_quantiles: 5\n")
    proc = run("train", "--preset", "standard", "--episodes", "1", "--out", str(tmp_path / "runs"), "--materials",
               "salt", "--target-mg", "2", "--load-mg", "6,8", "--learner-config", str(config),
               "--learner", "batch_size=16", "--learner", "critic_layer_norm=false", "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    settings = json.loads(proc.stdout)["settings"]
    assert (settings["algorithm"], settings["net_arch"], settings["n_quantiles"]) == ("tqc", [16, 16], 5)
    assert settings["batch_size"] == 16 and settings["critic_layer_norm"] is False
    config.write_text("algorithm: ppo\n")
    proc = run("train", "--learner-config", str(config))
    assert proc.returncode == 2 and "algorithm: 'ppo' is not known; allowed are sac, tqc, crossq" in proc.stderr


def test_a_validated_run_says_which_policy_is_its_own(tmp_path):
    env = dict(os.environ, POWDER_CODESIGN_CACHE=str(tmp_path / "cache"))
    common = ["--materials", "salt", "--target-mg", "2", "--load-mg", "6,8"]
    learner = ["--learner-name", "sac", "--learner", "net_arch=16,16", "--learner", "validate_every=1",
               "--learner", "validation_episodes=1"]
    proc = run("train", "--preset", "standard", "--episodes", "2", "--out", str(tmp_path / "runs"), *common,
               *learner, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "2 episodes, 20 transitions" in proc.stdout and "its policy: the best validated, episode " in proc.stdout
    proc = run("train", "--learner", "validate_every=-5")
    assert proc.returncode == 2 and "validate_every: -5 must be an integer ≥ 0" in proc.stderr


def test_train_defaults_to_the_measured_best_learner_and_takes_the_papers_sac_by_name(tmp_path):
    from powder_codesign.cli.train import learner_settings
    from powder_codesign.train.named import DROQ_G09

    assert learner_settings(()) == DROQ_G09 and learner_settings((), name="droq-g09") == DROQ_G09
    assert learner_settings(("batch_size=16",), name="sac") == LearnerSettings(batch_size=16)
    assert (DROQ_G09.gamma, DROQ_G09.validate_every, DROQ_G09.revalidate_best) == (0.9, 30, 3)
    # the shipped configuration file is the same learner
    assert LearnerSettings.load(Path(__file__).parents[2] / "configs/learners/droq-g09.yaml") == DROQ_G09
    # through the entry point: the default plays droq-g09's 10 demonstrations first, so 2 episodes are too few
    proc = run("train", "--preset", "standard", "--episodes", "2", "--out", str(tmp_path / "runs"))
    assert proc.returncode == 2 and "budget_episodes: 2 is below demonstration_episodes (10)" in proc.stderr
    proc = run("train", "--learner-name", "sac", "--learner-config", str(tmp_path / "x.yaml"))
    assert proc.returncode == 2 and "x.yaml" in proc.stderr
    (tmp_path / "x.yaml").write_text("algorithm: sac\n")
    proc = run("train", "--learner-name", "sac", "--learner-config", str(tmp_path / "x.yaml"))
    assert proc.returncode == 2 and "either --learner-name or --learner-config" in proc.stderr
    proc = run("train", "--learner-name", "ppo")
    assert proc.returncode == 2 and "'ppo' is not one of 'droq-g09', 'sac'" in proc.stderr
