"""The solver's kernels: the half pair list, the same physics as the first simulator's straightforward
kernel, sleeping particles, and a step run in pieces equal to the step in one."""

from __future__ import annotations

import numpy as np
import pytest

from powder_codesign.sim import PowderSim, fidelity_config
from powder_codesign.sim import kernels as K
from powder_codesign.sim.pairs import make_pairs, rebuild_pairs
from tests.sim import reference_kernel as R
from tests.sim.conftest import FREE, STICKY, TILT_STEP_DEG, loaded_sim


def _brute_pairs(pos: np.ndarray, cutoff: float) -> set[tuple[int, int]]:
    d2 = ((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1)
    i, j = np.nonzero(np.triu(d2 < cutoff**2, k=1))
    return set(zip(i.tolist(), j.tolist()))


def test_the_half_list_holds_every_close_pair_once_in_the_row_of_the_lower_index():
    rng = np.random.default_rng(3)
    pos = rng.uniform(-1.5, 1.5, size=(400, 3))
    state = np.zeros(400, dtype=np.int8)
    state[::7] = K.DISPENSED  # particles out of the scene are never listed
    pairs = make_pairs(400, 32)
    found = rebuild_pairs(pos, state, 0.5, pairs)
    listed = {(i, int(j)) for i in range(400) for j in pairs.j[pairs.start[i]:pairs.start[i + 1]]}
    inside = np.flatnonzero(state == K.IN_SCENE)
    expected = {(int(inside[a]), int(inside[b])) for a, b in _brute_pairs(pos[inside], 0.5)}
    assert found == len(listed) == len(expected) > 100
    assert listed == expected


@pytest.mark.parametrize(("params", "squeeze"), [(FREE, 1.0), (STICKY, 1.0), (FREE, 0.97)],
                         ids=["free", "cohesive", "free-squeezed"])
def test_the_kernel_moves_particles_as_the_first_simulators_straightforward_kernel(params, squeeze):
    """Same physics, reorganised: each pair once, its correction added to both particles, the later passes
    of a substep over the near pairs only. Over an incline and a shake (80 substeps, contacts, friction,
    cohesion, the walls, rebuilds) the positions agree with the full-list kernel to round-off; a bed
    squeezed together, whose overlaps push particles apart fast, also selects its near pairs again within
    substeps."""
    sim = loaded_sim(params=params, n=400)
    if squeeze != 1.0:
        centre = sim.pos.mean(axis=0)
        sim.load(centre + squeeze * (sim.pos - centre), params)
    start_pos = sim.pos.copy()
    schedule = np.concatenate([sim.incline_schedule(TILT_STEP_DEG)[::10], sim.shake_schedule(2.0)[::5]])
    assert len(schedule) == 80
    sim.run(schedule)

    config, body = sim.config, sim.body
    pos, vel = start_pos.copy(), np.zeros_like(start_pos)
    state, removal = np.zeros(len(pos), dtype=np.int8), np.full((len(pos), 7), np.nan)
    nbr = np.zeros((len(pos), config.max_neighbours), dtype=np.int64)
    R.run_substeps(pos, vel, state, removal, np.ascontiguousarray(schedule),
                   R.settings_vector(config, body.a, body.b, body.c, body.tip_x), R.material_vector(params),
                   sim.grid.values, sim.grid.origin, sim.grid.spacing, nbr, np.zeros(len(pos), dtype=np.int64),
                   np.full((len(pos), 3), 1e9), False, 0, np.zeros((len(pos), config.max_neighbours, 3)))
    assert sim.particles.counters[K.REBUILDS] > 1
    assert (sim.particles.counters[K.RESELECTIONS] > 0) == (squeeze < 1.0)
    assert np.abs(pos - start_pos).max() > 0.01  # the powder moved
    np.testing.assert_array_equal(sim.state, state)
    np.testing.assert_allclose(sim.pos, pos, rtol=0, atol=1e-9)


def test_a_step_run_in_pieces_is_the_step_run_in_one():
    whole, cut = loaded_sim(n=300, fidelity="high"), loaded_sim(n=300, fidelity="high")
    shifts = []
    for incline, shake in [(TILT_STEP_DEG, 3.0)] * 4:
        a = whole.step(incline, shake)
        b = cut.step(incline, shake, pieces=7, on_piece=shifts.append)
        assert a == b
    np.testing.assert_array_equal(whole.pos, cut.pos)
    assert len(shifts) >= 4 * 3 and min(shifts) < -1.0  # cuts fell inside the shakes too


def test_the_step_checks_both_moves_before_anything_moves():
    sim = loaded_sim(n=200)
    before = sim.pos.copy()
    with pytest.raises(ValueError, match="shake"):
        sim.step(TILT_STEP_DEG, 50.0)
    assert sim.substep == 0
    np.testing.assert_array_equal(sim.pos, before)


def test_pieces_must_be_a_positive_integer():
    sim = PowderSim(loaded_sim(n=50).design, fidelity_config("low"))
    with pytest.raises(ValueError, match="pieces"):
        sim.step(1.0, 1.0, pieces=0)


def test_a_resting_bed_falls_asleep_and_a_shake_or_a_tilt_wakes_it():
    sim = PowderSim(loaded_sim(n=400).design, fidelity_config("low").replace(sleep_speed=1.0))
    sim.load(loaded_sim(n=400).pos, FREE)
    sim.hold(0.05)
    asleep = sim.particles.asleep
    assert asleep.mean() > 0.9
    assert np.all(sim.vel[asleep] == 0.0)
    resting = sim.pos.copy()
    sim.hold(0.02)  # the tool does not move: sleepers stay exactly where they are
    still = asleep & sim.particles.asleep
    np.testing.assert_array_equal(sim.pos[still], resting[still])
    # a shake translates the tool: nobody sleeps during it
    sim.run(sim.shake_schedule(1.0)[:20])
    assert not sim.particles.asleep.any()
    sim.hold(0.05)
    assert sim.particles.asleep.mean() > 0.9
    # pitching by more than the wake angle wakes every sleeper
    wake = np.radians(sim.config.wake_angle_deg)
    sim.run(np.tile([[1.5 * wake, 0, 0, 0, 0, 0]], (2, 1)))
    assert not sim.particles.asleep.any()


def test_sleeping_is_off_in_both_fidelities_and_never_starts_at_a_zero_sleep_speed():
    # sleeping raises the angle of repose by 2–5° (docs/sim.md): the library is calibrated without it
    assert fidelity_config("low").sleep_speed == fidelity_config("high").sleep_speed == 0.0
    sim = loaded_sim(n=200)
    sim.hold(0.05)
    assert not sim.particles.asleep.any()
