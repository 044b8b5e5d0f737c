"""The robot interface's safety limits, and the simulated robot (digital twin) with the simulated balance."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import replace

import pytest

from powder_codesign.deploy import (
    Robot,
    RobotDisconnected,
    RobotError,
    RobotLimitError,
    RobotLimits,
    SartoriusBalance,
    SartoriusConfig,
    SimulatedRobot,
    SimulatedSartorius,
)
from powder_codesign.env.task import TaskConfig
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim import PowderSim, fidelity_config
from powder_codesign.sim.loading import brim_full_particles
from powder_codesign.sim.motion import MotionConfig
from powder_codesign.sim.rollout import default_particles
from tests.sim.accounting import assert_masses_match_counts
from tests.sim.conftest import FREE, loaded_sim

pytestmark = pytest.mark.timeout(60)

N = 400  # particles: 20 mg, enough to dispense a few mg within a few commands


@pytest.fixture(autouse=True, scope="module")
def _bed_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Settled beds go to a per-session folder, not to the user's cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv("POWDER_CODESIGN_CACHE", str(tmp_path_factory.mktemp("robot-cache")))
    yield
    mp.undo()


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class RecordingRobot(Robot):
    """A robot that only records the commands that reach the implementation."""

    def __init__(self, limits: RobotLimits | None = None, pitch_deg: float = 0.0, **kwargs: object) -> None:
        super().__init__(limits, **kwargs)  # type: ignore[arg-type]
        self._pitch = pitch_deg
        self.calls: list[tuple[str, float]] = []
        self.closed_count = 0

    @property
    def pitch_deg(self) -> float:
        return self._pitch

    def _incline(self, delta_deg: float) -> None:
        self.calls.append(("incline", delta_deg))
        self._pitch += delta_deg

    def _shake(self, distance_mm: float) -> None:
        self.calls.append(("shake", distance_mm))

    def _home(self, pitch_deg: float) -> None:
        self.calls.append(("home", pitch_deg))
        self._pitch = pitch_deg

    def _close(self) -> None:
        self.closed_count += 1


# ---------------------------------------------------------------------------------------------- limits


def test_default_limits_are_the_tasks() -> None:
    limits = RobotLimits()
    assert (limits.min_pitch_deg, limits.max_pitch_deg) == (0.0, 45.0)
    task = TaskConfig()  # the action scale
    assert limits.max_incline_deg == task.max_incline_deg and limits.max_shake_mm == task.max_shake_mm
    assert limits.min_shake_mm == 0.0 and limits.max_shake_mm == 3.0
    # and the task's largest action is one the arm can execute
    assert MotionConfig().max_incline_deg() >= limits.max_incline_deg
    assert MotionConfig().max_shake_mm() >= limits.max_shake_mm
    assert limits.min_interval_s == 0.0 and limits.max_rate_hz == math.inf
    assert RobotLimits(min_interval_s=0.25).max_rate_hz == 4.0


@pytest.mark.parametrize(
    ("settings", "field"),
    [
        ({"min_pitch_deg": 10.0, "max_pitch_deg": 5.0}, "max_pitch_deg"),
        ({"max_pitch_deg": 120.0}, "max_pitch_deg"),
        ({"min_pitch_deg": math.nan}, "min_pitch_deg"),
        ({"max_incline_deg": 0.0}, "max_incline_deg"),
        ({"max_incline_deg": -1.0}, "max_incline_deg"),
        ({"min_shake_mm": -0.5}, "min_shake_mm"),
        ({"min_shake_mm": 2.0, "max_shake_mm": 1.0}, "max_shake_mm"),
        ({"min_interval_s": -0.1}, "min_interval_s"),
        ({"min_interval_s": True}, "min_interval_s"),
        ({"home_pitch_deg": 50.0}, "home_pitch_deg"),
        ({"max_shake_mm": "3"}, "max_shake_mm"),
    ],
)
def test_invalid_limits_name_the_field(settings: dict[str, object], field: str) -> None:
    with pytest.raises(ValueError, match=rf"^{field}: "):
        RobotLimits(**settings)  # type: ignore[arg-type]


def test_limits_from_a_config_section() -> None:
    assert RobotLimits.from_dict({"max_incline_deg": 2}) == RobotLimits(max_incline_deg=2.0)
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['max_speed'\]"):
        RobotLimits.from_dict({"max_speed": 1.0})
    with pytest.raises(ValueError, match="expected a mapping"):
        RobotLimits.from_dict([("max_incline_deg", 2)])  # type: ignore[arg-type]


def test_commands_within_the_limits_reach_the_implementation() -> None:
    robot = RecordingRobot(pitch_deg=42.0)
    robot.incline(3.0)  # exactly to 45°
    robot.incline(-3)  # an int is a number of degrees too
    robot.shake(0.0)
    robot.shake(3.0)
    assert robot.calls == [("incline", 3.0), ("incline", -3.0), ("shake", 0.0), ("shake", 3.0)]
    assert robot.pitch_deg == 42.0


def test_pitch_beyond_45_degrees_is_refused_not_clamped() -> None:
    robot = RecordingRobot(pitch_deg=44.0)
    with pytest.raises(RobotLimitError) as caught:
        robot.incline(2.0)
    message = str(caught.value)
    assert message.startswith("incline: +2° from pitch 44° would reach 46°")
    assert "pitch range [0°, 45°]" in message
    assert (caught.value.command, caught.value.value, caught.value.allowed) == ("incline", 2.0, (-44.0, 1.0))
    assert robot.calls == [] and robot.pitch_deg == 44.0


def test_pitch_below_0_degrees_is_refused() -> None:
    robot = RecordingRobot(pitch_deg=1.0)
    with pytest.raises(RobotLimitError, match=r"incline: -2° from pitch 1° would reach -1°, outside .*\[0°, 45°\]"):
        robot.incline(-2.0)
    assert robot.calls == []


LARGEST = RobotLimits().max_incline_deg


@pytest.mark.parametrize("delta", [LARGEST + 0.5, -(LARGEST + 0.01), 10.0])
def test_an_incline_step_larger_than_allowed_is_refused(delta: float) -> None:
    robot = RecordingRobot(pitch_deg=20.0)
    allowed = rf"\[-{LARGEST:g}°, {LARGEST:g}°\]"
    with pytest.raises(RobotLimitError, match=rf"incline: a step of {delta:g}° is larger than allowed.*{allowed}"):
        robot.incline(delta)
    assert robot.calls == []


@pytest.mark.parametrize("distance", [-0.5, 3.5])
def test_a_negative_or_too_large_shake_is_refused(distance: float) -> None:
    robot = RecordingRobot(pitch_deg=20.0)
    with pytest.raises(RobotLimitError, match=rf"shake: {distance:g} mm is outside the allowed range \[0, 3\] mm"):
        robot.shake(distance)
    assert robot.calls == []


@pytest.mark.parametrize("value", [math.nan, math.inf, True, "1", None])
def test_values_that_are_not_numbers_are_refused(value: object) -> None:
    robot = RecordingRobot(pitch_deg=20.0)
    with pytest.raises(RobotLimitError, match=r"incline: .* is not a finite number of degrees"):
        robot.incline(value)  # type: ignore[arg-type]
    with pytest.raises(RobotLimitError, match=r"shake: .* is not a finite number of mm"):
        robot.shake(value)  # type: ignore[arg-type]
    assert robot.calls == []


def test_commands_too_fast_are_refused() -> None:
    clock = FakeClock()
    robot = RecordingRobot(RobotLimits(min_interval_s=0.5), clock=clock)
    robot.incline(1.0)
    clock.now += 0.2
    with pytest.raises(RobotLimitError, match=r"shake: sent 0\.2 s after .* at least 0\.5 s apart \(at most 2 per"):
        robot.shake(1.0)
    with pytest.raises(RobotLimitError, match="incline: sent") as caught:
        robot.incline(1.0)
    assert caught.value.allowed == (0.5, math.inf)
    clock.now += 0.3
    robot.shake(1.0)
    assert robot.calls == [("incline", 1.0), ("shake", 1.0)]
    with pytest.raises(RobotLimitError, match="home: sent 0 s after"):
        robot.home()


def test_limit_errors_are_robot_errors() -> None:
    assert issubclass(RobotLimitError, RobotError) and issubclass(RobotDisconnected, RobotError)


def test_home_goes_to_the_home_pitch() -> None:
    robot = RecordingRobot(RobotLimits(home_pitch_deg=5.0), pitch_deg=30.0)
    robot.home()
    assert robot.calls == [("home", 5.0)] and robot.pitch_deg == 5.0


def test_close_and_context_manager() -> None:
    with RecordingRobot() as robot:
        robot.incline(1.0)
    assert robot.closed and robot.closed_count == 1
    robot.close()
    assert robot.closed_count == 1
    for command in (lambda: robot.incline(1.0), lambda: robot.shake(1.0), robot.home):
        with pytest.raises(RobotDisconnected, match="closed"):
            command()
    assert robot.calls == [("incline", 1.0)]


def test_limits_must_be_robot_limits() -> None:
    with pytest.raises(ValueError, match="limits: "):
        RecordingRobot({"max_incline_deg": 2})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="motion: "):
        RecordingRobot(motion={"incline_time": 0.15})  # type: ignore[arg-type]


def test_commands_beyond_the_arms_trajectory_limits_are_refused() -> None:
    # SPEC §2.2: the robot executes each primitive as the simulator's trajectory, within the arm's limits
    wide = RobotLimits(max_incline_deg=20.0, max_shake_mm=5.0)
    robot = RecordingRobot(wide, pitch_deg=20.0)
    assert robot.motion == MotionConfig()
    largest_incline, largest_shake = robot.motion.max_incline_deg(), robot.motion.max_shake_mm()
    assert largest_incline + 0.5 < wide.max_incline_deg and largest_shake + 0.5 < wide.max_shake_mm
    beyond = (("incline", largest_incline + 0.5), ("incline", -(largest_incline + 0.5)), ("shake", largest_shake + 0.5))
    for command, value in beyond:
        with pytest.raises(RobotLimitError, match=rf"^{command}: .*exceeds the arm's limit") as caught:
            getattr(robot, command)(value)
        assert caught.value.value == value
        assert caught.value.allowed == ((-largest_incline, largest_incline) if command == "incline"
                                        else (0.0, largest_shake))
    assert robot.calls == []
    robot.incline(largest_incline)
    robot.shake(largest_shake)
    # a slower incline may turn further: the limit is the trajectory's, not a fixed angle
    slower = MotionConfig(incline_time=2 * robot.motion.incline_time)
    slow = RecordingRobot(wide, pitch_deg=20.0, motion=slower)
    slow.incline(largest_incline + 0.5)
    assert robot.calls == [("incline", largest_incline), ("shake", largest_shake)]
    assert slow.calls == [("incline", largest_incline + 0.5)]


# ---------------------------------------------------------------------------------------------- digital twin


@pytest.fixture
def robot() -> Iterator[SimulatedRobot]:
    with SimulatedRobot(loaded_sim(n=N, params=FREE)) as twin:
        yield twin


def test_simulated_pitch_follows_the_commands(robot: SimulatedRobot) -> None:
    assert isinstance(robot, Robot) and robot.pitch_deg == 0.0
    for expected in (3.0, 6.0, 8.5):
        robot.incline(min(3.0, expected - robot.pitch_deg))
        assert robot.pitch_deg == pytest.approx(expected, abs=1e-9)
        assert robot.last_result is not None and robot.last_result.pitch_deg == pytest.approx(expected)
    robot.shake(2.0)
    assert robot.pitch_deg == pytest.approx(8.5)
    robot.incline(-3.0)
    assert robot.pitch_deg == pytest.approx(5.5)
    with pytest.raises(RobotLimitError, match="larger than allowed"):
        robot.incline(LARGEST + 1.0)
    robot.home()
    assert robot.pitch_deg == pytest.approx(0.0, abs=1e-9)


def test_simulated_robot_enforces_the_limits_before_the_simulator_clips() -> None:
    twin = SimulatedRobot(loaded_sim(n=N), RobotLimits(max_pitch_deg=5.0))
    twin.incline(3.0)
    time_before = twin.time_s
    with pytest.raises(RobotLimitError, match=r"would reach 6°, outside the allowed pitch range \[0°, 5°\]"):
        twin.incline(3.0)
    with pytest.raises(RobotLimitError, match="shake: 4 mm"):
        twin.shake(4.0)
    assert twin.pitch_deg == pytest.approx(3.0) and twin.time_s == time_before  # nothing ran


def test_inclining_dispenses_powder(robot: SimulatedRobot) -> None:
    total = robot.in_tool_mg
    assert total == pytest.approx(N * 0.05) and robot.dispensed_mg == 0.0
    while robot.dispensed_mg == 0.0 and robot.pitch_deg < 45.0 - 1e-6:
        robot.incline(3.0)
    assert robot.dispensed_mg > 0
    # what left the tool landed in the vial or missed it (counted in low fidelity too, SPEC §2.2): the
    # robot's masses are the particles counted from the state arrays, each departure's fall recomputed
    counts = assert_masses_match_counts(robot.sim, robot.in_tool_mg, robot.dispensed_mg, robot.spilled_mg)
    assert counts.in_vial > 0 and counts.in_tool + counts.in_vial + counts.spilled == N


def test_shaking_dispenses_powder(robot: SimulatedRobot) -> None:
    for _ in range(5):
        robot.incline(3.0)  # 15°: the free-flowing powder rests at this pitch...
    assert robot.dispensed_mg == 0.0
    history = []
    for _ in range(3):
        robot.shake(3.0)  # ...until it is shaken
        history.append(robot.dispensed_mg)
    assert history[0] > 0 and history == sorted(history)
    assert robot.pitch_deg == pytest.approx(15.0)


def test_incline_then_shake_is_the_environment_step_when_the_incline_does_not_settle() -> None:
    twin = SimulatedRobot(loaded_sim(n=N), settle_after_incline=False)
    reference = loaded_sim(n=N)
    for _ in range(5):
        twin.incline(3.0)
        twin.shake(2.5)
        expected = reference.step(3.0, 2.5)
        assert twin.last_result == replace(expected, substeps=twin.last_result.substeps)  # type: ignore[union-attr]
        assert twin.dispensed_mg == pytest.approx(expected.dispensed_mg)
    assert twin.time_s == reference.time and expected.dispensed_mg > 0


def test_from_design_builds_a_loaded_twin() -> None:
    limits = RobotLimits(max_incline_deg=8.0)  # the task allows 8° steps, but the arm cannot make one in 0.15 s
    twin = SimulatedRobot.from_design("standard", FREE, fidelity="high", n_particles=N, seed=0, limits=limits)
    assert twin.sim.config == fidelity_config("high") and twin.in_tool_mg == pytest.approx(N * 0.05)
    assert twin.motion is twin.sim.motion  # the twin and the simulator execute the same trajectories
    with pytest.raises(RobotLimitError, match="angular acceleration"):
        twin.incline(8.0)
    assert twin.pitch_deg == 0.0 and twin.time_s == 0.0  # refused before anything moved
    for _ in range(8):  # to 24° in feasible steps
        twin.incline(3.0)
        twin.shake(3.0)
    # high fidelity: what left the tool landed in the vial or was spilled, and the balance has settled
    assert twin.dispensed_mg > 0
    counts = assert_masses_match_counts(twin.sim, twin.in_tool_mg, twin.dispensed_mg, twin.spilled_mg)
    assert counts.in_tool + counts.in_vial + counts.spilled == N
    assert twin.last_result is not None
    assert twin.last_result.reading_mg == pytest.approx(twin.dispensed_mg, abs=0.3)


def test_from_design_loads_the_tasks_middle_load_by_default() -> None:
    twin = SimulatedRobot.from_design("standard", FREE)
    expected = default_particles(ToolDesign(), fidelity_config("low"))
    assert expected == round(0.9 * brim_full_particles(ToolDesign(), fidelity_config("low")))  # a 90 % fill
    assert twin.sim.n_initial == expected and twin.in_tool_mg == pytest.approx(expected * 0.05)


def test_home_stays_within_the_arms_limits_when_the_task_allows_larger_steps() -> None:
    arm = MotionConfig().max_incline_deg()
    twin = SimulatedRobot(loaded_sim(n=200), RobotLimits(max_incline_deg=min(45.0, 3 * arm)),
                          settle_after_incline=False)
    while twin.pitch_deg < 2.5 * arm:  # homing from here in steps of the task's limit is beyond the arm's
        twin.incline(3.0)
    twin.home()
    assert twin.pitch_deg == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: SimulatedRobot(loaded_sim(n=N), RobotLimits(max_pitch_deg=60.0)), r"limits: pitch range"),
        (lambda: SimulatedRobot(PowderSim(loaded_sim(n=N).design, fidelity_config("low"))), "sim: .* no powder"),
        (lambda: SimulatedRobot("sim"), "sim: 'sim' must be a PowderSim"),  # type: ignore[arg-type]
        (lambda: SimulatedRobot.from_design(n_particles=0), "n_particles: 0"),
        (lambda: SimulatedRobot.from_design(fidelity="medium"), "fidelity: 'medium'"),
    ],
)
def test_simulated_robot_rejects_bad_settings(make: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make()  # type: ignore[operator]


def test_mass_source_is_the_vial_plus_the_dispensed_mass(robot: SimulatedRobot) -> None:
    source = robot.mass_source(vial_mg=12_000.0)
    assert source() == 12_000.0
    with pytest.raises(ValueError, match="vial_mg: "):
        robot.mass_source(math.nan)


# ---------------------------------------------------------------------------------------------- with the balance


def test_simulated_balance_reads_the_dose_through_the_sbi_driver(robot: SimulatedRobot) -> None:
    # an empty 12 g vial on a semi-micro balance (0.01 mg display), read through pyserial on a pty
    with (
        SimulatedSartorius(robot.mass_source(vial_mg=12_000.0), decimals=5) as pan,
        SartoriusBalance(SartoriusConfig(port=pan.port, timeout=5.0)) as balance,
    ):
        balance.tare()
        assert balance.read().mass_mg == 0.0
        for _ in range(5):
            robot.incline(3.0)
        while robot.dispensed_mg < 2.0 and robot.pitch_deg < 45.0 - 1e-6:
            robot.shake(3.0)
            robot.incline(min(3.0, 45.0 - robot.pitch_deg))
        reading = balance.read()
        assert reading.stable and reading.unit == "g"
        assert robot.dispensed_mg >= 2.0
        assert reading.mass_mg == pytest.approx(robot.dispensed_mg, abs=0.006)
        assert pan.errors == []
        print(f"dispensed {robot.dispensed_mg:.2f} mg at {robot.pitch_deg:.1f}°, balance read {reading.raw!r}")
