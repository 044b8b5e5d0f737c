"""Physics and bookkeeping of the powder simulator (SPEC §2), on small loads."""

from __future__ import annotations

import numpy as np
import pytest

from powder_codesign import ToolDesign
from powder_codesign.env.task import TaskConfig
from powder_codesign.errors import InputError
from powder_codesign.sim import ParticleParams, PowderSim, fidelity_config, load_library
from powder_codesign.sim.loading import brim_full_particles, lattice_fill, overlap_stats, settled_bed
from powder_codesign.sim.motion import MotionLimitError
from tests.sim.accounting import assert_masses_match_counts
from tests.sim.conftest import FREE, STICKY, loaded_sim, run_actions, tilt_to

TILT_AND_SHAKE = [(3.0, 2.0)] * 10


def test_settled_bed_is_dense_without_deep_overlaps():
    design = ToolDesign()
    config = fidelity_config("low")
    mid_range = ParticleParams(friction_static=0.3, friction_dynamic=0.25)
    full = brim_full_particles(design, config)  # the task's largest load (a fill of 100 %)
    bed = settled_bed(design, mid_range, full, config, use_cache=False)
    mean, worst = overlap_stats(bed, config.radius_mm)
    assert mean < 0.02 and worst < 0.10
    # at rest on the bowl's inner surface: no particle inside the wall
    assert design.sdf(bed, include_handle=False).min() > config.radius_mm * 0.8
    # brim-full: nearly all of it below the rim, and the task's smallest load (80 %) held in the bowl, not
    # heaped above it (no centre more than a radius above the rim)
    assert np.mean(bed[:, 2] < 0) > 0.85
    smallest = settled_bed(design, mid_range, round(0.8 * full), config, use_cache=False)
    assert smallest[:, 2].max() < config.radius_mm


def test_the_standard_micro_spoon_holds_a_scoop_of_about_60_mg_scaled_by_capacity():
    config = fidelity_config("low")
    full = brim_full_particles(ToolDesign(), config)
    assert 45.0 < full * config.particle_mass_mg < 75.0  # SPEC §1: a micro-spoon a scoop fills with 60–70 mg
    big = ToolDesign(1.5, 1.5)
    assert brim_full_particles(big, config) == round(full * big.capacity() / ToolDesign().capacity())
    assert brim_full_particles(ToolDesign(), config) == full  # measured once, then cached


@pytest.mark.parametrize("fidelity", ["low", "high"])
@pytest.mark.parametrize("name", ["sand", "salt", "sugar", "semolina"])
def test_settled_beds_of_the_calibrated_powders_are_dense_without_deep_overlaps(name, fidelity):
    # SPEC §2.2: every calibrated set settles into a brim-full bed within its fidelity's check: high fidelity
    # a mean overlap < 2 % and max < 10 % of the diameter (the 0.5 ms substep fixed sand's deep overlaps at
    # 1 ms, issue 3), low fidelity < 3 % and < 20 %
    config = fidelity_config(fidelity)
    params = load_library(fidelity=fidelity)[name].parameter_sets[0]
    bed = settled_bed(ToolDesign(), params, brim_full_particles(ToolDesign(), config), config, use_cache=False)
    mean, worst = overlap_stats(bed, config.radius_mm)
    assert config.bed_passes(mean, worst), (mean, worst)


def test_mass_is_conserved_at_every_step_in_both_fidelities():
    # each particle's fate is counted from the state arrays (not from the reported spilled mass, which the
    # code computes as the rest): in the tool, or gone with a departure row whose recomputed fall lands
    # inside the vial's opening (dispensed) or outside it (spilled), and the three counts make the load
    for fidelity in ("low", "high"):
        sim = loaded_sim(n=500, fidelity=fidelity)
        for _ in range(7):
            result = sim.step(3.0, 3.0)
            counts = assert_masses_match_counts(sim, result.in_tool_mg, result.dispensed_mg, result.spilled_mg)
        assert counts.in_vial > 0 and counts.spilled > 0 and counts.in_tool > 0  # all three fates occur


def test_low_fidelity_counts_what_reaches_the_vial_and_reads_it_exactly():
    # SPEC §2.2: a particle that leaves the tool is dispensed only if its free flight enters the vial's
    # opening, in both fidelities; low fidelity has no balance, so its reading is the mass in the vial
    sim = loaded_sim(n=600)
    results = run_actions(sim, [(3.0, 3.0)] * 8)
    for result in results:
        assert result.reading_mg == result.dispensed_mg
    final = results[-1]
    assert final.dispensed_mg > 1.0 and final.spilled_mg > 0.0  # some powder misses the vial
    assert final.dispensed_mg == pytest.approx(sim.in_vial.sum() * sim.config.particle_mass_mg)


def test_a_move_beyond_the_arms_limits_is_refused_before_anything_moves():
    sim = loaded_sim(n=300)
    largest = sim.motion.max_incline_deg()
    start = largest + 1.0  # so that an incline back by more than the limit is not cut short at 0°
    tilt_to(sim, start)
    task = TaskConfig()  # the task's largest action is feasible
    assert largest >= task.max_incline_deg and sim.motion.max_shake_mm() >= task.max_shake_mm
    before = sim.pos.copy(), sim.substep
    for incline, shake in [(largest + 0.1, 0.0), (-(largest + 0.1), 0.0), (0.0, sim.motion.max_shake_mm() + 0.1)]:
        with pytest.raises(MotionLimitError, match="exceeds the arm's limit"):
            sim.step(incline, shake)
        assert sim.substep == before[1] and np.array_equal(sim.pos, before[0])
    with pytest.raises(ValueError, match="finite"):
        sim.step(float("nan"), 1.0)
    sim.step(largest, sim.motion.max_shake_mm())  # the limit itself is feasible
    assert np.degrees(sim.pitch) == pytest.approx(start + largest)


def test_same_seed_gives_the_same_result():
    a, b = loaded_sim(n=400, seed=3), loaded_sim(n=400, seed=3)
    tilt_to(a, 15.0), tilt_to(b, 15.0)
    ra, rb = run_actions(a, [(3.0, 2.5)] * 4), run_actions(b, [(3.0, 2.5)] * 4)
    assert ra == rb and ra[-1].dispensed_mg > 0
    assert np.array_equal(a.pos, b.pos)


def test_tilting_further_dispenses_more():
    shallow = run_actions(loaded_sim(n=600), [(2.0, 2.0)] * 7)[-1].dispensed_mg
    steep = run_actions(loaded_sim(n=600), [(3.0, 2.0)] * 7)[-1].dispensed_mg
    assert steep > shallow + 2.0


def test_free_flowing_powder_dispenses_more_than_a_sticky_one():
    free = run_actions(loaded_sim(params=FREE, n=600), [(3.0, 2.0)] * 7)[-1].dispensed_mg
    sticky = run_actions(loaded_sim(params=STICKY, n=600), [(3.0, 2.0)] * 7)[-1].dispensed_mg
    assert free > sticky + 2.0


def test_full_spikes_hold_back_powder():
    open_bowl = ToolDesign(1.0, 1.0, (0,) * 14)
    walled = ToolDesign(1.0, 1.0, (1,) * 14)
    free = run_actions(loaded_sim(open_bowl, n=600), [(3.0, 2.0)] * 7)[-1].dispensed_mg
    held = run_actions(loaded_sim(walled, n=600), [(3.0, 2.0)] * 7)[-1].dispensed_mg
    assert free > held + 2.0


def test_no_particle_passes_through_the_wall_or_a_spike_at_the_largest_shake():
    # A particle moves at most r per substep near the tool and the walls are 0.8 mm (4.4 r) thick, so
    # crossing one would put it inside the material at some substep: check every substep of the shakes,
    # the largest the arm can execute.
    design = ToolDesign(1.0, 1.0, (1,) * 14)
    sim = loaded_sim(design, n=600)
    radius = sim.config.radius_mm
    tilt_to(sim, 9.0)
    for _ in range(3):
        schedule = sim.shake_schedule(sim.motion.max_shake_mm())
        for k in range(len(schedule)):
            sim.run(schedule[k:k + 1])
            assert design.sdf(sim.positions(), include_handle=False).min() > 0.3 * radius
        sim.hold(0.1)


def test_high_fidelity_reading_follows_the_vial_within_balance_noise():
    sim = loaded_sim(n=600, fidelity="high")
    results = run_actions(sim, [(3.0, 3.0)] * 8)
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


@pytest.mark.parametrize("module", ["powder_codesign.sim.kernels", "powder_codesign.sim.pairs",
                                    "powder_codesign.sim.sdf_grid", "powder_codesign.morphology.collider"])
def test_every_kernel_is_serial_so_numbas_thread_count_cannot_change_a_result(module):
    """Results do not depend on numba's thread count because no kernel is compiled parallel (a parallel one
    would also start OpenMP threads beside PyTorch's, morphology/collider.py). It replaces a test that ran the
    same episode at 1 and 2 threads: with serial kernels it could not fail. A kernel made parallel must come
    with a determinism test across thread counts instead."""
    import importlib

    from numba.core.registry import CPUDispatcher

    kernels = {name: f for name, f in vars(importlib.import_module(module)).items() if isinstance(f, CPUDispatcher)}
    assert kernels, module
    parallel = sorted(name for name, f in kernels.items() if f.targetoptions.get("parallel"))
    assert parallel == [], f"{module}: parallel kernels {parallel}"


def test_a_bed_with_a_bad_seed_is_refused_naming_the_field():
    params = load_library()["salt"].parameter_sets[0]
    with pytest.raises(InputError, match="seed"):
        settled_bed(ToolDesign.preset("standard"), params, 10, fidelity_config("low"), seed=-1)


@pytest.mark.parametrize(("field", "value"), [("bed_mean_limit", 0.0), ("bed_max_limit", 1.5), ("iterations", 0),
                                              ("sor", 2.5), ("dt", 0.01), ("sleep_speed", -1.0)])
def test_solver_settings_refuse_a_bad_value_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"^{field}: "):
        fidelity_config("low").replace(**{field: value})
