"""The tilting-plate test of wall friction: a layer on a flat plate slides once the tilt passes the wall
friction angle, between atan μ_k and atan μ_s, so the wall friction parameter means what a lab's tilting
table measures. The stairs are 2° apart, and the twin is granted one stair below atan μ_k: without shock
propagation a two-layer slab slides at the stair at or just below the dynamic angle (sand 16° against
16.1–19.8°, semolina 20° against 20.6–25.2°; shock propagation, which loaded the bottom layer more, had held
sand to 18°): the Jacobi pass does not bring the whole weight of the upper layer to the wall within a
substep, so the slab's static wall friction is about μ_k rather than μ_s (docs/sim.md)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from powder_codesign.errors import InputError
from powder_codesign.sim import fidelity_config, load_library
from powder_codesign.sim.tilting_plate import slide_onset

STAIR_DEG = 2.0


def _within_the_friction_angles(material: str, parameter_set: int = 0) -> None:
    onset = slide_onset(load_library()[material].parameter_sets[parameter_set], fidelity_config("low"),
                        stair_deg=STAIR_DEG)
    assert onset.angle_deg is not None, f"{material}: the layer held up to 60°"
    assert onset.dynamic_angle_deg - STAIR_DEG <= onset.angle_deg <= onset.static_angle_deg + STAIR_DEG, onset


@pytest.mark.parametrize("material", ["sand", "semolina"])
def test_a_layer_slides_off_the_plate_between_the_dynamic_and_static_wall_friction_angles(material):
    _within_the_friction_angles(material)


@pytest.mark.slow
@pytest.mark.parametrize("material", ["sand", "salt", "sugar", "semolina", "sodium_bicarbonate", "pectin",
                                      "flour"])
@pytest.mark.parametrize("parameter_set", [1, 2])
def test_every_powder_slides_between_its_wall_friction_angles(material, parameter_set):
    _within_the_friction_angles(material, parameter_set)


def test_a_stickier_wall_holds_the_layer_to_a_steeper_tilt():
    params = load_library()["salt"].parameter_sets[0]
    config = fidelity_config("low")
    smooth = slide_onset(replace(params, wall_friction_static=0.2, wall_friction_dynamic=0.16), config)
    sticky = slide_onset(replace(params, wall_friction_static=0.7, wall_friction_dynamic=0.56), config)
    assert smooth.angle_deg is not None and sticky.angle_deg is not None
    assert sticky.angle_deg - smooth.angle_deg > 15.0  # atan 0.7 − atan 0.2 = 23.7°


def test_bad_stairs_are_refused_naming_the_field():
    with pytest.raises(InputError, match="stair_deg"):
        slide_onset(load_library()["salt"].parameter_sets[0], fidelity_config("low"), stair_deg=0)


@pytest.mark.parametrize("seed", [-1, 2**32, 1.5])
def test_a_bad_seed_is_refused_naming_the_field(seed):
    with pytest.raises(InputError, match="seed"):
        slide_onset(load_library()["salt"].parameter_sets[0], fidelity_config("low"), seed=seed)
