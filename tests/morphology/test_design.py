"""ToolDesign: validation, exact levels, keys, round trips, presets and the search space."""

from __future__ import annotations

import json
from dataclasses import FrozenInstanceError

import pytest
from ConfigSpace import Configuration

from powder_codesign import ToolDesign
from powder_codesign.morphology import configuration_space
from powder_codesign.morphology.presets import PRESETS, grid_designs

MANUAL = (0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0)


@pytest.mark.parametrize(
    ("kwargs", "fragments"),
    [
        ({"depth_scale": 0.69}, ["depth_scale", "0.69", "[0.7, 1.5]"]),
        ({"width_scale": 1.6}, ["width_scale", "1.6", "[0.7, 1.5]"]),
        ({"width_scale": "wide"}, ["width_scale", "'wide'", "[0.7, 1.5]"]),
        ({"spikes": (0.5,) + (0,) * 13}, ["spikes[0]", "0.5", "0, 1/3, 2/3, 1"]),
        ({"spikes": (0,) * 13}, ["spikes", "13", "14"]),
        ({"spikes": (0,) * 15}, ["spikes", "15", "14"]),
        ({"spikes": "00000000000000"}, ["spikes", "sequence"]),
    ],
)
def test_bad_input_names_field_value_and_allowed(kwargs, fragments):
    with pytest.raises(ValueError) as info:
        ToolDesign(**kwargs)
    for fragment in fragments:
        assert fragment in str(info.value)


def test_paper_spellings_are_stored_exactly():
    d = ToolDesign(1.0, 1.0, (0, 0.33, 0.66, 1, 0.334, 0.657) + (0,) * 8)
    assert d.spikes[:6] == (0.0, 1 / 3, 2 / 3, 1.0, 1 / 3, 2 / 3)
    with pytest.raises(ValueError, match="spikes\\[1\\]"):
        ToolDesign(1.0, 1.0, (0, 0.32) + (0,) * 12)


def test_design_is_frozen_and_hashable():
    d = ToolDesign()
    with pytest.raises(FrozenInstanceError):
        d.depth_scale = 1.2  # type: ignore[misc]
    assert {d, ToolDesign(1.0, 1.0, (0,) * 14)} == {d}


def test_key_is_short_stable_and_invertible():
    b = ToolDesign.preset("simbohb-b")
    assert b.key == "d1.28-w1.08-s01222011130323"
    assert ToolDesign(1.1, 0.7, MANUAL).key == "d1.10-w0.70-s00033333333000"  # digits are levels in thirds
    odd = ToolDesign(1.23456, 0.7)
    assert odd.key.startswith("d1.23456-w0.70-")
    for design in (b, odd, ToolDesign()):
        assert ToolDesign.from_key(design.key) == design
    with pytest.raises(ValueError, match="key"):
        ToolDesign.from_key("banana")


def test_dict_and_json_round_trip():
    b = ToolDesign.preset("bohb-a")
    assert ToolDesign.from_dict(b.to_dict()) == b
    assert ToolDesign.from_json(json.dumps(json.loads(b.to_json()))) == b
    with pytest.raises(ValueError, match="unknown field"):
        ToolDesign.from_dict({**b.to_dict(), "colour": "red"})
    with pytest.raises(ValueError, match="missing field"):
        ToolDesign.from_dict({"depth_scale": 1.0})


def test_presets_cover_the_paper():
    assert len(grid_designs()) == 27
    assert len({d.key for d in grid_designs()}) == 27
    assert sum(name.startswith("config-") for name in PRESETS) == 9
    assert ToolDesign.preset("standard") == ToolDesign()
    # Table I, config 2: depth 1.1, width 0.7, manual spikes
    assert ToolDesign.preset("config-2") == ToolDesign(1.1, 0.7, MANUAL)
    # Fig. 5 lists width before depth: design b is width 1.08, depth 1.28
    assert ToolDesign.preset("bohb-b").width_scale == 1.08
    assert ToolDesign.preset("BOHB-B") == ToolDesign.preset("simbohb-b")  # the paper: B is b
    with pytest.raises(ValueError, match="config-1"):
        ToolDesign.preset("config-10")


def test_configuration_space_round_trip():
    space = configuration_space(seed=3)
    assert len(list(space.values())) == 16
    assert not space.conditions
    for config in space.sample_configuration(20):
        design = ToolDesign.from_configuration(config)
        again = Configuration(space, values=design.to_configuration_values())
        assert ToolDesign.from_configuration(again) == design
    assert ToolDesign.from_configuration(space.get_default_configuration()) == ToolDesign()


def test_volume_and_capacity_formulas():
    std = ToolDesign()
    assert std.volume() == pytest.approx(2 / 3 * 3.141592653589793 * 5 * 2.5 * 1.9)  # (2/3)·π·a·b·c
    assert std.capacity() == pytest.approx(std.volume())
    full = ToolDesign(1.0, 1.0, (1,) * 14)
    # cylinder π·a·b·H with H = H_max = 1.0 mm on top of the bowl, for both
    assert full.volume() == pytest.approx(std.volume() + 3.141592653589793 * 5 * 2.5 * 1.0)
    assert full.capacity() == pytest.approx(full.volume())
    manual = ToolDesign(1.0, 1.0, MANUAL)
    assert manual.volume() == pytest.approx(std.volume())  # an absent spike opens the cylinder
    assert std.capacity() < manual.capacity() < full.capacity()
