"""How well one set of errors predicts another: Spearman's ρ and Kendall's τ of their orders (with
p-values, scipy.stats) and the gap between them. The fidelity gap of the report (low against high) and the
validation against the bench (twin against real) both use it.

A correlation is undefined, and then ``None`` with the reason said, when there are too few points or when
either side is constant (every design scored the same: there is no order to agree with).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from powder_codesign.errors import InputError

#: The fewest points a rank correlation is computed from (two points always agree or disagree perfectly,
#: and their p-value is undefined).
MIN_POINTS = 3


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def rank_correlation(a: Sequence[float], b: Sequence[float], min_points: int = MIN_POINTS
                     ) -> tuple[float | None, float | None, float | None, float | None, str | None]:
    """Spearman's ρ and Kendall's τ of *a* and *b* with their p-values, and why they are undefined
    (``None`` for all four and a reason: fewer than *min_points* points, or a constant side)."""
    from scipy import stats

    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if len(x) != len(y):
        raise InputError(f"rank correlation: {len(x)} values against {len(y)}; give one pair per point")
    reason = None
    if len(x) < min_points:
        reason = f"{len(x)} point{'s' if len(x) != 1 else ''}; at least {min_points} are needed"
    elif np.ptp(x) == 0 or np.ptp(y) == 0:
        reason = f"constant input (every {'first' if np.ptp(x) == 0 else 'second'} value is the same)"
    if reason is not None:
        return None, None, None, None, reason
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # two points: the p-values are undefined (nan), said as None
        rho, rho_p = stats.spearmanr(x, y)
        tau, tau_p = stats.kendalltau(x, y)
    return _finite(rho), _finite(rho_p), _finite(tau), _finite(tau_p), None


@dataclass(frozen=True)
class Agreement:
    """The agreement of predicted errors with reference ones over *n* points (designs).

    :param n: points.
    :param spearman, spearman_p: Spearman's ρ and its two-sided p-value (``None`` where undefined).
    :param kendall, kendall_p: Kendall's τ (τ-b, ties counted) and its two-sided p-value.
    :param reason: why the correlations are undefined (``None`` where they are defined).
    :param mean_gap_mg: mean of predicted − reference (positive: the prediction is worse); ``None`` for no points.
    :param mean_abs_gap_mg: mean of |predicted − reference|.
    """

    n: int
    spearman: float | None
    spearman_p: float | None
    kendall: float | None
    kendall_p: float | None
    reason: str | None
    mean_gap_mg: float | None
    mean_abs_gap_mg: float | None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], section: str = "agreement") -> Agreement:
        """From :meth:`to_dict`'s form."""
        try:
            return cls(**{name: data[name] for name in cls.__dataclass_fields__})
        except (KeyError, TypeError) as exc:
            raise InputError(f"{section}: not an agreement ({type(exc).__name__}: {exc})") from None


def agreement(predicted: Sequence[float], reference: Sequence[float], min_points: int = MIN_POINTS) -> Agreement:
    """The rank correlation of *predicted* and *reference* (one value each per point) and their gap."""
    rho, rho_p, tau, tau_p, reason = rank_correlation(predicted, reference, min_points)
    gaps = np.asarray(predicted, dtype=float) - np.asarray(reference, dtype=float)
    mean_gap = float(gaps.mean()) if len(gaps) else None
    mean_abs = float(np.abs(gaps).mean()) if len(gaps) else None
    return Agreement(len(gaps), rho, rho_p, tau, tau_p, reason, mean_gap, mean_abs)
