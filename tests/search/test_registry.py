"""The registry: JSONL round trip, torn last lines, queries."""

from __future__ import annotations

import pytest

from powder_codesign import ToolDesign
from powder_codesign.search import Registry, TrialRecord


def record(i: int, design: ToolDesign, budget: int, score: float | None = 1.0, kind: str = "trial") -> TrialRecord:
    return TrialRecord(index=i, kind=kind, key=design.key, design=design.to_dict(), budget=budget, seeds=[0, 1],
                       episodes=[budget, budget], total_episodes=[budget, budget], lineage="scratch",
                       snapshot="policies/scratch", score=score, scores={"low": [score, score]})


def test_round_trip_and_queries(tmp_path):
    a, b = ToolDesign(), ToolDesign.preset("config-2")
    reg = Registry(tmp_path)
    reg.append(record(0, a, 1, 2.0))
    reg.append(record(1, b, 1, 1.5))
    reg.append(record(2, a, 3, 1.0))
    with pytest.raises(ValueError, match="index: 5 is not the next index 3"):
        reg.append(record(5, a, 9))
    again = Registry(tmp_path)
    assert [r.to_dict() for r in again] == [r.to_dict() for r in reg]
    assert again.find(a.key, 3).index == 2 and again.find(a.key, 9) is None
    assert again.latest_below(a.key, 9).budget == 3 and again.latest_below(b.key, 1) is None
    assert {r.key for r in again.trained_at(1)} == {a.key, b.key}
    assert again.episodes_spent() == 2 * (1 + 1 + 3) and again.unique_configurations() == 2
    assert [r.key for r in again.best()] == [a.key]  # the best at the highest budget reached


def test_a_torn_last_line_is_dropped_and_the_history_goes_on(tmp_path):
    reg = Registry(tmp_path)
    reg.append(record(0, ToolDesign(), 1))
    with open(reg.path, "a") as fh:
        fh.write('{"index": 1, "kind": "tri')  # killed in the middle of a write
    again = Registry(tmp_path)
    assert len(again) == 1
    again.append(record(1, ToolDesign(), 3))
    assert [r.budget for r in Registry(tmp_path)] == [1, 3]


def test_a_reader_that_does_not_repair_leaves_a_torn_line_in_place(tmp_path):
    reg = Registry(tmp_path)
    reg.append(record(0, ToolDesign(), 1))
    with open(reg.path, "a") as fh:
        fh.write('{"index": 1, "kind": "tri')
    before = reg.path.read_bytes()
    reader = Registry(tmp_path, repair=False)
    assert len(reader) == 1 and reader.torn_bytes == len('{"index": 1, "kind": "tri')
    assert reg.path.read_bytes() == before
    assert Registry(tmp_path).torn_bytes == reader.torn_bytes and len(reg.path.read_bytes()) < len(before)


def test_bad_records_are_refused(tmp_path):
    with pytest.raises(ValueError, match="kind: 'bohb' is not one of trial, grid, warmstart"):
        record(0, ToolDesign(), 1, kind="bohb")
    (tmp_path / Registry.FILENAME).write_text('{"index": 0}\n')
    with pytest.raises(ValueError, match="line 1 is not a trial record"):
        Registry(tmp_path)
