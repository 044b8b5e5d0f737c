"""The paper's grid findings (§IV-B) measured on a grid run, each beside the paper's figure with a verdict.

The findings: tools with every spike up are the worst and the manual spike configuration the best (mean
error over the designs of each spike configuration), larger bowls (depth and width scaled up) are worse, and
the low fidelity orders the designs as the high fidelity does.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from powder_codesign.analysis.agreement import Agreement, agreement, rank_correlation
from powder_codesign.morphology.presets import grid_spikes_name
from powder_codesign.search.registry import TrialRecord
from powder_codesign.sim.config import FIDELITY_NAMES, Fidelity

#: A correlation counts as found at this two-sided p-value.
SIGNIFICANCE = 0.05

#: The paper's grid (3000 episodes, 3 seeds; SPEC §9): mean error (mg) of two spike configurations per fidelity.
_LOW, _HIGH = Fidelity.LOW.value, Fidelity.HIGH.value
PAPER_SPIKES_MG = {"full": {_LOW: 2.81, _HIGH: 4.69}, "manual": {_LOW: 1.27, _HIGH: 1.54}}


@dataclass(frozen=True)
class SizeTrend:
    """Error against bowl size (depth scale × width scale) over the grid's designs in one fidelity.

    :param spearman, p: Spearman's ρ of size against mean error and its two-sided p-value.
    :param by_depth, by_width: mean error per depth scale and per width scale (mg).
    """

    spearman: float | None
    p: float | None
    by_depth: dict[str, float]
    by_width: dict[str, float]


@dataclass(frozen=True)
class GridFindings:
    """The findings of one grid run (see the module's description).

    :param designs: designs with a score in every fidelity.
    :param seeds: seeds per design (the fewest of any design).
    :param budget: training episodes per seed.
    :param by_spikes: fidelity → spike configuration → mean error over its designs (mg).
    :param size: fidelity → :class:`SizeTrend`.
    :param low_high: the low fidelity's design means against the high's (ρ, τ, and the gap low − high);
        ``None`` unless both fidelities were evaluated.
    :param best: fidelity → the design with the lowest mean error.
    """

    designs: int
    seeds: int
    budget: int
    by_spikes: dict[str, dict[str, float]]
    size: dict[str, SizeTrend]
    low_high: Agreement | None
    best: dict[str, str]

    def verdicts(self) -> dict[str, dict[str, Any]]:
        """Each finding: what the paper found, what this run shows and whether it reproduces."""
        out: dict[str, dict[str, Any]] = {}
        for fidelity, means in self.by_spikes.items():
            if {"full", "manual"} - set(means):
                continue
            full, manual = means["full"], means["manual"]
            out[f"all spikes worst ({fidelity})"] = {
                "paper": f"{PAPER_SPIKES_MG['full'][fidelity]:.2f} mg, the worst",
                "ours": f"{full:.2f} mg, {_place(full, means)}", "reproduces": full == max(means.values())}
            out[f"manual spikes best ({fidelity})"] = {
                "paper": f"{PAPER_SPIKES_MG['manual'][fidelity]:.2f} mg, the best",
                "ours": f"{manual:.2f} mg, {_place(manual, means)}", "reproduces": manual == min(means.values())}
        for fidelity, trend in self.size.items():
            found = _significant(trend.spearman, trend.p)
            out[f"larger bowls worse ({fidelity})"] = {
                "paper": "worse as depth and width scale up",
                "ours": f"ρ(size, error) = {_num(trend.spearman)} (p {_num(trend.p, '.2g')})", "reproduces": found}
        if self.low_high is not None:
            a = self.low_high
            found = _significant(a.spearman, a.spearman_p)
            out["low fidelity ranks as high does"] = {
                "paper": "yes (both fidelities agree on the spike findings)",
                "ours": f"ρ = {_num(a.spearman)} (p {_num(a.spearman_p, '.2g')}), τ = {_num(a.kendall)}",
                "reproduces": found}
        return out

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["verdicts"] = self.verdicts()
        return d

    def markdown(self) -> str:
        """The side-by-side table of the findings, then the means per spike configuration and bowl size."""
        lines = [f"{self.designs} designs × {self.seeds} seeds, {self.budget} training episodes each.", "",
                 "| finding | paper | ours | reproduces |", "|---|---|---|---|"]
        for name, v in self.verdicts().items():
            lines.append(f"| {name} | {v['paper']} | {v['ours']} | {'yes' if v['reproduces'] else '**no**'} |")
        fidelities = list(self.by_spikes)
        lines += ["", "| mean error (mg) | " + " | ".join(fidelities) + " |", "|---|" + "---|" * len(fidelities)]
        for label in ("none", "manual", "full"):
            lines.append(f"| spikes: {label} | " + " | ".join(_num(self.by_spikes[f].get(label)) for f in fidelities)
                         + " |")
        for axis in ("depth", "width"):
            for scale in getattr(self.size[fidelities[0]], f"by_{axis}"):
                lines.append(f"| {axis} {scale} | " + " | ".join(
                    _num(getattr(self.size[f], f"by_{axis}").get(scale)) for f in fidelities) + " |")
        lines += ["", "Best design: " + ", ".join(f"{f} fidelity {k}" for f, k in self.best.items()) + "."]
        return "\n".join(lines) + "\n"


def grid_findings(records: Sequence[TrialRecord], fidelities: Sequence[str] = FIDELITY_NAMES) -> GridFindings:
    """The findings of the grid's *records* (one per design, the finished ones) in *fidelities*."""
    done = [r for r in records if r.status == "ok" and all(r.scores.get(f) for f in fidelities)]
    means = {f: {r.key: float(np.mean(r.scores[f])) for r in done} for f in fidelities}
    by_spikes: dict[str, dict[str, float]] = {}
    size: dict[str, SizeTrend] = {}
    for f in fidelities:
        groups: dict[str, list[float]] = {}
        for r in done:
            label = grid_spikes_name(r.tool.spikes)
            if label is not None:
                groups.setdefault(label, []).append(means[f][r.key])
        by_spikes[f] = {label: float(np.mean(v)) for label, v in groups.items()}
        sizes = [r.design["depth_scale"] * r.design["width_scale"] for r in done]
        rho, p, *_ = rank_correlation(sizes, [means[f][r.key] for r in done])
        size[f] = SizeTrend(rho, p, _by(done, "depth_scale", means[f]), _by(done, "width_scale", means[f]))
    low_high = None
    if _LOW in fidelities and _HIGH in fidelities:
        low_high = agreement([means[_LOW][r.key] for r in done], [means[_HIGH][r.key] for r in done])
    best = {f: min(means[f], key=means[f].__getitem__) for f in fidelities if means[f]}
    return GridFindings(len(done), min((len(r.seeds) for r in done), default=0),
                        max((r.budget for r in done), default=0), by_spikes, size, low_high, best)


def _by(records: Sequence[TrialRecord], field: str, means: Mapping[str, float]) -> dict[str, float]:
    values: dict[float, list[float]] = {}
    for r in records:
        values.setdefault(r.design[field], []).append(means[r.key])
    return {f"{scale:g}": float(np.mean(v)) for scale, v in sorted(values.items())}


def _significant(rho: float | None, p: float | None) -> bool:
    """A positive correlation at :data:`SIGNIFICANCE`."""
    return rho is not None and p is not None and rho > 0 and p < SIGNIFICANCE


def _place(value: float, means: Mapping[str, float]) -> str:
    order = sorted(means.values())
    return ("the best", "the middle", "the worst")[min(order.index(value), 2)] if len(order) == 3 else \
        f"{order.index(value) + 1} of {len(order)}"


def _num(value: float | None, spec: str = ".2f") -> str:
    return "undefined" if value is None else format(value, spec)
