"""The report's figures as PNG bytes (matplotlib's Agg canvas; no display, no pyplot state)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from powder_codesign.analysis.curves import LearningCurve
from powder_codesign.analysis.kpca import Embedding
from powder_codesign.analysis.ranking import RankedDesign
from powder_codesign.analysis.tables import FidelityGap, spike_string
from powder_codesign.morphology.presets import grid_spikes_name
from powder_codesign.search.registry import ProgressPoint, TrialRecord
from powder_codesign.viz import style

DPI = style.DPI
CMAP = "viridis_r"  # low error (good) bright


def _figure(width: float, height: float) -> Figure:
    return style.figure(width, height)


png = style.png


def spike_label(record: TrialRecord) -> str:
    """``full``, ``none``, ``manual`` for the grid's spike configurations, else the key's spike digits."""
    return grid_spikes_name(record.tool.spikes) or f"s{spike_string(record)}"


# ---------------------------------------------------------------------------------------- grid
def grid_heatmaps(records: dict[str, Sequence[TrialRecord]]) -> dict[str, bytes]:
    """Per fidelity, heat maps of the mean error over depth × width, one panel per spike configuration; one
    colour scale for all fidelities, so that colours compare across figures."""
    means = {f: {r.key: float(np.mean(r.scores[f])) for r in rs} for f, rs in records.items()}
    values = [v for m in means.values() for v in m.values()]
    if not values:
        return {}
    vmin, vmax = min(values), max(values)
    if vmax == vmin:
        vmin, vmax = vmin - 0.5, vmax + 0.5
    out = {}
    for fidelity, rs in records.items():
        groups: dict[str, list[TrialRecord]] = {}
        for r in rs:
            groups.setdefault(spike_label(r), []).append(r)
        fig = _figure(3.4 * len(groups) + 1.2, 3.4)
        axes = fig.subplots(1, len(groups), squeeze=False)[0]
        image = None
        for ax, (label, group) in zip(axes, groups.items()):
            depths = sorted({r.design["depth_scale"] for r in group})
            widths = sorted({r.design["width_scale"] for r in group})
            grid = np.full((len(depths), len(widths)), np.nan)
            for r in group:
                grid[depths.index(r.design["depth_scale"]), widths.index(r.design["width_scale"])] = \
                    means[fidelity][r.key]
            image = ax.imshow(grid, origin="lower", cmap=CMAP, vmin=vmin, vmax=vmax, aspect="auto")
            for (i, j), v in np.ndenumerate(grid):
                if np.isfinite(v):
                    ax.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=8,
                            color="white" if (v - vmin) / (vmax - vmin) > 0.6 else "black")
            ax.set_xticks(range(len(widths)), [f"{w:g}" for w in widths])
            ax.set_yticks(range(len(depths)), [f"{d:g}" for d in depths])
            ax.set_xlabel("width scale")
            ax.set_ylabel("depth scale")
            ax.set_title(f"spikes: {label}", fontsize=9)
        fig.colorbar(image, ax=list(axes), label="mean error (mg)", shrink=0.9)
        fig.suptitle(f"Grid designs, {fidelity} fidelity", fontsize=10)
        out[fidelity] = png(fig)
    return out


# ---------------------------------------------------------------------------------------- fidelities
def _spread(rows: Sequence[RankedDesign]) -> dict[str, float]:
    """y of each design: its rank, designs sharing a rank spread evenly within ±0.3 of it."""
    by_rank: dict[int, list[str]] = {}
    for d in rows:
        by_rank.setdefault(d.rank, []).append(d.key)
    y = {}
    for rank, keys in by_rank.items():
        offsets = np.linspace(-0.3, 0.3, len(keys)) if len(keys) > 1 else [0.0]
        y.update({k: rank + o for k, o in zip(keys, offsets)})
    return y


def rank_shift(gap: FidelityGap) -> bytes:
    """Anchor rank in low fidelity (left) against high fidelity (right), a line per design."""
    left, right = _spread(gap.rank_low), _spread(gap.rank_high)
    low, high = {d.key: d.rank for d in gap.rank_low}, {d.key: d.rank for d in gap.rank_high}
    fig = _figure(7.5, max(3.0, 0.28 * len(left) + 1.5))
    ax = fig.add_subplot(111)
    for key in left:
        shift = high[key] - low[key]
        colour = "tab:green" if shift < 0 else "tab:red" if shift > 0 else "0.55"
        ax.plot([0, 1], [left[key], right[key]], "-o", color=colour, lw=1.2, ms=4)
        ax.text(-0.03, left[key], key, ha="right", va="center", fontsize=7, family="monospace")
    ranks = sorted(set(low.values()) | set(high.values()))
    ax.set_yticks(ranks, [f"rank {r}" for r in ranks])
    ax.yaxis.tick_right()
    ax.set_ylim(max(ranks) + 0.6, min(ranks) - 0.6)
    ax.set_xlim(-0.9, 1.1)
    ax.set_xticks([0, 1], ["low fidelity", "high fidelity"])
    ax.set_title("Rank shifts between fidelities (green: better in high fidelity, red: worse)", fontsize=9)
    return png(fig)


def fidelity_scatter(rows: Sequence[dict], gap: FidelityGap) -> bytes:
    """Mean error in low against high fidelity, a point per design, with the line high = low."""
    low = np.array([r["low_mg"] for r in rows])
    high = np.array([r["high_mg"] for r in rows])
    fig = _figure(5.0, 4.4)
    ax = fig.add_subplot(111)
    lo, hi = float(min(low.min(), high.min())), float(max(low.max(), high.max()))
    pad = 0.05 * (hi - lo) if hi > lo else 0.5
    ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], color="0.7", lw=1, ls="--", label="high = low")
    ax.scatter(low, high, c="tab:blue", s=28, zorder=3)
    ax.set_xlim(lo - pad, hi + pad)
    ax.set_ylim(lo - pad, hi + pad)
    ax.set_xlabel("low-fidelity error (mg)")
    ax.set_ylabel("high-fidelity error (mg)")
    rho = "undefined" if gap.spearman is None else f"{gap.spearman:.2f}"
    tau = "undefined" if gap.kendall is None else f"{gap.kendall:.2f}"
    ax.set_title(f"{gap.n} designs; Spearman ρ = {rho}, Kendall τ = {tau}", fontsize=9)
    ax.legend(fontsize=8, frameon=False, loc="upper left")
    return png(fig)


# ---------------------------------------------------------------------------------------- search
def kpca_map(embedding: Embedding, records: Sequence[TrialRecord], errors: Sequence[float],
             best: Sequence[str] = ()) -> bytes:
    """The KPCA map of the designs coloured by error; squares are grid designs, the best are numbered."""
    fig = _figure(6.4, 5.0)
    ax = fig.add_subplot(111)
    pts, errors = embedding.points, np.asarray(errors, dtype=float)
    grid = np.array([r.kind in ("grid", "warmstart") for r in records])
    vmin, vmax = float(errors.min()), float(errors.max())
    if vmax == vmin:
        vmin, vmax = vmin - 0.5, vmax + 0.5
    image = None
    for mask, marker, label in ((~grid, "o", "search trials"), (grid, "s", "grid designs")):
        if mask.any():
            image = ax.scatter(pts[mask, 0], pts[mask, 1], c=errors[mask], cmap=CMAP, vmin=vmin, vmax=vmax,
                               marker=marker, s=42, edgecolors="0.25", linewidths=0.5, label=label, zorder=3)
    for rank, key in enumerate(best, 1):
        i = next((i for i, r in enumerate(records) if r.key == key), None)
        if i is not None:
            ax.annotate(f"#{rank}", pts[i], xytext=(6, 6), textcoords="offset points", fontsize=8, weight="bold")
    fig.colorbar(image, ax=ax, label="error at the highest budget (mg)")
    ax.set_xlabel(f"KPC 1 ({100 * embedding.explained[0]:.0f} % of the kernel variance)")
    ax.set_ylabel(f"KPC 2 ({100 * embedding.explained[1]:.0f} %)")
    ax.set_title(f"Kernel PCA of {len(records)} designs (similarity kernel)", fontsize=9)
    ax.legend(fontsize=8, frameon=False)
    return png(fig)


def unique_configurations(curves: Sequence[tuple[str, Sequence[ProgressPoint]]]) -> bytes:
    """Unique configurations explored against episodes spent, one step curve per run."""
    fig = _figure(6.4, 4.0)
    ax = fig.add_subplot(111)
    for label, points in curves:
        x = [0] + [p.episodes_spent for p in points]
        y = [0] + [p.unique_configurations for p in points]
        ax.step(x, y, where="post", lw=1.6, label=f"{label}: {y[-1]} in {x[-1]} episodes")
    ax.set_xlabel("episodes spent (every seed counted)")
    ax.set_ylabel("unique configurations")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8, frameon=False, loc="upper left")
    ax.set_title("Exploration: unique configurations against episodes", fontsize=9)
    return png(fig)


def _moving_average(y: Sequence[float], window: int) -> np.ndarray:
    y = np.asarray(y, dtype=float)
    if len(y) < window or window < 2:
        return y
    kernel = np.ones(window) / window
    head = np.cumsum(y[: window - 1]) / np.arange(1, window)
    return np.concatenate([head, np.convolve(y, kernel, mode="valid")])


def learning_curves(panels: Sequence[tuple[str, Sequence[LearningCurve]]]) -> bytes:
    """One panel per design: each seed's final error against its training episodes (moving average over
    10 points over the raw points)."""
    fig = _figure(4.2 * len(panels), 3.4)
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for ax, (title, curves) in zip(axes, panels):
        for i, c in enumerate(curves):
            colour = f"C{i}"
            ax.plot(c.episodes, c.error_mg, ".", color=colour, ms=3, alpha=0.35)
            ax.plot(c.episodes, _moving_average(c.error_mg, 10), "-", color=colour, lw=1.5,
                    label=f"seed {c.seed} ({c.source})")
        ax.set_xlabel("training episodes")
        ax.set_ylabel("final error (mg)")
        ax.set_ylim(bottom=0)
        ax.set_title(title, fontsize=8)
        ax.legend(fontsize=7, frameon=False)
    return png(fig)


# ---------------------------------------------------------------------------------------- best against standard
def against_standard(comparison: dict) -> bytes:
    """Per powder, the best design's and the standard tool's errors on the same episodes (points: episodes)."""
    materials = list(comparison["best"]["errors"])
    fig = _figure(5.6, 3.4)
    ax = fig.add_subplot(111)
    x = np.arange(len(materials))
    for offset, name, color in ((-0.2, "best", "tab:green"), (0.2, "standard", "tab:gray")):
        row = comparison[name]
        means = [row["per_material"][m] for m in materials]
        ax.bar(x + offset, means, width=0.38, color=color, alpha=0.75,
               label=f"{'best ' + row['key'] if name == 'best' else 'standard tool'}: {row['error_mg']:.2f} mg")
        for i, m in enumerate(materials):
            ax.scatter(np.full(len(row["errors"][m]), x[i] + offset), row["errors"][m], s=10, color="k", zorder=3)
    ax.set_xticks(x, materials)
    ax.set_ylabel("final error (mg)")
    top = max(e for name in ("best", "standard") for v in comparison[name]["errors"].values() for e in v)
    ax.set_ylim(0, 1.35 * top if top > 0 else 1.0)  # room for the legend above the points
    s = comparison["settings"]
    ax.set_title(f"same {s['fidelity']}-fidelity episodes ({s['episodes_per_material']} per powder, seed {s['seed']})",
                 fontsize=9)
    ax.legend(fontsize=7, frameon=False)
    return png(fig)
