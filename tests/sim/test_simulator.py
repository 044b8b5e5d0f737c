"""Physics and bookkeeping of the powder simulator (SPEC §2), on small loads."""

from __future__ import annotations

import numpy as np
import pytest

from powder_codesign import ToolDesign
from powder_codesign.sim import ParticleParams, PowderSim, fidelity_config, load_library, motion
from powder_codesign.sim.loading import lattice_fill, settled_bed
from tests.sim.conftest import FREE, STICKY, loaded_sim, overlap_stats, run_actions

TILT_AND_SHAKE = [(3.0, 2.0)] * 10


def test_settled_bed_is_dense_without_deep_overlaps():
    design = ToolDesign()
    config = fidelity_config("low")
    mid_range = ParticleParams(friction_static=0.3, friction_dynamic=0.25)
    bed = settled_bed(design, mid_range, 1000, config, use_cache=False)
    mean, worst = overlap_stats(bed, config.radius_mm)
    assert mean < 0.02 and worst < 0.10
    # at rest on the bowl's inner surface: no particle inside the wall
    assert design.sdf(bed, include_handle=False).min() > config.radius_mm * 0.8
    assert bed[:, 2].max() < 0  # a 50 mg load lies below the rim of the standard bowl


@pytest.mark.parametrize("name", [
    pytest.param("sand", marks=pytest.mark.xfail(strict=True, reason="known (issue 3): at the friction that gives "
                                                 "sand its 28° (μ ≈ 0.11) Jacobi wedges a few particles into "
                                                 "deep overlaps (set 0: 2.0 % mean, 19 % max)")),
    "salt", "sugar", "semolina"])
def test_settled_beds_of_the_calibrated_powders_are_dense_without_deep_overlaps(name):
    config = fidelity_config("low")
    params = load_library()[name].parameter_sets[0]
    mean, worst = overlap_stats(settled_bed(ToolDesign(), params, 1000, config, use_cache=False), config.radius_mm)
    assert mean < 0.02 and worst < 0.10


def test_mass_is_conserved_at_every_step_in_both_fidelities():
    for fidelity in ("low", "high"):
        sim = loaded_sim(n=500, fidelity=fidelity)
        total = 500 * sim.config.particle_mass_mg
        for result in run_actions(sim, [(6.0, 3.0)] * 6):
            assert result.in_tool_mg + result.dispensed_mg + result.spilled_mg == pytest.approx(total)
        assert result.dispensed_mg > 0


def test_same_seed_gives_the_same_result():
    a, b = loaded_sim(n=400, seed=3), loaded_sim(n=400, seed=3)
    ra, rb = run_actions(a, [(8.0, 2.5)] * 4), run_actions(b, [(8.0, 2.5)] * 4)
    assert ra == rb
    assert np.array_equal(a.pos, b.pos)


def test_tilting_further_dispenses_more():
    shallow = run_actions(loaded_sim(n=600), [(4.0, 2.0)] * 6)[-1].dispensed_mg
    steep = run_actions(loaded_sim(n=600), [(6.0, 2.0)] * 6)[-1].dispensed_mg
    assert steep > shallow


def test_free_flowing_powder_dispenses_more_than_a_sticky_one():
    free = run_actions(loaded_sim(params=FREE, n=600), [(5.0, 2.0)] * 7)[-1].dispensed_mg
    sticky = run_actions(loaded_sim(params=STICKY, n=600), [(5.0, 2.0)] * 7)[-1].dispensed_mg
    assert free > sticky


def test_full_spikes_hold_back_powder():
    open_bowl = ToolDesign(1.0, 1.0, (0,) * 14)
    walled = ToolDesign(1.0, 1.0, (1,) * 14)
    free = run_actions(loaded_sim(open_bowl, n=600), [(5.0, 2.0)] * 7)[-1].dispensed_mg
    held = run_actions(loaded_sim(walled, n=600), [(5.0, 2.0)] * 7)[-1].dispensed_mg
    assert free > held


def test_no_particle_passes_through_the_wall_or_a_spike_at_the_largest_shake():
    # A particle moves at most r per substep near the tool and the walls are 0.8 mm (4.4 r) thick, so
    # crossing one would put it inside the material at some substep: check every substep of the shakes.
    design = ToolDesign(1.0, 1.0, (1,) * 14)
    sim = loaded_sim(design, n=600)
    radius = sim.config.radius_mm
    sim.incline(9.0)
    for _ in range(3):
        schedule = motion.shake(sim.pitch, 3.0, sim.motion.retract_time, sim.motion.return_time, sim.config.dt)
        for k in range(len(schedule)):
            sim.run(schedule[k:k + 1])
            assert design.sdf(sim.positions(), include_handle=False).min() > 0.3 * radius
        sim.hold(0.1)


def test_high_fidelity_reading_follows_the_vial_within_balance_noise():
    sim = loaded_sim(n=600, fidelity="high")
    results = run_actions(sim, [(6.0, 3.0)] * 6)
    final = results[-1]
    assert final.dispensed_mg > 1.0
    assert abs(final.reading_mg - final.dispensed_mg) < 0.35  # 0.1 mg readability, σ = 0.05 mg noise
    assert final.reading_mg == pytest.approx(round(final.reading_mg, 1), abs=1e-9)


def test_loading_refuses_more_powder_than_fits():
    with pytest.raises(ValueError, match="n_particles"):
        lattice_fill(ToolDesign(0.7, 0.7), 100_000, 0.18, np.random.default_rng(0))


def test_overflowing_neighbour_lists_are_an_error_not_silent():
    design = ToolDesign()
    config = fidelity_config("low").replace(max_neighbours=2)
    sim = PowderSim(design, config)
    sim.load(lattice_fill(design, 300, config.radius_mm, np.random.default_rng(0)), FREE)
    with pytest.raises(RuntimeError, match="max_neighbours"):
        sim.hold(0.01)


def test_two_threads_give_the_same_result_as_one():
    design = ToolDesign()
    config = fidelity_config("low")
    bed = settled_bed(design, FREE, 400, config)
    runs = []
    for threads in (1, 2):
        sim = PowderSim(design, config, seed=0, threads=threads)
        sim.load(bed, FREE)
        runs.append((run_actions(sim, [(8.0, 3.0)] * 3), sim.pos.copy()))
    assert runs[0][0] == runs[1][0]
    assert np.array_equal(runs[0][1], runs[1][1])
