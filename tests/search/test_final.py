"""The final protocol (SPEC §5.5) on a tiny real search: more seeds, the standard tool trained alike, the same
episodes for both, a paired test per powder, the chosen STL beside its best seed's ONNX policy, in the report."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from powder_codesign.env.task import TaskConfig
from powder_codesign.search import run_search
from powder_codesign.search.final import final_protocol, paired_test

TWO = TaskConfig(load_mg=(6.0, 8.0), target_mg=2.0, materials=("salt", "sand"))


def test_paired_test_is_scipys_paired_t_test_and_undefined_without_spread():
    a, b = [1.0, 2.0, 4.0, 3.5], [1.5, 2.2, 5.0, 3.0]
    t = stats.ttest_rel(a, b)
    assert paired_test(a, b) == {"n": 4, "mean_difference_mg": pytest.approx(-0.3), "t": pytest.approx(t.statistic),
                                 "p_value": pytest.approx(t.pvalue)}
    assert paired_test([1.0, 2.0], [0.5, 1.5])["p_value"] is None  # every difference the same


def test_the_final_protocol_on_a_tiny_search(tmp_path, tiny):
    config = replace(tiny, total_episodes=4, n_initial=3, task=TWO)
    run_search(config, tmp_path, log=lambda m: None)
    lines: list[str] = []
    result = final_protocol(tmp_path, config, top=2, more_seeds=1, episodes_per_material=1, fidelity="low",
                            log=lines.append)
    assert result["settings"]["seeds"] == [0, 1] and len(result["designs"]) == 2
    for d in result["designs"]:
        assert d["seeds"] == [0, 1] and set(d["per_material"]) == {"salt", "sand"}
        assert d["error_mg"] == pytest.approx(np.mean(list(d["per_seed_mg"].values())))
        assert d["change"] == pytest.approx(d["error_mg"] / d["standard_mg"] - 1)
    # the test pairs each design episode with the standard tool's episode of the same seed and powder
    best = result["designs"][0]
    folder = tmp_path / "final" / "evaluations"
    mine = {s: json.loads((folder / best["key"] / f"b{best['budget']}-seed-{s}.json").read_text())["errors"]
            for s in (0, 1)}
    standard_key = "d1.00-w1.00-s00000000000000"
    theirs = {s: json.loads((folder / standard_key / f"b{best['budget']}-seed-{s}.json").read_text())["errors"]
              for s in (0, 1)}
    a = [e for s in (0, 1) for m in ("salt", "sand") for e in mine[s][m]]
    b = [e for s in (0, 1) for m in ("salt", "sand") for e in theirs[s][m]]
    assert best["test"] == paired_test(a, b) and best["test"]["n"] == 4
    assert best["per_material"]["salt"]["n"] == 2
    # the standard tool was trained for every seed, the designs for the one more seed
    assert (tmp_path / "final" / f"b{best['budget']}" / standard_key / "seed-1" / "checkpoint.json").exists()
    assert (tmp_path / "final" / best["key"] / "seed-1" / "checkpoint.json").exists()
    chosen = result["chosen"]
    assert chosen["key"] == min(result["designs"], key=lambda d: d["error_mg"])["key"]
    assert (tmp_path / "final" / "chosen" / f"{chosen['key']}.stl").stat().st_size > 0
    assert (tmp_path / "final" / "chosen" / f"{chosen['key']}-seed-{chosen['seed']}.onnx").stat().st_size > 0
    assert json.loads((tmp_path / "final.json").read_text())["chosen"] == chosen
    # run again: every evaluation is reused, nothing trained or evaluated again
    lines.clear()
    again = final_protocol(tmp_path, config, top=2, more_seeds=1, episodes_per_material=1, fidelity="low",
                           log=lines.append)
    assert again["designs"] == result["designs"] and not [line for line in lines if re.search(r" seed \d+: ", line)]
    from powder_codesign.analysis import report

    summary = report(tmp_path, animation=False, best=1, log=lambda m: None)
    assert summary["final"]["chosen"] == chosen["key"] and "The final protocol" in Path(summary["html"]).read_text()
