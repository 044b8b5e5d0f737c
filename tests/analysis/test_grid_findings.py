"""The paper's grid findings, judged on grid records whose errors follow a known law."""

from __future__ import annotations

import pytest

from powder_codesign.analysis.grid_findings import grid_findings
from powder_codesign.morphology.presets import grid_designs
from powder_codesign.search.registry import TrialRecord

PENALTY = {"none": 0.5, "manual": 0.0, "full": 2.0}


def _records(error, seeds=2):
    """A record per grid design whose seeds score ``error(design, fidelity, seed)``."""
    out = []
    for i, design in enumerate(grid_designs()):
        scores = {f: [error(design, f, s) for s in range(seeds)] for f in ("low", "high")}
        out.append(TrialRecord(index=i, kind="grid", key=design.key, design=design.to_dict(), budget=5,
                               seeds=list(range(seeds)), episodes=[5] * seeds, total_episodes=[5] * seeds,
                               lineage="base", snapshot="policies/base", score=sum(scores["low"]) / seeds,
                               scores=scores))
    return out


def _spikes(design):
    mean = sum(design.spikes) / len(design.spikes)
    return "none" if mean == 0 else "full" if mean == 1 else "manual"


def paper_like(design, fidelity, seed):
    """Errors as the paper found them: full spikes worst, manual best, bigger bowls worse, high above low."""
    size = design.depth_scale * design.width_scale
    return (1.0 if fidelity == "low" else 1.5) * (1 + PENALTY[_spikes(design)] + size) + 0.01 * seed


def test_errors_that_follow_the_paper_reproduce_every_finding():
    findings = grid_findings(_records(paper_like))
    assert (findings.designs, findings.seeds, findings.budget) == (27, 2, 5)
    verdicts = findings.verdicts()
    assert len(verdicts) == 7 and all(v["reproduces"] for v in verdicts.values())
    high = findings.by_spikes["high"]
    assert high["full"] > high["none"] > high["manual"]
    assert findings.size["low"].by_depth == pytest.approx({"0.7": 2.608, "1.1": 3.048, "1.5": 3.488}, abs=0.01)
    assert findings.low_high.spearman == pytest.approx(1.0) and findings.best["high"] == "d0.70-w0.70-s00033333333000"
    assert "| all spikes worst (high) | 4.69 mg, the worst |" in findings.markdown()


def test_errors_against_the_paper_are_said_not_to_reproduce():
    def reversed_law(design, fidelity, seed):  # small bowls and full spikes best; the fidelities disagree
        value = -paper_like(design, "low", seed)
        return 10 + (value if fidelity == "low" else -value * (design.depth_scale != 1.1))

    verdicts = grid_findings(_records(reversed_law)).verdicts()
    assert not any(v["reproduces"] for k, v in verdicts.items() if "low)" in k)
    assert verdicts["manual spikes best (low)"]["ours"].endswith("the worst")
    assert not verdicts["low fidelity ranks as high does"]["reproduces"]


def test_unfinished_designs_are_left_out():
    records = _records(paper_like)
    records[0] = TrialRecord(**{**records[0].to_dict(), "status": "crashed", "score": None, "scores": {}})
    assert grid_findings(records).designs == 26
