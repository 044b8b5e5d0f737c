"""The paper's named designs (SPEC §1.2): standard, the 27 grid designs, Table I's nine transfer
configurations and the BOHB designs a, b, c (plain) and A, B, C (similarity BOHB).

Names are case-insensitive: ``standard``, ``grid-d0.7-w1.1-manual`` (spikes ``full``/``none``/``manual``),
``config-1`` … ``config-9``, ``bohb-a`` … ``bohb-c``, ``simbohb-a`` … ``simbohb-c``.
"""

from __future__ import annotations

from itertools import product

from powder_codesign.errors import InputError
from powder_codesign.morphology.design import ToolDesign

FULL = (1.0,) * 14
NONE = (0.0,) * 14
MANUAL = (0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0)
GRID_SCALES = (0.7, 1.1, 1.5)
GRID_SPIKES = {"full": FULL, "none": NONE, "manual": MANUAL}


def grid_spikes_name(spikes: tuple[float, ...] | list[float]) -> str | None:
    """``full``, ``none`` or ``manual`` for the grid's spike configurations (within ``numpy.allclose``'s
    tolerances); ``None`` for any other spikes."""
    for name, levels in GRID_SPIKES.items():
        if len(levels) == len(spikes) and all(abs(s - g) <= 1e-8 + 1e-5 * abs(g) for s, g in zip(spikes, levels)):
            return name
    return None


# Table I of the paper: (depth, width, spikes)
_TRANSFER = {
    1: (1.1, 1.1, FULL),
    2: (1.1, 0.7, MANUAL),
    3: (1.5, 1.5, MANUAL),
    4: (0.7, 1.1, NONE),
    5: (1.5, 1.1, NONE),
    6: (1.5, 1.5, FULL),
    7: (0.7, 0.7, FULL),
    8: (1.1, 1.1, MANUAL),
    9: (1.1, 1.1, NONE),
}

# Fig. 5 / Table III: (width, depth, spikes) — note the paper's column order, width first.
_BOHB = {
    "bohb-a": (0.92, 1.14, (0, 0.33, 0.66, 0.33, 0.66, 1, 0.66, 0.66, 0.66, 0.33, 0, 0, 1, 0)),
    "bohb-b": (1.08, 1.28, (0, 0.33, 0.66, 0.66, 0.66, 0, 0.33, 0.33, 0.33, 1, 0, 1, 0.66, 1)),
    "bohb-c": (0.70, 1.13, (0, 0, 0, 0.33, 1, 1, 0.66, 1, 1, 0.33, 0, 0, 0, 0)),
    "simbohb-a": (0.80, 1.45, (0, 0.66, 0.66, 0.0, 1, 1, 0, 0.33, 1, 0.66, 0.66, 0.66, 0.66, 0.33)),
    "simbohb-b": (1.08, 1.28, (0, 0.33, 0.66, 0.66, 0.66, 0, 0.33, 0.33, 0.33, 1, 0, 1, 0.66, 1)),
    "simbohb-c": (1.02, 1.32, (0, 0.66, 0, 0.66, 1, 0, 0.33, 0.33, 0, 0.33, 0.33, 0.66, 0, 1)),
}


def grid_name(depth: float, width: float, spikes: str) -> str:
    return f"grid-d{depth}-w{width}-{spikes}"


def _build() -> dict[str, ToolDesign]:
    presets = {"standard": ToolDesign()}
    for spikes, depth, width in product(GRID_SPIKES, GRID_SCALES, GRID_SCALES):
        presets[grid_name(depth, width, spikes)] = ToolDesign(depth, width, GRID_SPIKES[spikes])
    for number, (depth, width, spikes) in _TRANSFER.items():
        presets[f"config-{number}"] = ToolDesign(depth, width, spikes)
    for name, (width, depth, spikes) in _BOHB.items():
        presets[name] = ToolDesign(depth, width, spikes)
    return presets


PRESETS: dict[str, ToolDesign] = _build()


def preset_names() -> list[str]:
    """All preset names, in the order above."""
    return list(PRESETS)


def grid_designs() -> list[ToolDesign]:
    """The 27 designs of the paper's grid search (§5.1)."""
    return [d for name, d in PRESETS.items() if name.startswith("grid-")]


def get_preset(name: str) -> ToolDesign:
    """The design called *name* (case-insensitive); ``ValueError`` lists the choices otherwise."""
    design = PRESETS.get(str(name).strip().lower())
    if design is None:
        raise InputError(f"preset: {name!r} is not a named design; choose one of {', '.join(PRESETS)}")
    return design
