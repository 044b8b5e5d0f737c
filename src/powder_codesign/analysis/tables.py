"""The report's tables (SPEC §6): errors per design and material in each fidelity, the anchor ranking, and
the gap between the fidelities with the rank correlation of their orders."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from powder_codesign.analysis import agreement
from powder_codesign.analysis.ranking import RankedDesign, anchor_ranking
from powder_codesign.analysis.runfolder import RunData
from powder_codesign.search.registry import TrialRecord
from powder_codesign.sim.config import Fidelity

Value = str | int | float | None


@dataclass(frozen=True)
class Table:
    """A table of the report: written as ``tables/<name>.csv`` and shown in the HTML.

    :param name: file stem.
    :param title: heading.
    :param columns: column names (the CSV header).
    :param rows: one mapping per row (missing cells are empty).
    :param note: what the table shows, for the reader.
    """

    name: str
    title: str
    columns: tuple[str, ...]
    rows: tuple[dict[str, Value], ...]
    note: str = ""

    def csv_text(self) -> str:
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=list(self.columns), extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        for row in self.rows:
            writer.writerow({k: _csv_value(row.get(k)) for k in self.columns})
        return text.getvalue()


def _csv_value(value: Value) -> Value:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return f"{value:.6g}" if isinstance(value, float) else value


def spike_string(record: TrialRecord) -> str:
    """The spike part of the design key (one digit per spike, thirds)."""
    return record.key.rsplit("-s", 1)[-1]


def _mean_std(values: Sequence[float]) -> tuple[float, float]:
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else 0.0


# ---------------------------------------------------------------------------------------- selections
def evaluated(run: RunData, fidelity: str) -> list[TrialRecord]:
    """Finished records with per-seed scores in *fidelity*."""
    return [r for r in run.ok if r.scores.get(fidelity)]


def latest_per_design(records: Sequence[TrialRecord]) -> dict[str, TrialRecord]:
    """Per design, its record at the highest budget (the latest of those)."""
    out: dict[str, TrialRecord] = {}
    for r in records:
        if r.key not in out or r.budget >= out[r.key].budget:
            out[r.key] = r
    return out


def ranking_budget(run: RunData, fidelity: str) -> int | None:
    """The budget designs are ranked at: the highest the job's own trials reached (any kind's otherwise)."""
    records = evaluated(run, fidelity)
    own = [r.budget for r in records if r.kind == run.own_kind]
    budgets = own or [r.budget for r in records]
    return max(budgets) if budgets else None


def ranked_records(run: RunData, fidelity: str) -> list[TrialRecord]:
    """One record per design at :func:`ranking_budget` (grid warm-start designs included)."""
    budget = ranking_budget(run, fidelity)
    return list(latest_per_design([r for r in evaluated(run, fidelity) if r.budget == budget]).values())


# ---------------------------------------------------------------------------------------- tables
def error_table(run: RunData, fidelity: str) -> Table:
    """Every evaluated (design, budget) in *fidelity*: the error L and its spread over seeds, per material."""
    records = sorted(evaluated(run, fidelity), key=lambda r: (-r.budget, float(np.mean(r.scores[fidelity])), r.index))
    materials = list(dict.fromkeys(m for r in records for m in r.per_material.get(fidelity, {})))
    rows = []
    for r in records:
        mean, std = _mean_std(r.scores[fidelity])
        row: dict[str, Value] = {"key": r.key, "kind": r.kind, "budget": r.budget,
                                 "depth_scale": r.design["depth_scale"], "width_scale": r.design["width_scale"],
                                 "spikes": spike_string(r), "seeds": len(r.scores[fidelity]), "error_mg": mean,
                                 "std_mg": std, "warm_start": r.warm_start or ""}
        row.update({f"{m}_mg": r.per_material.get(fidelity, {}).get(m) for m in materials})
        rows.append(row)
    columns = ("key", "kind", "budget", "depth_scale", "width_scale", "spikes", "seeds", "error_mg", "std_mg",
               *(f"{m}_mg" for m in materials), "warm_start")
    return Table(f"errors_{fidelity}", f"Errors per design and material, {fidelity} fidelity", columns, tuple(rows),
                 note="error_mg: mean over seeds of L (mean over materials of |w_target − w_T|); std_mg: its "
                      "standard deviation over seeds; <material>_mg: mean over seeds and episodes.")


def ranking(records: Sequence[TrialRecord], fidelity: str) -> list[RankedDesign]:
    """The anchor ranking of *records* (one per design) by their per-seed errors in *fidelity*."""
    return anchor_ranking({r.key: r.scores[fidelity] for r in sorted(records, key=lambda r: r.index)})


def ranking_table(run: RunData, fidelity: str) -> tuple[Table, list[RankedDesign]]:
    """The anchor ranking of the designs at the ranking budget in *fidelity*."""
    records = {r.key: r for r in ranked_records(run, fidelity)}
    rows = ranking(list(records.values()), fidelity)
    table_rows = tuple({"rank": d.rank, "position": d.position, "key": d.key, "kind": records[d.key].kind,
                        "budget": records[d.key].budget, "mean_mg": d.mean_mg, "std_mg": d.std_mg, "seeds": d.n,
                        "anchor": d.anchor, "p_worse": d.p_value, "test": d.test} for d in rows)
    columns = ("rank", "position", "key", "kind", "budget", "mean_mg", "std_mg", "seeds", "anchor", "p_worse", "test")
    return Table(f"ranking_{fidelity}", f"Anchor ranking, {fidelity} fidelity", columns, table_rows,
                 note=f"Designs at {ranking_budget(run, fidelity)} episodes, sorted by mean error. Each shares the "
                      f"anchor's rank unless a one-tailed Student's t-test (95 %) over seeds finds it worse "
                      f"(p_worse < 0.05); then it is the next anchor."), rows


@dataclass(frozen=True)
class FidelityGap:
    """The gap between the fidelities over the designs evaluated in both.

    :param n: designs.
    :param mean_gap_mg: mean of high − low.
    :param mean_abs_gap_mg: mean of |high − low|.
    :param spearman, kendall: rank correlation of the two orders and its p-value (``None`` where undefined:
        fewer than two designs, or a fidelity in which all errors are equal).
    :param rank_low, rank_high: the anchor rankings of these designs in each fidelity.
    """

    n: int
    mean_gap_mg: float | None
    mean_abs_gap_mg: float | None
    spearman: float | None
    spearman_p: float | None
    kendall: float | None
    kendall_p: float | None
    rank_low: list[RankedDesign] = field(default_factory=list)
    rank_high: list[RankedDesign] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("n", "mean_gap_mg", "mean_abs_gap_mg", "spearman", "spearman_p",
                                              "kendall", "kendall_p")}


def rank_correlation(a: Sequence[float], b: Sequence[float]) -> tuple[float | None, float | None, float | None,
                                                                        float | None]:
    """Spearman's ρ and Kendall's τ of *a* and *b* with their p-values (``None`` where undefined: fewer than
    two designs or a constant side; see :func:`powder_codesign.analysis.agreement.rank_correlation`)."""
    return agreement.rank_correlation(a, b, min_points=2)[:4]


def fidelity_gap(run: RunData) -> tuple[Table, FidelityGap]:
    """Designs evaluated in both fidelities (each at its highest such budget): low, high, the gap, their ranks."""
    LOW, HIGH = Fidelity.LOW.value, Fidelity.HIGH.value
    both = [r for r in run.ok if r.scores.get(LOW) and r.scores.get(HIGH)]
    records = sorted(latest_per_design(both).values(), key=lambda r: r.index)
    low = {r.key: float(np.mean(r.scores[LOW])) for r in records}
    high = {r.key: float(np.mean(r.scores[HIGH])) for r in records}
    rank_low, rank_high = ranking(records, LOW), ranking(records, HIGH)
    ranks = ({d.key: d.rank for d in rank_low}, {d.key: d.rank for d in rank_high})
    rows = tuple({"key": r.key, "kind": r.kind, "budget": r.budget, "seeds": len(r.scores[HIGH]),
                  "low_mg": low[r.key], "high_mg": high[r.key], "gap_mg": high[r.key] - low[r.key],
                  "rank_low": ranks[0][r.key], "rank_high": ranks[1][r.key]}
                 for r in sorted(records, key=lambda r: high[r.key]))
    gaps = np.array([high[k] - low[k] for k in low])
    keys = list(low)
    stats = rank_correlation([low[k] for k in keys], [high[k] for k in keys])
    gap = FidelityGap(len(keys), float(gaps.mean()) if len(keys) else None,
                      float(np.abs(gaps).mean()) if len(keys) else None, *stats, rank_low=rank_low,
                      rank_high=rank_high)
    columns = ("key", "kind", "budget", "seeds", "low_mg", "high_mg", "gap_mg", "rank_low", "rank_high")
    return Table("fidelity_gap", "Fidelity gap (high − low)", columns, rows,
                 note="The analogue of the paper's sim-to-real gap: the same policies evaluated in the training "
                      "(low) and the digital-twin (high) fidelity; ranks are anchor ranks within each fidelity."), gap
