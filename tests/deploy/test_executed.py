"""What an arm executed of a shake (`deploy.executed`): the estimator on known trajectories, the drivers' records
(pylibfranka and ur_rtde replaced by the recording fakes) and ``powder-codesign shake-test``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from powder_codesign.cli.common import run_cli
from powder_codesign.cli.main import cli
from powder_codesign.deploy.executed import executed_shake
from powder_codesign.deploy.franka import FrankaRobot
from powder_codesign.deploy.ur import URRobot
from powder_codesign.sim import kernels as K
from powder_codesign.sim import motion as M
from powder_codesign.sim.motion import MotionConfig
from tests.deploy.fake_arms import URState

X = np.array([1.0, 0.0, 0.0])
PEAK_A = 2 * np.pi * 0.003 / 0.05**2  # the twin's 3 mm shake: 7.54 m/s²
PEAK_V = 2 * 0.003 / 0.05


def cycloid(period: float, time: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """The twin's 3 mm shake along x sampled at *period*, from its start (0 s) on."""
    sched = M.shake(0.0, 3.0, time, time, period)
    times = np.concatenate([[0.0], (np.arange(len(sched)) + 1) * period])
    x = np.concatenate([[0.0], sched[:, K.SHIFT] / 1000.0])
    return times, np.c_[x, np.zeros_like(x), np.zeros_like(x)]


def lagged(times: np.ndarray, positions: np.ndarray, tau: float, period: float, extra: int = 80):
    """*positions* through a first-order lag of time constant *tau*, held *extra* periods past the end."""
    times = np.concatenate([times, times[-1] + period * np.arange(1, extra + 1)])
    target = np.concatenate([positions, np.repeat(positions[-1:], extra, axis=0)])
    out = np.zeros_like(target)
    blend = period / (tau + period)
    for k in range(1, len(target)):
        out[k] = out[k - 1] + blend * (target[k] - out[k - 1])
    return times, out


@pytest.mark.parametrize("period", [0.001, 0.002, 0.008])
def test_an_arm_that_tracks_perfectly_executes_what_was_commanded(period):
    times, positions = cycloid(period)
    shake = executed_shake(times, positions, times, positions, X, period, PEAK_V, PEAK_A)
    assert shake.peak_acceleration_m_s2 == pytest.approx(PEAK_A, rel=1e-9)
    assert shake.gamma == pytest.approx(0.769, abs=1e-3) and shake.tracking_ratio == pytest.approx(1.0)
    assert shake.distance_mm == pytest.approx(3.0) and shake.twin_shake_time_s() == pytest.approx(0.05)


def test_the_filter_rejects_encoder_noise():
    times, positions = cycloid(0.001)
    noisy = positions + np.random.default_rng(0).normal(0.0, 1e-6, positions.shape)  # 1 µm
    shake = executed_shake(times, noisy, times, positions, X, 0.001, PEAK_V, PEAK_A)
    assert shake.peak_acceleration_m_s2 == pytest.approx(PEAK_A, rel=0.03)


def test_a_lagging_arm_executes_a_weaker_shake_the_more_it_lags():
    times, positions = cycloid(0.001)
    ratios = []
    for tau in (0.002, 0.01, 0.03):
        t, p = lagged(times, positions, tau, 0.001)
        shake = executed_shake(t, p, times, positions, X, 0.001, PEAK_V, PEAK_A)
        ratios.append(shake.tracking_ratio)
        assert shake.distance_mm < 3.0 and shake.twin_shake_time_s() > 0.05
    assert 1.0 > ratios[0] > ratios[1] > ratios[2] > 0.2
    # the twin's timing it asks for reproduces the measured peak: a = 2π d / T²
    t, p = lagged(times, positions, 0.01, 0.001)
    shake = executed_shake(t, p, times, positions, X, 0.001, PEAK_V, PEAK_A)
    twin = MotionConfig(retract_time=shake.twin_shake_time_s(), return_time=shake.twin_shake_time_s())
    assert twin.shake_peaks(3.0).acceleration_m_s2 == pytest.approx(shake.peak_acceleration_m_s2, rel=1e-6)


def test_bad_records_are_refused_naming_the_field():
    times, positions = cycloid(0.001)
    with pytest.raises(ValueError, match="positions_m: shape"):
        executed_shake(times, positions[:, :2], times, positions, X, 0.001, PEAK_V, PEAK_A)
    with pytest.raises(ValueError, match=r"times_s: .* increasing"):
        executed_shake(times[::-1], positions, times, positions, X, 0.001, PEAK_V, PEAK_A)
    with pytest.raises(ValueError, match="period_s"):
        executed_shake(times, positions, times, positions, X, 0.0, PEAK_V, PEAK_A)
    with pytest.raises(ValueError, match="lasts"):
        executed_shake(times[:3], positions[:3], times[:3], positions[:3], X, 0.001, PEAK_V, PEAK_A)


def test_the_franka_driver_reports_each_shakes_executed_peaks(franka, monkeypatch):
    robot = FrankaRobot("h")
    robot.incline(4.0)
    assert robot.last_report.executed is None  # an incline: no shake peaks
    robot.shake(3.0)
    shake = robot.last_report.executed
    assert shake.samples == 101 and shake.tracking_ratio == pytest.approx(1.0, abs=0.01)
    assert robot.last_report.to_dict()["executed"]["gamma"] == pytest.approx(0.769, abs=0.01)
    monkeypatch.setattr(franka, "lag_s", 0.01)  # a controller that smooths the stream
    slow = FrankaRobot("h", tracking_tolerance_mm=2.0)
    slow.shake(3.0)
    assert 0.3 < slow.last_report.executed.tracking_ratio < 0.9


def test_the_ur_driver_reports_each_shakes_executed_peaks(ur: URState):
    robot = URRobot("h", speed_factor=0.3)  # the twin's timing is beyond UR_LIMITS
    robot.shake(3.0)
    shake = robot.last_report.executed
    assert shake.tracking_ratio == pytest.approx(1.0, abs=0.01)
    assert shake.peak_acceleration_m_s2 == pytest.approx(0.3**2 * PEAK_A, rel=0.02)


def test_shake_test_prints_the_executed_gamma_and_the_twins_timing(franka, monkeypatch, capsys):
    monkeypatch.setattr(franka, "lag_s", 0.005)
    assert run_cli(cli, ["shake-test", "--robot", "franka:172.16.0.2", "--repeats", "2", "--json"]) == 0
    out = capsys.readouterr()
    report = json.loads(out.out)
    assert len(report["shakes"]) == 2 and report["commanded"]["commanded_distance_mm"] == pytest.approx(3.0)
    median = report["median"]
    assert 0.4 < median["gamma"] < 0.77 and median["twin_shake_time_s"] > 0.05
    assert "shake 2/2: commanded 3.00 mm" in out.err
    assert run_cli(cli, ["shake-test", "--robot", "franka:172.16.0.2", "--repeats", "1"]) == 0
    assert "The twin's cycloid reaches this Γ with a shake time of" in capsys.readouterr().out


def test_shake_test_refuses_the_twin_and_bad_options(franka, capsys):
    assert run_cli(cli, ["shake-test", "--robot", "sim"]) == 2
    assert "the twin executes its shake exactly" in capsys.readouterr().err
    assert run_cli(cli, ["shake-test", "--robot", "franka:h", "--distance-mm", "0"]) == 2
    capsys.readouterr()
    assert run_cli(cli, ["shake-test", "--robot", "franka:h", "--distance-mm", "9"]) == 2
    assert "shake: 9 mm is outside the allowed range [0, 3] mm" in capsys.readouterr().err
