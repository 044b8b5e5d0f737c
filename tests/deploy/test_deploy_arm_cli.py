"""``deploy --robot franka:HOST | ur:HOST`` and ``--dry-run`` through the CLI, with the libraries' robot objects
replaced by the recording fakes; the base install and ``--help`` without the drivers' libraries."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from powder_codesign.cli.common import run_cli
from powder_codesign.cli.main import cli
from powder_codesign.deploy import OnnxPolicy, SimulatedSartorius, export_policy, read_log
from powder_codesign.train import LearnerSettings, TrainingRun
from tests.deploy.fake_arms import LEVEL, URState, ur_calls

pytestmark = pytest.mark.timeout(180)

BLOCK_DRIVERS = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in {'pylibfranka', 'rtde_control', 'rtde_receive', 'franky'}:
            raise ImportError('blocked: ' + name)
sys.meta_path.insert(0, Block())
"""


@pytest.fixture(scope="module")
def policy(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    """A policy trained for one episode with a tiny network, exported to ONNX."""
    root = tmp_path_factory.mktemp("arm-cli")
    mp = pytest.MonkeyPatch()
    mp.setenv("POWDER_CODESIGN_CACHE", str(root / "cache"))
    run = TrainingRun(root / "runs", "standard", seed=0, env_kwargs={"load_mg": (6.0, 8.0), "target_mg": 2.0,
                                                                     "materials": ["salt"]},
                      settings=LearnerSettings(net_arch=(16, 16), batch_size=16, learning_starts_episodes=1))
    run.train(1, progress=False)
    export_policy(run.folder, root / "policy.onnx")
    yield root / "policy.onnx"
    mp.undo()


def test_help_and_the_drivers_modules_work_without_their_libraries():
    env = dict(os.environ)
    code = BLOCK_DRIVERS + """
from powder_codesign.cli.main import main
import powder_codesign.deploy, powder_codesign.deploy.franka, powder_codesign.deploy.ur, powder_codesign.deploy.arms
assert not {'pylibfranka', 'rtde_control', 'rtde_receive'} & set(sys.modules)
sys.argv = ['powder-codesign'] + sys.argv[1:]
main()
"""
    for args in (["--help"], ["deploy", "--help"]):
        proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120, env=env)
        assert proc.returncode == 0, proc.stderr
    assert "franka:HOST" in proc.stdout and "--dry-run" in proc.stdout and "--speed-factor" in proc.stdout
    proc = subprocess.run([sys.executable, "-c", BLOCK_DRIVERS + """
from powder_codesign.deploy.franka import FrankaRobot
FrankaRobot('10.0.0.2')
"""], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 1 and "pip install 'powder-codesign[franka]'" in proc.stderr


def test_a_franka_dry_run_prints_the_plans_and_commands_nothing(policy, franka, capsys):
    argv = ["deploy", "--policy", str(policy), "--robot", "franka:172.16.0.2", "--dry-run"]
    assert run_cli(cli, [*argv, "--json", "--tcp-mm", "0,0,103.4"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["robot"] == "franka" and report["host"] == "172.16.0.2" and report["dry_run"] is True
    assert report["state"]["position_mm"] == [500.0, 0.0, 300.0] and report["state"]["pitch_deg"] == 0.0
    up, down, shake = report["plans"]
    scaling = OnnxPolicy(policy).sidecar.scaling  # the largest commands the policy can send
    assert up["command"] == "incline" and up["value"] == scaling.max_incline_deg and up["samples"] == 200
    assert shake["value"] == scaling.max_shake_mm == 3.0
    assert up["peaks"]["angular_acceleration_rad_s2"] <= report["limits"]["max_angular_acceleration_rad_s2"]
    assert "outside the allowed pitch range" in down["refused"]  # level: the policy cannot tip back
    assert shake["samples"] == 100 and shake["waypoints"][-1]["shift_tool_mm"] == [0.0, 0.0, 0.0]
    assert min(w["shift_tool_mm"][2] for w in shake["waypoints"]) == pytest.approx(-3.0, abs=0.01)
    assert franka.instances[0].ee[12:15] == pytest.approx([0.0, 0.0, 0.1034])
    assert run_cli(cli, argv) == 0
    text = capsys.readouterr().out
    assert text.startswith("franka 172.16.0.2: dry run, nothing moves")
    assert f"incline -{scaling.max_incline_deg:g}: refused" in text
    assert all(arm.controls == [] and arm.written == [] for arm in franka.instances)


def test_a_ur_dry_run_at_a_reduced_speed(policy, ur: URState, capsys):
    argv = ["deploy", "--policy", str(policy), "--robot", "ur:192.168.1.5", "--dry-run", "--json"]
    assert run_cli(cli, argv) == 0
    plans = json.loads(capsys.readouterr().out)["plans"]
    assert "exceeds the arm's limit 1.2 m/s²" in plans[2]["refused"]  # the twin's timing is beyond UR_LIMITS
    assert run_cli(cli, [*argv, "--speed-factor", "0.3"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["state"]["speed_factor"] == 0.3 and report["plans"][2]["samples"] == 168
    assert not ur_calls(ur, "servoL") and not ur_calls(ur, "servoStop")


def test_a_dose_with_a_real_arm_on_a_serial_balance(policy, franka, tmp_path, capsys):
    with SimulatedSartorius(12_000.0) as pan:  # a balance on a pty; the fake arm dispenses nothing
        argv = ["deploy", "--policy", str(policy), "--robot", "franka:h", "--balance", f"serial:{pan.port}",
                "--target-mg", "2", "--steps", "2", "--stable-timeout", "0.5", "--log", str(tmp_path / "d.jsonl"),
                "--json"]
        assert run_cli(cli, argv) == 0
    dose = json.loads(capsys.readouterr().out)
    assert dose["robot"]["kind"] == "franka" and dose["robot"]["last_primitive"]["command"] == "shake"
    assert [s["step"] for s in dose["steps"]] == [1, 2] and len(read_log(tmp_path / "d.jsonl")) == 2
    arm = franka.instances[0]
    assert len(arm.controls) == 4  # each step streams its incline (also of 0°: the twin's timing) and its shake
    assert dose["robot"]["last_primitive"]["samples"] == 100 and arm.written[-1][1] is True


def test_bad_arm_arguments_exit_2_with_one_line(policy, franka, tmp_path, capsys):
    limits = tmp_path / "limits.yaml"
    limits.write_text("max_speed_m_s: 1.0\nmax_sped: 2\n")
    p = str(policy)
    for argv, message in [
        (["--robot", "franka:"], "only 'sim', 'franka:HOST'"),
        (["--robot", "kuka:h"], "only 'sim', 'franka:HOST'"),
        (["--robot", "ur:h"], "needs a real balance"),
        (["--speed-factor", "0.5", "--dry-run"], "--dry-run, --speed-factor: only for a real arm"),
        (["--robot", "franka:h", "--dry-run", "--speed-factor", "0"], "--speed-factor"),
        (["--robot", "franka:h", "--dry-run", "--tcp-mm", "1,2"], "three numbers X,Y,Z"),
        (["--robot", "franka:h", "--dry-run", "--arm-limits", str(limits)], "unknown field(s) ['max_sped']"),
    ]:
        assert run_cli(cli, ["deploy", "--policy", p, *argv]) == 2, argv
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and message in err, (argv, err)
    franka.start_pose = LEVEL @ [[0, 0, -1, 0], [0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1]]  # the tool points down
    assert run_cli(cli, ["deploy", "--policy", p, "--robot", "franka:h", "--dry-run"]) == 2
    assert "straight up or down" in capsys.readouterr().err
