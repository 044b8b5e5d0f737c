"""Similarity S of SPEC §1.1: identities, bounds, monotonicity and hand-computed values."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from powder_codesign import ToolDesign, similarity, similarity_matrix
from tests.conftest import random_designs


def test_identity_symmetry_and_bounds():
    designs = random_designs(30, seed=7)
    s = similarity_matrix(designs)
    assert np.allclose(np.diag(s), 1.0)
    assert np.allclose(s, s.T)
    assert s.min() >= 0.0 and s.max() <= 1.0 + 1e-12
    for i, j in [(0, 1), (3, 9), (12, 29)]:
        assert similarity(designs[i], designs[j]) == pytest.approx(s[i, j], abs=1e-12)


def test_larger_scalings_are_ever_less_similar():
    base = ToolDesign(0.7, 0.7, (0, 1 / 3, 2 / 3, 1) * 3 + (0, 0))
    scaled = [ToolDesign(0.7 * f, 0.7 * f, base.spikes) for f in np.linspace(1.0, 1.5 / 0.7, 8)]
    values = [similarity(base, d) for d in scaled]
    assert values[0] == pytest.approx(1.0)
    assert all(later < earlier for earlier, later in itertools.pairwise(values))
    # and a design ever deeper than the base: volume and ratio both move away
    deeper = [similarity(base, ToolDesign(d, 0.7, base.spikes)) for d in np.linspace(0.7, 1.5, 8)]
    assert all(later < earlier for earlier, later in itertools.pairwise(deeper))


def test_standard_against_design_b_by_hand():
    # standard: a, b, c = 8, 4, 3; V = (2/3)π·96 = 64π; R = 8/3
    # B: depth 1.28, width 1.08 -> b = 4.32, c = 3.84, a spike is absent so V = (2/3)π·8·4.32·3.84
    v_std, v_b = 64 * math.pi, (2 / 3) * math.pi * 8 * 4.32 * 3.84
    r_std, r_b = 8 / 3, 8.64 / 3.84
    # B's levels ×3: 0 1 2 2 2 0 1 1 1 3 0 3 2 3; first differences δ (×3), closed around the rim:
    #   1 1 0 0 -2 1 0 0 2 -3 3 -1 1 -3; small spikes 0-3 and 10-13 weigh 1/32, large 4-9 1/8
    small = (1 + 1 + 0 + 0 + 9 + 1 + 1 + 9) / 9 / 32
    large = (4 + 1 + 0 + 0 + 4 + 9) / 9 / 8
    expected = 0.5 * v_std / v_b + 0.3 * r_b / r_std + 0.2 * math.exp(-(small + large))
    assert expected == pytest.approx(0.75912, abs=1e-5)
    assert similarity(ToolDesign(), ToolDesign.preset("simbohb-b")) == pytest.approx(expected, abs=1e-12)


def test_standard_against_largest_full_spike_grid_design_by_hand():
    # standard: a, b, c = 5, 2.5, 1.9; V = (2/3)π·23.75 = 15.8333π; R = 5/1.9
    # grid-d1.5-w1.5-full: a, b, c = 5, 3.75, 2.85; V = (2/3)π·53.4375 + π·18.75·1.5 = 63.75π; R = 7.5/2.85
    # identical spike differences (all zero) -> S_spikes = 1
    expected = 0.5 * (2 / 3 * 23.75) / 63.75 + 0.3 * 1.0 + 0.2 * 1.0
    got = similarity(ToolDesign(), ToolDesign.preset("grid-d1.5-w1.5-full"))
    assert got == pytest.approx(expected, abs=1e-12)


def test_manual_against_no_spikes_by_hand():
    # same scales and both open somewhere: S_V = S_R = 1; manual has δ_2 = +1 and δ_10 = -1 (c = 1/32)
    expected = 0.5 + 0.3 + 0.2 * math.exp(-2 / 32)
    got = similarity(ToolDesign.preset("grid-d1.1-w1.1-manual"), ToolDesign.preset("grid-d1.1-w1.1-none"))
    assert got == pytest.approx(expected, abs=1e-12)


def test_weights_must_be_three_non_negative_summing_to_one():
    a, b = ToolDesign(), ToolDesign.preset("config-2")
    assert similarity(a, b, weights=(1, 0, 0)) == pytest.approx(b.volume() / ToolDesign().volume())
    for bad in [(0.5, 0.5, 0.5), (0.5, 0.5), (1.2, -0.2, 0.0)]:
        with pytest.raises(ValueError, match="weights"):
            similarity(a, b, weights=bad)
