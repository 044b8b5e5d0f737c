"""Reading run folders for the report: bad folders, partial runs, the exploration curve; the KPCA map."""

from __future__ import annotations

import json

import numpy as np
import pytest

from powder_codesign import ToolDesign
from powder_codesign.analysis import kpca, load_run
from powder_codesign.search import Registry
from powder_codesign.search.run import prepare_run
from tests.analysis.handmade import add, search_folder
from tests.search.conftest import small_demo


def test_a_folder_that_is_not_a_run_is_refused_with_what_is_allowed(tmp_path):
    with pytest.raises(ValueError, match=r"run_dir: '.*nope' is not a folder"):
        load_run(tmp_path / "nope")
    with pytest.raises(ValueError, match=r"is not a run folder \(it has no run.json\); give a folder made by"):
        load_run(tmp_path)
    with pytest.raises(ValueError, match=r"^compare: '.*' is not a run folder"):
        load_run(tmp_path, name="compare")
    (tmp_path / "run.json").write_text('{"job": "train"}')
    with pytest.raises(ValueError, match="job 'train' is not one of grid, search"):
        load_run(tmp_path)
    (tmp_path / "run.json").write_text("{")
    with pytest.raises(ValueError, match=r"run\.json: not readable as JSON"):
        load_run(tmp_path)


def test_a_run_that_has_only_started_is_partial(tmp_path):
    search_folder(tmp_path)
    run = load_run(tmp_path)
    assert run.records == [] and run.summary is None
    assert any("no trials.jsonl yet" in p for p in run.partial) and any("no summary.json" in p for p in run.partial)


def test_a_torn_last_line_is_reported_and_left_alone(tmp_path):
    reg = search_folder(tmp_path)
    add(reg, "standard", 1, [1.0])
    with open(reg.path, "ab") as fh:
        fh.write(b'{"index": 1, "kind": "tr')
    before = reg.path.read_bytes()
    run = load_run(tmp_path)
    assert len(run.records) == 1 and reg.path.read_bytes() == before
    assert any("torn line (24 bytes, ignored)" in p for p in run.partial)


def test_a_summary_behind_the_records_marks_a_resumed_run_in_progress(tmp_path):
    reg = search_folder(tmp_path)
    add(reg, "standard", 1, [1.0])
    (tmp_path / "summary.json").write_text(json.dumps({"trials": 1}))
    assert load_run(tmp_path).partial == []
    add(reg, "config-2", 1, [2.0])
    assert load_run(tmp_path).partial == ["summary.json counts 1 trials but trials.jsonl holds 2: a resumed run is "
                                          "in progress or was interrupted"]


def test_a_grid_run_with_designs_to_go_is_partial(tmp_path):
    names = [ToolDesign.preset("standard").key, ToolDesign.preset("config-2").key]
    prepare_run(tmp_path, small_demo(), "grid", False, extra={"designs": names})
    add(Registry(tmp_path), "standard", 9, [1.0], [1.5], kind="grid")
    (tmp_path / "results.json").write_text(json.dumps({"results": [{}]}))
    run = load_run(tmp_path)
    assert run.partial == ["1 of 2 grid designs have finished"] and run.fidelities == ("low", "high")


def test_the_exploration_curve_comes_from_the_records_when_progress_csv_is_behind(tmp_path):
    reg = search_folder(tmp_path)
    add(reg, "grid-d0.7-w0.7-none", 3000, [1.0], kind="warmstart")  # not a trial: not counted
    for name, budget in (("standard", 1), ("config-2", 1), ("standard", 3)):
        add(reg, name, budget, [1.0, 2.0])
    (tmp_path / "progress.csv").write_text("trial,key,budget,episodes,episodes_spent,unique_configurations,error_mg,"
                                           "best_error_mg,warm_start\n1,x,1,2,2,1,1.5,1.5,\n")
    points = load_run(tmp_path).progress()
    assert [(p.trial, p.episodes_spent, p.unique_configurations) for p in points] == [(1, 2, 1), (2, 4, 2), (3, 10, 2)]
    assert points[-1].best_error_mg == pytest.approx(1.5)


def test_kpca_puts_identical_designs_on_one_point_and_needs_two_designs():
    designs = [ToolDesign.preset(n) for n in ("standard", "config-2", "standard", "simbohb-b")]
    emb = kpca(designs)
    assert emb.points.shape == (4, 2) and np.allclose(emb.points[0], emb.points[2])
    assert not np.allclose(emb.points[0], emb.points[1])
    assert 0 < emb.explained[1] <= emb.explained[0] and sum(emb.explained) <= 1 + 1e-9
    with pytest.raises(ValueError, match="designs: 1 given; a kernel PCA needs at least 2"):
        kpca(designs[:1])
