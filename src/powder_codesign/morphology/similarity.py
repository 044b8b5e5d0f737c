"""Morphological similarity S(ξ1, ξ2) of paper §III-E (SPEC §1.1), scalar and vectorised."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from powder_codesign.errors import InputError
from powder_codesign.morphology.design import ToolDesign
from powder_codesign.morphology.space import ARC_FRACTIONS
from powder_codesign.utils import checks

DEFAULT_WEIGHTS = (0.5, 0.3, 0.2)


def check_weights(weights: Sequence[float], field: str = "weights") -> np.ndarray:
    """Validate (α, β, γ): three non-negative numbers summing to 1; an error names *field*."""
    try:
        w = np.asarray(weights, dtype=float)
    except (TypeError, ValueError):
        w = np.zeros(0)
    if w.shape != (3,) or not np.isfinite(w).all():
        raise InputError(f"{field}: {weights!r} must be three finite numbers (alpha, beta, gamma)")
    if np.any(w < 0) or abs(w.sum() - 1.0) > 1e-9:
        raise InputError(f"{field}: {tuple(weights)!r} must be non-negative and sum to 1 (sum is {w.sum():g})")
    return w


def _features(designs: Sequence[ToolDesign]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Volume V, ratio R = w/h and the spike first differences δ (n × 14) of each design."""
    volume = np.array([d.volume() for d in designs])
    ratio = np.array([d.width_mm / d.depth_mm for d in designs])
    levels = np.array([d.spikes for d in designs], dtype=float)
    delta = np.roll(levels, -1, axis=1) - levels  # δ_i = level_{(i+1) mod 14} − level_i
    return volume, ratio, delta


def _min_max(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return np.minimum(x, y) / np.maximum(x, y)


def similarity_matrix(
    designs: Sequence[ToolDesign],
    others: Sequence[ToolDesign] | None = None,
    weights: Sequence[float] = DEFAULT_WEIGHTS,
) -> np.ndarray:
    """Matrix S[i, j] = S(designs[i], others[j]) (``others`` defaults to ``designs``)."""
    alpha, beta, gamma = check_weights(weights)
    for name, group in (("designs", designs), ("others", others or ())):
        for i, d in enumerate(group):
            checks.of_type(d, ToolDesign, f"{name}[{i}]", " (e.g. ToolDesign.preset(name))")
    v1, r1, d1 = _features(designs)
    v2, r2, d2 = (v1, r1, d1) if others is None else _features(others)
    s_volume = _min_max(v1[:, None], v2[None, :])
    s_ratio = _min_max(r1[:, None], r2[None, :])
    diff = d1[:, None, :] - d2[None, :, :]
    s_spikes = np.exp(-np.einsum("ijk,k->ij", diff * diff, ARC_FRACTIONS))
    return alpha * s_volume + beta * s_ratio + gamma * s_spikes


def similarity(a: ToolDesign, b: ToolDesign, weights: Sequence[float] = DEFAULT_WEIGHTS) -> float:
    """S(a, b) = α·S_V + β·S_R + γ·S_spikes ∈ [0, 1]; S(x, x) = 1 and S is symmetric."""
    checks.of_type(a, ToolDesign, "a", " (e.g. ToolDesign.preset(name))")
    checks.of_type(b, ToolDesign, "b", " (e.g. ToolDesign.preset(name))")
    return float(similarity_matrix([a], [b], weights)[0, 0])
