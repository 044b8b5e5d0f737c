"""The bench table and the agreement statistics of the validation (hand-made numbers; one tiny simulation)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from powder_codesign import ToolDesign
from powder_codesign.analysis.agreement import agreement
from powder_codesign.analysis.bench import BenchTable
from powder_codesign.analysis.validation import (
    ControllerChoice,
    ValidationResult,
    ValidationRow,
    baseline,
    policies,
    tuned,
    validate,
)
from powder_codesign.env.task import DEFAULT_TARGET_MG, TaskConfig
from powder_codesign.errors import InputError
from powder_codesign.morphology.presets import PRESETS
from powder_codesign.sim.materials import load_library
from powder_codesign.train import ScriptedController
from tests.conftest import random_designs

CONFIG_2 = PRESETS["config-2"]
#: A design that is no preset, given by its key in one row and by its parameters in another file.
OWN = ToolDesign(1.2, 0.9, (0, 0, 1 / 3, 2 / 3, 1, 1, 1, 1, 1, 1, 2 / 3, 1 / 3, 0, 0))
SMALL = TaskConfig(load_mg=(6.0, 8.0), target_mg=2.0)  # a test size only: the bench weighed 15 mg


def write(tmp_path, text: str, name: str = "bench.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


# ------------------------------------------------------------------------------------------ the tables
def test_the_shipped_table_is_table_i_ten_designs_by_seven_powders():
    table = BenchTable.shipped()
    assert list(table.designs.values()) == ["standard", *(f"config-{i}" for i in range(1, 10))]
    assert set(table.materials) == set(load_library()) and len(table.materials) == 7
    assert len(table.rows) == 70 and all(len(table.materials_of(k)) == 7 for k in table.designs)
    assert table.target_mg == DEFAULT_TARGET_MG
    assert table.designs[CONFIG_2.key] == "config-2"
    assert table.measurement(CONFIG_2.key, "sand").error_mg == pytest.approx(0.67)
    no_dose = {(r.label, r.material) for r in table.rows if r.no_dose}
    assert ("config-1", "semolina") in no_dose and ("config-6", "flour") in no_dose and len(no_dose) == 7
    assert all(r.error_mg == DEFAULT_TARGET_MG for r in table.rows if r.no_dose)  # the whole target


def test_the_searched_designs_table_holds_the_papers_tables_ii_to_iv():
    # configs/bench/paper_bohb_designs.csv: each design's in-distribution mean is the "real-world error" its
    # table reports, within 0.04 mg (the paper's own figures differ by up to 0.03 mg: bohb-a's per-powder
    # errors average 1.34 against its 1.31), and bohb-b carries Table IV's out-of-distribution rows
    table = BenchTable.read(Path(__file__).parents[2] / "configs" / "bench" / "paper_bohb_designs.csv")
    assert list(table.designs.values()) == ["bohb-a", "bohb-b", "bohb-c", "simbohb-a", "simbohb-c"]
    assert all(PRESETS[name].key == key for key, name in table.designs.items())
    reported = {"bohb-a": 1.31, "bohb-b": 0.91, "bohb-c": 1.10, "simbohb-a": 0.91, "simbohb-c": 1.05}
    for key, name in table.designs.items():
        iid = [table.measurement(key, m).error_mg for m in ("sand", "sugar", "salt", "semolina")]
        assert np.mean(iid) == pytest.approx(reported[name], abs=0.04), name
    assert table.measurement(PRESETS["bohb-b"].key, "flour").error_mg == pytest.approx(7.69)
    assert len(table.rows) == 23 and not any(r.no_dose for r in table.rows)


@pytest.mark.parametrize("design", [*PRESETS.values(), *random_designs(20)])
def test_a_design_key_rebuilds_its_design(design):
    assert ToolDesign.from_key(design.key) == design


def test_a_user_csv_by_name_key_or_parameters_round_trips(tmp_path):
    path = write(tmp_path, "# my bench, 15 mg\n"
                           "design,depth,width,spikes,material,error_mg,sd_mg,no_dose\n"
                           "Config-2,,,,salt,1.5,0.5,0\n"
                           f"{OWN.key},,,,salt,2.25,,\n"
                           "\n"
                           ",1.1,1.1,00000000000000,salt,15,0,1\n"
                           ",0.8,1.3,0 0 1/3 0.66 1 1 1 1 1 1 0.66 0.33 0 0,sand,3,1,0\n")
    table = BenchTable.read(path)
    assert [r.label for r in table.rows] == ["config-2", OWN.key, PRESETS["config-9"].key,
                                             ToolDesign(0.8, 1.3, OWN.spikes).key]
    assert table.rows[1].design == OWN and table.rows[1].sd_mg is None and not table.rows[1].no_dose
    assert table.rows[2].no_dose and table.rows[2].error_mg == 15.0
    assert table.materials == ("salt", "sand") and table.target_mg is None
    again = BenchTable.read(write(tmp_path, table.csv_text(), "again.csv"))
    assert again.rows == table.rows
    shipped = BenchTable.shipped()
    assert BenchTable.parse(shipped.csv_text(), "copy").rows == shipped.rows


@pytest.mark.parametrize(("text", "message"), [
    ("design,material,error_mg\nstandard,gravel,1\n",
     "line 2: material: 'gravel' is not in the material library; choose one of sand, salt, sugar, semolina"),
    ("design,material,error_mg\nstandard,salt,one\n", "line 2: error_mg: 'one' is not a number ≥ 0 (mg)"),
    ("design,material,error_mg\nstandard,salt,-1\n", "line 2: error_mg: '-1' is not a number ≥ 0"),
    ("design,material,error_mg,sd_mg\nstandard,salt,1,nan\n", "line 2: sd_mg: 'nan' is not a number ≥ 0"),
    ("design,material\nstandard,salt\n", "line 1: missing column(s) error_mg; the columns are design, depth"),
    ("material,error_mg,depth\nsalt,1,1.0\n", "missing column(s) design (or depth, width, spikes)"),
    ("design,material,error_mg,comment\n", "line 1: header 'design,material,error_mg,comment': unknown column(s) "
                                           "'comment'"),
    ("# only a comment\n", "no header line"),
    ("design,material,error_mg\n", "a header but no measurements"),
    ("design,material,error_mg\nstandard,salt,1\nd1.00-w1.00-s00000000000000,salt,2\n",
     "line 3: (d1.00-w1.00-s00000000000000, salt) is measured again (first on line 2)"),
    ("design,material,error_mg\nspoon,salt,1\n", "line 2: design: 'spoon' is neither a named design (standard,"),
    ("design,material,error_mg\nd1.00-w1.00-s0000,salt,1\n",
     "line 2: design: key: 'd1.00-w1.00-s0000' is not a design key"),
    ("design,material,error_mg\nstandard,salt,1,2\n", "line 2: 4 cells where the header has 3"),
    ("design,depth,width,spikes,material,error_mg\nstandard,1,1,00000000000000,salt,1\n",
     "line 2: design 'standard' and depth, width, spikes both given"),
    ("design,depth,width,spikes,material,error_mg\n,1,,00000000000000,salt,1\n", "line 2: no design"),
    ("depth,width,spikes,material,error_mg\n1,1,00000000000004,salt,1\n",
     "line 2: spikes[13]: 1.3333333333333333 is not a spike level"),
    ("depth,width,spikes,material,error_mg\n2,1,00000000000000,salt,1\n",
     "line 2: depth_scale: '2' is outside the allowed range [0.7, 1.5]"),
    ("design,material,error_mg,no_dose\nstandard,salt,1,maybe\n", "line 2: no_dose: 'maybe' must be 0 or 1"),
])
def test_a_bad_csv_is_an_error_naming_the_file_the_line_and_the_field(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(InputError) as caught:
        BenchTable.read(path)
    assert str(caught.value).startswith(str(path)) and message in str(caught.value)


def test_a_missing_file_and_a_bad_selection_are_errors(tmp_path):
    with pytest.raises(InputError, match=r"nothing\.csv: not readable as a bench table"):
        BenchTable.read(tmp_path / "nothing.csv")
    table = BenchTable.shipped()
    with pytest.raises(InputError, match=r"designs: 'bohb-a' not in the paper's Table I .*; choose from standard, "
                                         "config-1"):
        table.select(["standard", "bohb-a"])
    with pytest.raises(InputError, match=r"materials: 'gravel' not in .*; choose from sand, sugar, salt"):
        table.select(materials=["gravel"])
    assert table.select([CONFIG_2.key, "STANDARD"], ["salt"]).designs == {CONFIG_2.key: "config-2",
                                                                          PRESETS["standard"].key: "standard"}


# ------------------------------------------------------------------------------------------ the statistics
def rows(sim: dict[str, list[float]], bench: dict[str, list[float]]) -> tuple[ValidationRow, ...]:
    """Hand-made rows: per material, the i-th design ``design-i`` (an own key each) simulated and on the bench."""
    keys = [f"d1.00-w1.00-s{i:014d}" for i in range(4)]
    return tuple(ValidationRow(f"design-{i}", keys[i], m, b, None, False, s, 0.0, (s,), 1, "hand")
                 for m in sim for i, (s, b) in enumerate(zip(sim[m], bench[m])))


def test_perfect_agreement_is_one_reversed_is_minus_one_and_the_gap_has_the_twins_sign():
    same = agreement([1.0, 2.0, 3.0, 5.0], [0.5, 1.5, 2.5, 4.5])
    assert same.spearman == pytest.approx(1) and same.kendall == pytest.approx(1) and same.reason is None
    assert same.spearman_p is not None and same.kendall_p is not None
    assert same.mean_gap_mg == pytest.approx(0.5) and same.mean_abs_gap_mg == pytest.approx(0.5)  # twin worse
    reversed_ = agreement([3.0, 2.0, 1.0], [1.0, 2.0, 4.0])
    assert reversed_.spearman == pytest.approx(-1) and reversed_.kendall == pytest.approx(-1)
    assert reversed_.mean_gap_mg == pytest.approx(-1 / 3) and reversed_.mean_abs_gap_mg == pytest.approx(5 / 3)


def test_too_few_designs_or_a_constant_side_is_undefined_with_its_reason():
    two = agreement([1.0, 2.0], [1.0, 3.0])
    assert (two.spearman, two.kendall, two.spearman_p) == (None, None, None)
    assert two.reason == "2 points; at least 3 are needed" and two.mean_gap_mg == pytest.approx(-0.5)
    flat = agreement([2.0, 2.0, 2.0], [1.0, 2.0, 3.0])
    assert flat.spearman is None and "constant input" in flat.reason
    none = agreement([], [])
    assert none.n == 0 and none.mean_gap_mg is None and none.reason == "0 points; at least 3 are needed"


def test_a_result_agrees_per_powder_and_overall_on_the_common_powders():
    made = rows({"sand": [1.0, 2.0, 3.0, 4.0], "salt": [4.0, 3.0, 2.0]},
                {"sand": [1.5, 2.5, 3.5, 4.5], "salt": [1.0, 2.0, 3.0]})
    result = ValidationResult(made, "high", 1, 0, SMALL.to_dict(), "hand-made")
    assert result.materials == ("sand", "salt")
    assert result.per_material["sand"].spearman == pytest.approx(1)
    assert result.per_material["salt"].kendall == pytest.approx(-1)
    assert result.per_material["salt"].mean_gap_mg == pytest.approx(1.0)
    # design-3 has no salt: the overall comparison is on sand, the one powder every design was measured with
    assert result.common_materials == ("sand",)
    assert result.overall.n == 4 and result.overall.spearman == pytest.approx(1)
    assert result.per_design()["design-0"] == {"sim_mg": 1.0, "bench_mg": 1.5}
    data = json.loads(json.dumps(result.to_dict()))
    assert ValidationResult.from_dict(data) == result
    assert data["overall"]["mean_gap_mg"] == pytest.approx(-0.5)
    text = result.markdown()
    assert "| overall (mean over sand) | 4 | 1.00" in text and "| salt | 3 | -1.00" in text
    header, *lines = result.csv_text().splitlines()
    assert header.startswith("design,key,material,bench_mg") and len(lines) == 7
    assert result.figure_png().startswith(b"\x89PNG")


def test_the_gap_and_the_failures_are_counted_from_the_cells():
    # bench: two failures (14, 12 mg) and two good cells (1, 2 mg); the twin fails one of each
    made = rows({"sand": [6.0, 4.0, 7.0, 1.0]}, {"sand": [14.0, 12.0, 1.0, 2.0]})
    result = ValidationResult(made)
    gap = result.abs_gap()
    assert gap["mean_mg"] == pytest.approx((8 + 8 + 6 + 1) / 4)
    assert gap["sd_mg"] == pytest.approx(float(np.std([8, 8, 6, 1], ddof=1)))
    assert (gap["paper_mean_mg"], gap["paper_sd_mg"]) == (1.78, 1.94)
    fails = result.failures()
    assert [c["bench_mg"] for c in fails["bench_failures"]] == [14.0, 12.0]
    assert fails["caught"] == 1 and [c["twin_fails"] for c in fails["bench_failures"]] == [True, False]
    assert [c["sim_mg"] for c in fails["false_failures"]] == [7.0] and fails["bench_good_cells"] == 2
    text = result.markdown()
    assert "1 of 2 fail in the twin" in text and "1 of the bench's 2 cells under 3 mg fail" in text
    assert "5.75 ±" in text and "1.78 ± 1.94" in text
    assert json.loads(json.dumps(result.to_dict()))["failures"]["caught"] == 1


def test_without_a_common_powder_the_overall_agreement_says_why():
    made = rows({"sand": [1.0, 2.0]}, {"sand": [1.0, 2.0]})
    made = (made[0], dataclasses.replace(made[1], material="salt"))
    overall = ValidationResult(made).overall
    assert overall.n == 0 and overall.spearman is None and overall.reason == "no powder was measured with every design"
    assert "undefined (no powder was measured with every design)" in ValidationResult(made).markdown()


# ------------------------------------------------------------------------------------------ controllers
def test_every_design_needs_a_controller_and_the_folders_name_the_command_that_makes_them(tmp_path):
    table = BenchTable.shipped().select(["standard", "config-2"], ["salt"])
    with pytest.raises(InputError, match="controllers: no controller for config-2 of the paper's Table I"):
        validate(table, {PRESETS["standard"].key: ScriptedController()})
    with pytest.raises(InputError, match=rf"gains: {tmp_path} has no tuning of standard "
                                         rf"\(d1.00-w1.00-s00000000000000.json\); make it with 'powder-codesign "
                                         rf"tune-baseline --preset standard --out {tmp_path}'"):
        tuned(table, tmp_path)
    own = BenchTable.read(write(tmp_path, f"design,material,error_mg\n{OWN.key},salt,1\n"))
    with pytest.raises(InputError, match=rf"runs: {tmp_path} has no training run of {OWN.key} .*; train it with "
                                         r"'powder-codesign train --depth 1.2 --width 0.9 --spikes "
                                         r"0,0,1/3,2/3,1,1,1,1,1,1,2/3,1/3,0,0 --out"):
        policies(own, tmp_path)
    with pytest.raises(InputError, match="is not a folder of training runs"):
        policies(table, tmp_path / "none")
    assert {c.label for c in baseline(table).values()} == {"baseline"}


def test_validate_runs_each_seed_of_each_design_and_means_over_them():
    """Two tiny designs, one powder, one episode per seed: the twin's error is the mean over the seeds."""
    table = BenchTable.shipped().select(["standard", "config-2"], ["salt"])
    seeds = ControllerChoice("two gains", (ScriptedController, lambda: ScriptedController(hold_fraction=0.9)))
    calls = []
    result = validate(table, {PRESETS["standard"].key: ScriptedController(), CONFIG_2.key: seeds},
                      episodes_per_material=1, task=SMALL, progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 3), (2, 3), (3, 3)]
    standard, config_2 = result.rows
    assert (standard.design, standard.controller, len(standard.seed_means_mg)) == ("standard", "ScriptedController", 1)
    assert config_2.controller == "two gains" and len(config_2.seed_means_mg) == 2
    assert config_2.sim_mg == pytest.approx(sum(config_2.seed_means_mg) / 2)
    assert all(0 <= r.sim_mg <= 2.0 and math.isfinite(r.sim_sd_mg) for r in result.rows)
    assert result.fidelity == "high" and result.task["target_mg"] == [2.0, 2.0] and result.task["materials"] == ["salt"]
    assert result.bench_target_mg == DEFAULT_TARGET_MG and "bench weighed 15 mg and the twin 2 mg" in result.notes[0]
    assert result.overall.reason == "2 points; at least 3 are needed"
