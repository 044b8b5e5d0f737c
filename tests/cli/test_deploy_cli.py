"""``powder-codesign export-policy`` and ``deploy`` through the real entry point."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

import powder_codesign  # noqa: F401
from powder_codesign.cli.common import run_cli
from powder_codesign.cli.main import cli
from powder_codesign.deploy import read_log
from powder_codesign.train import LearnerSettings, TrainingRun

pytestmark = pytest.mark.timeout(180)


def run(*args: str, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powder_codesign.cli.main", *args], capture_output=True,
                          text=True, timeout=120, env=env)


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory):
    """A run trained for one episode with a tiny network, and the environment that points at its cache."""
    root = tmp_path_factory.mktemp("deploy-cli")
    env = dict(os.environ, POWDER_CODESIGN_CACHE=str(root / "cache"))
    mp = pytest.MonkeyPatch()
    mp.setenv("POWDER_CODESIGN_CACHE", env["POWDER_CODESIGN_CACHE"])
    run_ = TrainingRun(root / "runs", "standard", seed=0, env_kwargs={"load_mg": (6.0, 8.0), "target_mg": 2.0,
                                                                      "materials": ["salt"]},
                       settings=LearnerSettings(net_arch=(16, 16), batch_size=16, learning_starts_episodes=1))
    run_.train(1, progress=False)
    yield run_, root, env
    mp.undo()


def test_export_policy_then_deploy_on_the_twin(trained, capsys):
    run_, root, env = trained
    onnx = root / "policy.onnx"
    proc = run("export-policy", "--run", str(run_.folder), "--out", str(onnx), "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    exported = json.loads(proc.stdout)
    assert exported["design"] == run_.design.key and exported["episodes"] == 1
    assert exported["max_abs_diff"] < 1e-5 and exported["scaling"]["target_scale_mg"] == 2.0
    assert onnx.exists() and (root / "policy.onnx.json").exists()

    log = root / "dose.jsonl"
    proc = run("deploy", "--policy", str(onnx), "--balance", "sim", "--robot", "sim", "--target-mg", "2",
               "--friction", "0.05", "--steps", "4", "--log", str(log), "--json", env=env)
    assert proc.returncode == 0, proc.stderr
    dose = json.loads(proc.stdout)
    assert dose["target_mg"] == 2.0 and dose["design"] == run_.design.key and dose["log"] == str(log)
    assert dose["error_mg"] == pytest.approx(abs(2.0 - dose["final_mg"]))
    assert dose["final_mg"] == pytest.approx(dose["twin"]["dispensed_mg"], abs=0.011)
    assert [s["step"] for s in dose["steps"]] == [1, 2, 3, 4] and read_log(log) == dose["steps"]
    assert "step  4" in proc.stderr  # the per-step log goes to stderr with --json

    capsys.readouterr()
    assert run_cli(cli, ["deploy", "--policy", str(onnx), "--target-mg", "2", "--material", "salt", "--steps", "2",
                         "--log", str(root / "dose.csv")]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("step  1") and lines[-1].startswith("final ") and "error" in lines[-1]
    assert len(read_log(root / "dose.csv")) == 2


def test_bad_arguments_exit_2_with_one_line(trained, tmp_path, capsys):
    run_, root, env = trained
    proc = run("deploy", "--policy", str(tmp_path / "x.onnx"), "--robot", "ur5", env=env)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "--robot" in proc.stderr and "only 'sim'" in proc.stderr
    proc = run("export-policy", "--run", str(tmp_path), "--out", str(tmp_path / "p.onnx"), env=env)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1
    assert "no training checkpoint" in proc.stderr

    policy = str(root / "policy.onnx")
    if not (root / "policy.onnx").exists():  # the other test wrote it; export it here when run alone
        assert run("export-policy", "--run", str(run_.folder), "--out", policy, env=env).returncode == 0
    capsys.readouterr()
    for argv, message in [
        (["deploy", "--policy", policy, "--balance", "usb0"], "'sim' or 'serial:PORT'"),
        (["deploy", "--policy", policy, "--balance", "serial:"], "'sim' or 'serial:PORT'"),
        (["deploy", "--policy", policy, "--baud", "19200"], "serial balance"),
        (["deploy", "--policy", policy, "--balance", "serial:/dev/null-x", "--baud", "1234"], "baudrate: 1234"),
        (["deploy", "--policy", policy, "--balance", f"serial:{tmp_path}/no-such-port"], "cannot open"),
        (["deploy", "--policy", policy, "--material", "salt", "--friction", "0.1"], "at most one of"),
        (["deploy", "--policy", policy, "--material", "chalk"], "material: 'chalk'"),
        (["deploy", "--policy", policy, "--target-mg", "-1"], "--target-mg"),
        (["deploy", "--policy", str(tmp_path / "none.onnx")], "does not exist"),
        (["export-policy", "--run", str(run_.folder), "--out", str(tmp_path / "p.txt")], "must end in .onnx"),
    ]:
        assert run_cli(cli, argv) == 2, argv
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and message in err, (argv, err)
