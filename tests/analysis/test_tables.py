"""Tables of the analysis on hand-made runs with known scores: errors, ranking budget, fidelity gap."""

from __future__ import annotations

import csv

import pytest

from powder_codesign.analysis import load_run
from powder_codesign.analysis.tables import error_table, fidelity_gap, rank_correlation, ranking_table
from tests.analysis.handmade import add, search_folder

GRID = ("grid-d0.7-w0.7-none", "grid-d1.1-w0.7-none", "grid-d1.5-w0.7-none", "grid-d0.7-w1.5-full")


@pytest.fixture
def run(tmp_path):
    reg = search_folder(tmp_path)
    # grid designs (warm starts) in both fidelities: the high-fidelity order is the low one with the last two swapped
    for name, low, high in zip(GRID, ([1.0, 1.2], [2.0, 2.2], [3.0, 3.2], [4.0, 4.2]),
                               ([1.5, 1.7], [2.5, 2.7], [4.5, 4.7], [3.5, 3.7])):
        add(reg, name, 3000, low, high, kind="warmstart")
    add(reg, "standard", 1000, [0.5, 0.7])
    add(reg, "standard", 3000, [0.9, 1.1])  # promoted: its latest record is at 3000
    add(reg, "config-2", 1000, [0.2, 0.4])  # not promoted: not ranked at 3000
    return load_run(tmp_path)


def test_the_error_table_lists_every_design_and_budget_with_its_spread_and_materials(run):
    t = error_table(run, "low")
    assert [(r["key"][:10], r["budget"]) for r in t.rows][:3] == [("d1.00-w1.0", 3000), ("d0.70-w0.7", 3000),
                                                                  ("d1.10-w0.7", 3000)]
    assert len(t.rows) == 7 and [r["budget"] for r in t.rows[-2:]] == [1000, 1000]
    assert [r["error_mg"] for r in t.rows[-2:]] == pytest.approx([0.3, 0.6])  # by budget, then by error
    first = t.rows[0]
    assert first["error_mg"] == pytest.approx(1.0) and first["std_mg"] == pytest.approx(0.1414, abs=1e-4)
    assert first["salt_mg"] == pytest.approx(1.0) and first["sand_mg"] == pytest.approx(2.0)
    rows = list(csv.DictReader(t.csv_text().splitlines()))
    assert rows[0]["key"] == first["key"] and float(rows[0]["error_mg"]) == pytest.approx(1.0)
    assert len(error_table(run, "high").rows) == 4  # only the grid designs were evaluated in high fidelity


def test_designs_are_ranked_at_the_top_budget_of_the_search_with_the_grid_designs(run):
    table, rows = ranking_table(run, "low")
    assert [r.key[:10] for r in rows] == ["d1.00-w1.0", "d0.70-w0.7", "d1.10-w0.7", "d1.50-w0.7", "d0.70-w1.5"]
    assert all(row["budget"] == 3000 for row in table.rows)  # config-2 at 1000 is not ranked
    assert [r.rank for r in rows] == [1, 1, 2, 3, 4]  # 1.1 vs 1.0 mg: t = 0.71, shared; each next +1 mg: t = 7.1


def test_the_fidelity_gap_and_its_rank_correlation(run):
    table, gap = fidelity_gap(run)
    assert gap.n == 4 and gap.mean_gap_mg == pytest.approx((0.5 + 0.5 + 1.5 - 0.5) / 4)
    assert gap.mean_abs_gap_mg == pytest.approx(0.75)
    assert gap.spearman == pytest.approx(0.8) and gap.kendall == pytest.approx(4 / 6)  # one swapped pair of 4
    by_key = {r["key"]: r for r in table.rows}
    swapped = by_key[next(k for k in by_key if k.startswith("d1.50"))]
    assert (swapped["rank_low"], swapped["rank_high"]) == (3, 4) and swapped["gap_mg"] == pytest.approx(1.5)


def test_rank_correlation_is_undefined_without_variation():
    assert rank_correlation([1, 2, 3], [3, 2, 1])[0] == pytest.approx(-1.0)
    assert rank_correlation([1, 2, 3], [2, 2, 2]) == (None, None, None, None)
    assert rank_correlation([1.0], [2.0]) == (None, None, None, None)
    rho, rho_p, tau, tau_p = rank_correlation([1, 2], [1, 3])
    assert rho == pytest.approx(1.0) and tau == pytest.approx(1.0)
    assert rho_p is None and tau_p is not None  # two designs: scipy gives τ a p-value but not ρ
