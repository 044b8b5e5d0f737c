"""ONNX export of a trained SAC policy: same actions as PyTorch, no torch at run time, sidecar, bad files."""

from __future__ import annotations

import ast
import json
import shutil
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import powder_codesign  # noqa: F401
from powder_codesign.deploy import OnnxPolicy, PolicyFileError, PolicyScaling, PolicySidecar, export_policy
from powder_codesign.deploy.onnx_policy import file_sha256, sidecar_path
from powder_codesign.env import ENV_ID
from powder_codesign.env.task import TaskConfig
from powder_codesign.train import LearnerSettings, TrainingRun

pytestmark = pytest.mark.timeout(120)

SMALL = {"load_mg": (6.0, 8.0), "target_mg": 2.0, "materials": ["salt"]}
TINY_FIELDS = {"net_arch": (32, 32), "batch_size": 32, "learning_starts_episodes": 1}
TINY_NET = LearnerSettings(**TINY_FIELDS)
POLICY_MODULE = Path(__file__).parents[2] / "src" / "powder_codesign" / "deploy" / "onnx_policy.py"


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[TrainingRun, Path, PolicySidecar]]:
    """A run trained for 2 episodes (tiny network, small load) and its exported policy."""
    root = tmp_path_factory.mktemp("onnx")
    mp = pytest.MonkeyPatch()
    mp.setenv("POWDER_CODESIGN_CACHE", str(root / "cache"))
    run = TrainingRun(root / "runs", "standard", seed=3, env_kwargs=SMALL, settings=TINY_NET)
    run.train(2, progress=False)
    sidecar = export_policy(run.folder, root / "policy.onnx")
    yield run, root / "policy.onnx", sidecar
    mp.undo()


def test_onnx_actions_equal_the_pytorch_policy(exported):
    run, path, sidecar = exported
    policy = OnnxPolicy(path)
    model = run.load_model()
    obs = np.random.default_rng(7).uniform([0, 0, 0], [10, 10, 1], size=(1000, 3)).astype(np.float32)
    torch_actions = model.predict(obs, deterministic=True)[0]
    onnx_actions = policy.predict(obs)
    diff = float(np.max(np.abs(onnx_actions - torch_actions)))
    print(f"max |ONNX - torch| on 1000 observations: {diff:.3g}")
    assert onnx_actions.shape == (1000, 2) and diff < 1e-5
    assert sidecar.check["max_abs_diff"] < 1e-5 and sidecar.check["observations"] == 1000
    # one observation at a time gives the same as the batch, and as predict() of a single observation
    for o in obs[:5]:
        assert np.allclose(policy.predict(o), model.predict(o, deterministic=True)[0], atol=1e-5, rtol=0)


def test_the_policy_observes_and_acts_exactly_as_the_environment(exported):
    _, path, _ = exported
    policy = OnnxPolicy(path)
    env = gym.make(ENV_ID, design="standard", **SMALL)
    obs, info = env.reset(seed=0)
    for _ in range(3):
        assert np.array_equal(policy.scaling.observation(info["reading_mg"], info["target_mg"], info["pitch_deg"]),
                              obs)
        action = policy.predict(obs)
        before = info["pitch_deg"]
        obs, _, _, _, info = env.step(action)
        incline, shake = policy.scaling.command(action)
        assert info["pitch_deg"] == pytest.approx(min(max(before + incline, 0.0), 45.0), abs=1e-6)
        assert 0.0 <= shake <= 3.0
    env.close()
    s = policy.scaling
    step = TaskConfig().max_incline_deg  # the policy acts on the task's action scale
    assert (s.target_scale_mg, s.max_pitch_deg, s.max_incline_deg, s.max_shake_mm) == (2.0, 45.0, step, 3.0)
    assert s.command([2.0, -3.0]) == (step, 0.0)  # clipped to [-1, 1] first
    assert s.command([0.5, 0.0]) == (0.5 * step, 1.5)
    assert np.array_equal(s.observation(-0.3, 2.0, 90.0), np.array([0.0, 1.0, 1.0], np.float32))
    assert s.observation(1e6, 2.0, 0.0)[0] == 10.0
    assert policy.step(1.0, 2.0, 9.0).observation == pytest.approx((0.5, 1.0, 0.2))
    with pytest.raises(ValueError, match="reading_mg"):
        policy(float("nan"), 2.0, 0.0)


def test_onnx_policy_runs_without_torch(exported, tmp_path):
    _, path, _ = exported
    script = f"""
import json, sys
BLOCKED = {{"torch", "stable_baselines3", "onnx"}}
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"{{name}} is blocked")
sys.meta_path.insert(0, Block())
from powder_codesign.deploy.onnx_policy import OnnxPolicy
import powder_codesign.deploy
policy = OnnxPolicy({str(path)!r})
loaded = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
print(json.dumps({{"command": policy(1.0, 2.0, 3.0), "loaded": loaded}}))
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["loaded"] == []
    assert out["command"] == list(OnnxPolicy(path)(1.0, 2.0, 3.0))
    # the module's file alone, copied elsewhere, runs the policy with numpy and onnxruntime only
    alone = f"""
import json, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {{"torch", "stable_baselines3", "onnx", "powder_codesign", "gymnasium"}}:
            raise ImportError(f"{{name}} is blocked")
sys.meta_path.insert(0, Block())
import onnx_policy
print(json.dumps(onnx_policy.OnnxPolicy({str(path)!r})(1.0, 2.0, 3.0)))
"""
    shutil.copy(POLICY_MODULE, tmp_path / "onnx_policy.py")
    proc = subprocess.run([sys.executable, "-c", alone], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == out["command"]
    # and the module itself names nothing but the standard library, numpy, onnxruntime and our io helper
    tree = ast.parse(POLICY_MODULE.read_text())
    names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    foreign = {n for n in names if n.split(".")[0] not in sys.stdlib_module_names}
    assert foreign <= {"numpy", "onnxruntime", "powder_codesign.utils.io", "powder_codesign.errors"}, foreign


def test_sidecar_round_trip(exported):
    run, path, sidecar = exported
    side = sidecar_path(path)
    assert side.name == "policy.onnx.json"
    read = PolicySidecar.read(side)
    assert read == sidecar == PolicySidecar.from_dict(json.loads(json.dumps(sidecar.to_dict())))
    assert read.design_key == run.design.key and read.run_state == run.state()
    assert read.run_folder == str(run.folder.resolve()) and read.onnx_sha256 == file_sha256(path)
    assert read.scaling == PolicyScaling(2.0) and read.opset >= 17
    assert read.task["steps"] == 10 and read.task["materials"] == ["salt"]
    # the load the policy was trained on: the (default) fill and the explicit mg override of this run
    assert read.task["fill"] == [0.8, 1.0] and read.task["load_mg"] == [6.0, 8.0]
    copy = path.parent / "copy.json"
    read.write(copy)
    assert PolicySidecar.read(copy) == read
    with pytest.raises(ValueError, match="target_scale_mg"):
        PolicyScaling(0.0)
    with pytest.raises(ValueError, match="observation_high"):
        PolicyScaling(2.0, observation_low=(0, 0, 2), observation_high=(10, 10, 1))
    with pytest.raises(ValueError, match="format"):
        PolicySidecar.from_dict(sidecar.to_dict() | {"format": "other/9"})
    with pytest.raises(ValueError, match="unknown field"):
        PolicyScaling.from_dict({"target_scale_mg": 2.0, "gain": 1})


def test_missing_or_garbled_policy_files_raise_clear_errors(exported, tmp_path):
    _, path, _ = exported
    with pytest.raises(PolicyFileError, match="does not exist"):
        OnnxPolicy(tmp_path / "none.onnx")
    lonely = tmp_path / "lonely.onnx"
    lonely.write_bytes(path.read_bytes())
    with pytest.raises(PolicyFileError, match=r"sidecar .*lonely\.onnx\.json is missing"):
        OnnxPolicy(lonely)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    garbled = tmp_path / "garbled.onnx"
    garbled.write_bytes(bytes(data))
    card = PolicySidecar.read(sidecar_path(path))
    card.write(sidecar_path(garbled))
    with pytest.raises(PolicyFileError, match="does not match its sidecar"):
        OnnxPolicy(garbled)
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"this is not an onnx model")
    replace(card, onnx_sha256=file_sha256(junk)).write(sidecar_path(junk))
    with pytest.raises(PolicyFileError, match="not a valid ONNX model"):
        OnnxPolicy(junk)
    sidecar_path(lonely).write_text("{not json")
    with pytest.raises(PolicyFileError, match="not readable JSON"):
        OnnxPolicy(lonely)


def test_export_refuses_a_folder_without_a_checkpoint(tmp_path):
    with pytest.raises(ValueError, match="no training checkpoint"):
        export_policy(tmp_path, tmp_path / "p.onnx")
    with pytest.raises(ValueError, match=r"out: .*\.onnx"):
        export_policy(tmp_path, tmp_path / "p.bin")
    with pytest.raises(ValueError, match="opset"):
        export_policy(tmp_path, tmp_path / "p.onnx", opset=11)


@pytest.mark.parametrize("settings", [
    LearnerSettings(algorithm="tqc", n_quantiles=5, **TINY_FIELDS),
    LearnerSettings(algorithm="crossq", **TINY_FIELDS),
    LearnerSettings(critic_dropout=0.01, critic_layer_norm=True, **TINY_FIELDS),
], ids=["tqc", "crossq", "droq"])
def test_every_learner_exports_the_actions_it_takes(tmp_path, monkeypatch, settings):
    monkeypatch.setenv("POWDER_CODESIGN_CACHE", str(tmp_path / "cache"))
    run = TrainingRun(tmp_path / "runs", "standard", seed=3, env_kwargs=SMALL, settings=settings)
    run.train(2, progress=False)
    sidecar = export_policy(run.folder, tmp_path / "policy.onnx")  # checks itself against PyTorch first
    obs = np.random.default_rng(8).uniform([0, 0, 0], [10, 10, 1], size=(200, 3)).astype(np.float32)
    assert np.allclose(OnnxPolicy(tmp_path / "policy.onnx").predict(obs),
                       run.load_model().predict(obs, deterministic=True)[0], atol=1e-5, rtol=0)
    assert sidecar.check["max_abs_diff"] < 1e-5
