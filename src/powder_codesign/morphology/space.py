"""The design space Ξ: bounds, spike levels, rim arcs and the ConfigSpace search space (SPEC §1)."""

from __future__ import annotations

from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from powder_codesign.errors import InputError

if TYPE_CHECKING:
    from ConfigSpace import ConfigurationSpace

N_SPIKES = 14
SCALE_BOUNDS = (0.7, 1.5)
SPIKE_LEVELS = (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)
LEVEL_TOLERANCE = 0.01  # the paper writes 1/3 and 2/3 as 0.33 and 0.66

# Geometry of the standard tool, in mm.
STANDARD_LENGTH = 10.0
STANDARD_WIDTH = 5.0
STANDARD_DEPTH = 1.9
WALL_THICKNESS = 0.8
SPIKE_MAX_HEIGHT = 1.0
HANDLE_LENGTH = 60.0
HANDLE_WIDTH = 6.0
HANDLE_THICKNESS = 2.5
PRINT_LAYER_HEIGHT = 0.1

# Arc fraction c_i of the rim perimeter covered by each spike, counter-clockwise from the tip (+x).
_SMALL, _LARGE = Fraction(1, 32), Fraction(1, 8)
ARC_FRACTIONS_EXACT = (_SMALL,) * 4 + (_LARGE,) * 6 + (_SMALL,) * 4
assert sum(ARC_FRACTIONS_EXACT) == 1
ARC_FRACTIONS = np.array([float(c) for c in ARC_FRACTIONS_EXACT])
ARC_BOUNDARIES = np.concatenate([[0.0], np.cumsum(ARC_FRACTIONS)])  # 15 values, 0 … 1

DEPTH_PARAM = "depth_scale"
WIDTH_PARAM = "width_scale"


def spike_param(i: int) -> str:
    """Name of spike *i*'s ordinal hyperparameter in the search space."""
    return f"spike_{i:02d}"


def snap_level(value: float, field: str = "spikes") -> float:
    """Return the exact level (0, 1/3, 2/3, 1) that *value* spells, or raise ``ValueError``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{field}: {value!r} is not a number; allowed levels are 0, 1/3, 2/3, 1") from None
    for level in SPIKE_LEVELS:
        if abs(v - level) <= LEVEL_TOLERANCE:
            return level
    raise InputError(
        f"{field}: {value!r} is not a spike level; allowed are 0, 1/3, 2/3, 1 "
        f"(0.33 and 0.66 accepted within {LEVEL_TOLERANCE})"
    )


def parse_levels(text: str, field: str = "spikes") -> tuple[float, ...]:
    """Spike levels from ``"0,0.33,0.66,1,…"`` (commas or spaces; fractions like 1/3 allowed); not yet
    checked against :data:`SPIKE_LEVELS` (:class:`~powder_codesign.morphology.ToolDesign` snaps them)."""
    from fractions import Fraction

    parts = [p for p in text.replace(",", " ").split() if p]
    try:
        return tuple(float(Fraction(p)) for p in parts)
    except (ValueError, ZeroDivisionError):
        raise InputError(f"{field}: {text!r} is not a list of {N_SPIKES} numbers such as '0,0.33,0.66,1,…'") from None


def check_scale(value: float, field: str) -> float:
    """Validate a depth or width scale factor and return it as a float."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{field}: {value!r} is not a number; allowed range is [0.7, 1.5]") from None
    lo, hi = SCALE_BOUNDS
    if not (lo - 1e-9 <= v <= hi + 1e-9):
        raise InputError(f"{field}: {value!r} is outside the allowed range [{lo}, {hi}]")
    return min(max(v, lo), hi)


def configuration_space(seed: int | None = None) -> ConfigurationSpace:
    """The search space SMAC3 uses: two floats and fourteen ordinal spike levels, no conditions.

    The defaults are the standard tool (scales 1, no spikes).
    """
    from ConfigSpace import ConfigurationSpace, Float, OrdinalHyperparameter  # slow to import: only for a search

    space = ConfigurationSpace(seed=seed)
    space.add(Float(DEPTH_PARAM, SCALE_BOUNDS, default=1.0))
    space.add(Float(WIDTH_PARAM, SCALE_BOUNDS, default=1.0))
    for i in range(N_SPIKES):
        space.add(OrdinalHyperparameter(spike_param(i), list(SPIKE_LEVELS), default_value=0.0))
    return space
