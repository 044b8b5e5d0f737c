"""The anchor-based ranking on hand-made cases whose t-test outcomes are known."""

from __future__ import annotations

import math

import pytest
from scipy import stats

from powder_codesign.analysis import anchor_ranking
from powder_codesign.analysis.ranking import worse_than

# Means 1.0, 1.1, 1.2, 1.3 mg, each with sample standard deviation 0.1 over 3 seeds. Student's t of two
# neighbours is 0.1 / (0.1·√(2/3)) = 1.22, of designs two apart 2.45; the one-tailed 95 % critical value
# with 4 degrees of freedom is 2.13.
A, B, C, D = [1.0, 1.1, 0.9], [1.1, 1.2, 1.0], [1.2, 1.3, 1.1], [1.3, 1.4, 1.2]
T_CRIT = stats.t.ppf(0.95, 4)


def student_t(x: list[float], y: list[float]) -> float:
    n, m = len(x), len(y)
    mx, my = sum(x) / n, sum(y) / m
    pooled = (sum((v - mx) ** 2 for v in x) + sum((v - my) ** 2 for v in y)) / (n + m - 2)
    return (mx - my) / math.sqrt(pooled * (1 / n + 1 / m))


def test_the_hand_made_cases_are_on_the_side_of_the_critical_value_they_are_meant_to_be():
    assert student_t(B, A) == pytest.approx(1.2247, abs=1e-4) and student_t(B, A) < T_CRIT
    assert student_t(C, A) == pytest.approx(2.4495, abs=1e-4) and student_t(C, A) > T_CRIT
    assert student_t(D, C) < T_CRIT < student_t(D, A)


def test_a_design_not_significantly_worse_shares_the_anchors_rank_a_worse_one_is_the_next_anchor():
    rows = anchor_ranking({"d": D, "b": B, "a": A, "c": C})  # any input order: sorted by mean
    assert [r.key for r in rows] == ["a", "b", "c", "d"]
    assert [r.rank for r in rows] == [1, 1, 2, 2]
    assert [r.anchor for r in rows] == ["a", "a", "c", "c"]  # d is compared with the anchor c, not with b
    assert [r.is_anchor for r in rows] == [True, False, True, False]
    assert [r.test for r in rows] == ["anchor", "t-test", "t-test", "t-test"]
    # the p-values are Student's one-tailed ones against the anchor
    assert rows[1].p_value == pytest.approx(stats.t.sf(student_t(B, A), 4))
    assert rows[2].p_value == pytest.approx(stats.t.sf(student_t(C, A), 4))
    assert rows[3].p_value == pytest.approx(stats.t.sf(student_t(D, C), 4))
    assert rows[2].p_value < 0.05 < min(rows[1].p_value, rows[3].p_value)
    assert rows[0].mean_mg == pytest.approx(1.0) and rows[0].std_mg == pytest.approx(0.1) and rows[0].n == 3


def test_ties_share_a_rank_and_keep_their_order():
    rows = anchor_ranking({"x": [2.0, 2.2, 1.8], "y": [1.8, 2.0, 2.2], "z": [5.0, 5.1, 4.9]})
    assert [(r.key, r.rank) for r in rows] == [("x", 1), ("y", 1), ("z", 2)]
    assert rows[1].p_value == pytest.approx(0.5)


def test_a_chain_of_significantly_worse_designs_gets_one_rank_each():
    rows = anchor_ranking({f"k{i}": [i + 0.0, i + 0.1, i - 0.1] for i in range(1, 5)})
    assert [r.rank for r in rows] == [1, 2, 3, 4] and all(r.is_anchor for r in rows)


def test_cases_without_a_t_test_say_how_they_were_decided():
    assert worse_than([2.0, 2.0], [1.0, 1.0]) == (True, None, "zero variance")
    assert worse_than([1.0, 1.0], [1.0, 1.0]) == (False, None, "zero variance")
    assert worse_than([1.5], [1.0, 1.2]) == (True, None, "one seed")
    rows = anchor_ranking({"a": [1.0], "b": [1.0], "c": [1.4]})
    assert [(r.rank, r.test) for r in rows] == [(1, "anchor"), (1, "one seed"), (2, "one seed")]


def test_bad_scores_are_refused_naming_the_design():
    with pytest.raises(ValueError, match=r"scores\['b'\]: \[\] must be one or more finite errors"):
        anchor_ranking({"a": [1.0], "b": []})
    with pytest.raises(ValueError, match=r"scores\['a'\]: \[nan\]"):
        anchor_ranking({"a": [float("nan")]})


def test_the_test_is_students_with_pooled_variance_not_welchs():
    # a noisy design with two seeds against a steady anchor with six: Student's test (pooled variance)
    # finds it worse (p ≈ 0.005); Welch's would not (p ≈ 0.17)
    anchor, noisy = [0.5, 0.55, 0.6, 0.5, 0.55, 0.6], [1.0, 2.2]
    worse, p, how = worse_than(noisy, anchor)
    assert worse and how == "t-test" and p == pytest.approx(stats.t.sf(student_t(noisy, anchor), 6))
    assert stats.ttest_ind(noisy, anchor, equal_var=False, alternative="greater").pvalue > 0.05
