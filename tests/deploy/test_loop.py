"""The closed loop for one dose: the digital twin on the simulated balance, the log, and clean stops."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import asdict
from itertools import pairwise

import pytest

from powder_codesign.deploy import (
    Balance,
    BalanceTimeout,
    DoseAborted,
    PolicyScaling,
    PolicyStep,
    Reading,
    Robot,
    RobotLimitError,
    SartoriusBalance,
    SartoriusConfig,
    SimulatedRobot,
    SimulatedSartorius,
    dispense,
    read_log,
)
from powder_codesign.env.task import TaskConfig
from powder_codesign.sim import ParticleParams

pytestmark = pytest.mark.timeout(60)

#: Free-flowing powder, so that the twin dispenses within a few steps whatever the kernels' details.
FREE = ParticleParams(friction_static=0.0, friction_dynamic=0.0, wall_friction_static=0.0,
                      wall_friction_dynamic=0.0)


@pytest.fixture(autouse=True, scope="module")
def _bed_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    mp = pytest.MonkeyPatch()
    mp.setenv("POWDER_CODESIGN_CACHE", str(tmp_path_factory.mktemp("loop-cache")))
    yield
    mp.undo()

STEP = TaskConfig().max_incline_deg  # degrees of incline at action +1 (the policy scaling's default)


class TiltUntilDone:
    """A scripted policy with the exported policy's interface and scaling: tip down and shake hard until
    the reading reaches the target, then tip back without shaking."""

    def __init__(self, shake: float = 1.0) -> None:
        self.scaling = PolicyScaling(target_scale_mg=15.0)
        self.shake = shake

    def step(self, reading_mg: float, target_mg: float, pitch_deg: float) -> PolicyStep:
        obs = self.scaling.observation(reading_mg, target_mg, pitch_deg)
        action = (1.0, self.shake) if reading_mg < target_mg else (-1.0, -1.0)
        incline, shake = self.scaling.command(action)
        if self.shake > 1:  # a broken policy: asks for more than the robot allows
            shake = self.shake
        return PolicyStep(tuple(float(v) for v in obs), action, incline, shake)  # type: ignore[arg-type]


@pytest.fixture
def reply_timeout_s() -> float:
    """How long the driver waits for a reply: generous, so a loaded machine does not fail a test."""
    return 5.0


@pytest.fixture
def twin(reply_timeout_s: float) -> Iterator[tuple[SimulatedRobot, SimulatedSartorius, SartoriusBalance]]:
    """The twin (300 particles, 15 mg) on a simulated Sartorius that weighs what it dispensed."""
    with SimulatedRobot.from_design("standard", FREE, n_particles=300, settle_after_incline=False) as robot, \
            SimulatedSartorius(robot.mass_source(vial_mg=12_000.0), decimals=5) as pan, \
            SartoriusBalance(SartoriusConfig(port=pan.port, timeout=reply_timeout_s, confirm_s=5.0)) as balance:
        yield robot, pan, balance


def test_a_dose_with_the_twin_on_the_simulated_balance(twin, tmp_path):
    robot, pan, balance = twin
    seen: list[int] = []
    result = dispense(TiltUntilDone(), balance, robot, target_mg=4.0, steps=10, log=tmp_path / "dose.jsonl",
                      on_step=lambda r: seen.append(r.step))
    assert "T" in pan.commands  # tared first
    assert seen == list(range(1, len(result.steps) + 1)) and 1 <= len(result.steps) <= 10
    assert result.tolerance_mg == pytest.approx(0.05)  # 5 × the display's 0.01 mg
    # free-flowing powder tipped 5° a step (up to 45°) and shaken hard gives 4 mg of its 15 mg within the ten
    # steps, so the dose must end by its reading: it stopped at the first stable reading ≥ target − tolerance,
    # "done" within the tolerance, "overdosed" beyond it. Running out of steps would be a failure here.
    assert result.end_reason in ("done", "overdosed"), result.end_reason
    assert len(result.steps) < 10 and result.final_mg >= 4.0 - 0.05
    assert all(s.reading_mg < 4.0 - 0.05 for s in result.steps)  # no step was commanded after reaching it
    within = abs(result.final_mg - 4.0) <= result.tolerance_mg
    assert result.end_reason == ("done" if within else "overdosed"), (result.end_reason, result.final_mg)
    rows = read_log(tmp_path / "dose.jsonl")
    assert rows == [asdict(s) for s in result.steps] and result.log == str(tmp_path / "dose.jsonl")
    # the balance weighed the twin's dose: 0 after the tare, the dispensed mass at the end (0.01 mg display)
    assert rows[0]["reading_mg"] == 0.0 and rows[0]["pitch_deg"] == 0.0
    assert result.final_mg == pytest.approx(robot.dispensed_mg, abs=0.011) and result.final_stable
    assert result.error_mg == pytest.approx(abs(4.0 - result.final_mg))
    assert result.target_mg == 4.0 and result.duration_s > 0
    for before, after in pairwise(rows):
        assert after["pitch_deg"] == pytest.approx(before["pitch_deg"] + before["incline_deg"], abs=1e-6)
        assert after["reading_mg"] >= before["reading_mg"] - 0.011  # powder does not jump back into the tool
    for row in rows:
        assert row["stable"] and 0.0 <= row["pitch_deg"] <= 45.0 and 0.0 <= row["shake_mm"] <= 3.0
        wanted = STEP * row["action_incline"]  # kept within the pitch range [0°, 45°]
        assert row["incline_deg"] == pytest.approx(min(max(wanted, -row["pitch_deg"]), 45.0 - row["pitch_deg"]))
        assert row["clamped_deg"] == pytest.approx(wanted - row["incline_deg"])
    assert result.to_dict()["steps"] == rows


@pytest.mark.parametrize("reply_timeout_s", [0.3])  # silence is the point: do not wait long for it
def test_a_balance_that_goes_silent_stops_the_dose_and_keeps_the_log(twin, tmp_path):
    robot, pan, balance = twin
    log = tmp_path / "dose.csv"

    def after(record) -> None:
        if record.step == 3:
            pan.silent = True

    with pytest.raises(DoseAborted, match=r"step 4 of 10: balance: no reply") as info:
        dispense(TiltUntilDone(), balance, robot, target_mg=50.0, steps=10, log=log, on_step=after)
    stop = info.value
    assert isinstance(stop.cause, BalanceTimeout) and stop.failed_step == 4
    assert [s.step for s in stop.steps] == [1, 2, 3] and stop.log == str(log)
    assert read_log(log) == [asdict(s) for s in stop.steps]
    assert "keeps 3 step(s)" in str(stop) and stop.to_dict()["failed_step"] == 4


class ScriptedBalance(Balance):
    """A balance whose readings come from a list (the last one repeats)."""

    def __init__(self, readings: list[tuple[float, bool]]) -> None:
        self.readings = readings
        self.reads = 0
        self.tared = 0

    def read(self) -> Reading:
        mass, stable = self.readings[min(self.reads, len(self.readings) - 1)]
        self.reads += 1
        return Reading(mass, stable, "g" if stable else None, "")

    def tare(self) -> None:
        self.tared += 1

    def zero(self) -> None:
        pass

    def close(self) -> None:
        pass


class PointRobot(Robot):
    """A robot that only keeps its pitch."""

    def __init__(self) -> None:
        super().__init__()
        self._pitch = 0.0
        self.shakes: list[float] = []

    @property
    def pitch_deg(self) -> float:
        return self._pitch

    def _incline(self, delta_deg: float) -> None:
        self._pitch += delta_deg

    def _shake(self, distance_mm: float) -> None:
        self.shakes.append(distance_mm)

    def _home(self, pitch_deg: float) -> None:
        self._pitch = pitch_deg


class TipBack(TiltUntilDone):
    """A policy that always tips back without shaking."""

    def step(self, reading_mg: float, target_mg: float, pitch_deg: float) -> PolicyStep:
        obs = self.scaling.observation(reading_mg, target_mg, pitch_deg)
        incline, shake = self.scaling.command((-1.0, -1.0))
        return PolicyStep(tuple(float(v) for v in obs), (-1.0, -1.0), incline, shake)  # type: ignore[arg-type]


def test_readings_wait_for_stability_within_a_bound_and_pitch_stays_in_range():
    balance = ScriptedBalance([(0.0, False), (0.0, True), (1.0, False)])
    robot = PointRobot()
    result = dispense(TiltUntilDone(), balance, robot, target_mg=5.0, steps=3, stable_timeout_s=0.05, poll_s=0.01)
    assert balance.tared == 1
    assert [s.stable for s in result.steps] == [True, False, False] and not result.final_stable
    assert [s.pitch_deg for s in result.steps] == [0.0, STEP, 2 * STEP]
    # at pitch 0 a policy that tips back is kept level, as the environment keeps the pitch within [0°, 45°]
    back = dispense(TipBack(), ScriptedBalance([(1.0, True)]), PointRobot(), target_mg=5.0, steps=2)
    assert [(s.action_incline, s.incline_deg) for s in back.steps] == [(-1.0, 0.0), (-1.0, 0.0)]
    assert [s.clamped_deg for s in back.steps] == [-STEP, -STEP]  # and the log says what was cut off
    assert [s.clamped_deg for s in result.steps] == [0.0, 0.0, 0.0]
    assert back.error_mg == 4.0 and back.end_reason == "steps exhausted"
    with pytest.raises(ValueError, match="target_mg"):
        dispense(TiltUntilDone(), balance, robot, target_mg=0.0)
    with pytest.raises(ValueError, match="steps"):
        dispense(TiltUntilDone(), balance, robot, target_mg=1.0, steps=0)


def test_a_command_outside_the_robot_limits_stops_the_dose(tmp_path):
    robot = PointRobot()
    with pytest.raises(DoseAborted, match=r"step 1 of 10: robot: shake: 4 mm is outside") as info:
        dispense(TiltUntilDone(shake=4.0), ScriptedBalance([(0.0, True)]), robot, 5.0, log=tmp_path / "d.jsonl")
    assert isinstance(info.value.cause, RobotLimitError) and info.value.steps == ()
    assert read_log(tmp_path / "d.jsonl") == [] and robot.shakes == []


def test_the_dose_stops_once_the_stable_reading_is_within_the_tolerance():
    """Before: the loop went on tilting and shaking for all its steps (15 mg passed at step 8, 20.8 mg at the end)."""
    balance = ScriptedBalance([(0.0, True), (5.0, True), (10.0, True), (16.0, False), (14.97, True), (14.97, True)])
    robot = PointRobot()
    result = dispense(TiltUntilDone(), balance, robot, target_mg=15.0, steps=10, tolerance_mg=0.05, poll_s=0.0)
    assert result.end_reason == "done" and len(result.steps) == 3 and len(robot.shakes) == 3
    assert result.final_mg == 14.97 and result.to_dict()["end_reason"] == "done"
    # above the target beyond the tolerance: overdosed, no motion after it
    robot = PointRobot()
    over = dispense(TiltUntilDone(), ScriptedBalance([(0.0, True), (16.0, True)]), robot, 15.0, tolerance_mg=0.05)
    assert over.end_reason == "overdosed" and len(over.steps) == 1 and len(robot.shakes) == 1
    # the default tolerance: 5 × the readability (0.01 mg when the lines do not show it)
    short = dispense(TiltUntilDone(), ScriptedBalance([(0.0, True)]), PointRobot(), 15.0, steps=2)
    assert short.end_reason == "steps exhausted" and short.tolerance_mg == pytest.approx(0.05)
    assert len(short.steps) == 2
    with pytest.raises(ValueError, match="tolerance_mg"):
        dispense(TiltUntilDone(), ScriptedBalance([(0.0, True)]), PointRobot(), 15.0, tolerance_mg=float("nan"))


def test_an_implausible_reading_aborts_the_dose(tmp_path):
    """Before: a balance reading 60 mg from step 2 kept the robot tilting and shaking for 10 steps, exit 0."""
    robot = PointRobot()
    readings = [(0.0, True), (60.0, True)]
    with pytest.raises(DoseAborted, match=r"step 2 of 10: balance: reading jumped from 0 mg to 60 mg, more than the "
                                          r"tool's load of 50 mg") as info:
        dispense(TiltUntilDone(), ScriptedBalance(readings), robot, 15.0, max_jump_mg=50.0, log=tmp_path / "d.jsonl")
    assert info.value.to_dict()["end_reason"] == "aborted" and len(robot.shakes) == 1
    assert len(read_log(tmp_path / "d.jsonl")) == 1
    # without the load it is at least an overdose: it stops at once
    robot = PointRobot()
    assert dispense(TiltUntilDone(), ScriptedBalance(readings), robot, 15.0).end_reason == "overdosed"
    assert len(robot.shakes) == 1
    with pytest.raises(DoseAborted, match="negative beyond the tolerance"):
        dispense(TiltUntilDone(), ScriptedBalance([(0.0, True), (-1.0, True)]), PointRobot(), 15.0)
    with pytest.raises(DoseAborted, match="not a number"):
        dispense(TiltUntilDone(), ScriptedBalance([(float("nan"), True)]), PointRobot(), 15.0)
