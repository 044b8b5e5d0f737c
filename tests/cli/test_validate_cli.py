"""``powder-codesign validate`` in this process, at tiny sizes: two or three designs, one powder, one episode
per powder, a 2 mg target from a 6–8 mg load (a test size only: the shipped table was weighed at 15 mg)."""

from __future__ import annotations

import csv
import json

import pytest

from powder_codesign import ToolDesign
from powder_codesign.analysis.validation import ValidationResult
from tests.conftest import fresh_bed_cache
from tests.hardening.conftest import TINY, cli_run, one_line_error

SMALL = ["--episodes-per-material", "1", "--target-mg", "2", "--load-mg", "6,8"]
STANDARD = ToolDesign.preset("standard").key


@pytest.fixture(scope="module", autouse=True)
def _bed_cache(tmp_path_factory):
    yield from fresh_bed_cache(tmp_path_factory)


def test_the_shipped_table_with_the_baseline_writes_the_files_and_one_json_object(capsys, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = cli_run(capsys, "validate", "--designs", "standard,config-2,config-6", "--materials", "salt",
                                *SMALL, "--out", out, "--json")
    assert code == 0, err
    summary = json.loads(stdout)
    assert [r["design"] for r in summary["rows"]] == ["standard", "config-2", "config-6"]
    assert summary["controller"] == "baseline" and summary["fidelity"] == "high"
    assert summary["overall"]["n"] == 3 and summary["per_material"]["salt"]["n"] == 3
    assert summary["rows"][2]["no_dose"] and summary["rows"][2]["bench_mg"] == 15.0  # Config 6 dispensed nothing
    assert "the bench weighed 15 mg and the twin 2 mg" in summary["notes"][0]
    assert sorted(p.name for p in out.iterdir()) == ["validation.csv", "validation.json", "validation.md",
                                                     "validation.png"]
    assert ValidationResult.from_dict(json.loads((out / "validation.json").read_text())).to_dict() == \
        {k: v for k, v in summary.items() if k not in ("controller", "out")}
    assert len(list(csv.DictReader((out / "validation.csv").open()))) == 3
    assert (out / "validation.png").read_bytes().startswith(b"\x89PNG")
    assert "| overall (mean over salt) | 3 |" in (out / "validation.md").read_text()


def test_a_user_csv_by_key_and_by_parameters_prints_the_summary(capsys, tmp_path):
    own = ToolDesign(1.2, 0.9, (0,) * 14)
    table = tmp_path / "bench.csv"
    table.write_text("design,depth,width,spikes,material,error_mg\n"
                     f"{own.key},,,,salt,1.2\n"
                     ",1.1,0.7,0 0 0 1 1 1 1 1 1 1 1 0 0 0,salt,0.8\n")
    code, stdout, err = cli_run(capsys, "validate", "--table", table, *SMALL, "--out", tmp_path / "out")
    assert code == 0, err
    assert stdout.startswith(f"2 designs against {table} (baseline, high fidelity, 1 episode(s) per powder")
    assert "overall (salt)" in stdout and "[2 points; at least 3 are needed]" in stdout and "note:" not in stdout
    rows = json.loads((tmp_path / "out" / "validation.json").read_text())["rows"]
    assert [r["key"] for r in rows] == [own.key, ToolDesign.preset("config-2").key]


def test_tuned_gains_come_from_tune_baseline_files_and_a_missing_one_names_the_command(capsys, tmp_path):
    gains = tmp_path / "gains"
    code, _, err = cli_run(capsys, "tune-baseline", "--preset", "standard", "--candidates", "2",
                           "--episodes-per-material", "1", "--materials", "salt", "--target-mg", "2", "--load-mg",
                           "6,8", "--out", gains)
    assert code == 0, err
    code, _, err = cli_run(capsys, "validate", "--controller", "tuned", "--gains", gains, "--designs",
                           "standard,config-2", *SMALL)
    assert (f"--gains: {gains} has no tuning of config-2 (d1.10-w0.70-s00033333333000.json); make it with "
            f"'powder-codesign tune-baseline --preset config-2 --out {gains}'") in one_line_error(code, err)
    code, stdout, err = cli_run(capsys, "validate", "--controller", "tuned", "--gains", gains, "--designs",
                                "standard", "--materials", "salt", *SMALL, "--out", tmp_path / "out", "--json")
    assert code == 0, err
    summary = json.loads(stdout)
    assert summary["rows"][0]["controller"] == f"tuned baseline ({gains / STANDARD}.json)"
    assert summary["controller"] == f"tuned ({gains})"


def test_policies_are_each_designs_trained_runs_and_a_missing_design_names_train(capsys, tmp_path):
    runs = tmp_path / "runs"
    code, _, err = cli_run(capsys, "train", "--preset", "standard", "--episodes", "2", "--out", runs, *TINY)
    assert code == 0, err
    code, _, err = cli_run(capsys, "validate", "--controller", "policies", "--runs", runs, "--designs",
                           "standard,config-2", *SMALL)
    assert (f"--runs: {runs} has no training run of config-2 (d1.10-w0.70-s00033333333000/seed-<n>); train it "
            f"with 'powder-codesign train --preset config-2 --out {runs}'") in one_line_error(code, err)
    code, stdout, err = cli_run(capsys, "validate", "--controller", "policies", "--runs", runs, "--designs",
                                "standard", "--materials", "salt", *SMALL, "--out", tmp_path / "out", "--json")
    assert code == 0, err
    row = json.loads(stdout)["rows"][0]
    assert row["controller"] == f"policies ({runs / STANDARD}, seed 0)" and len(row["seed_means_mg"]) == 1


@pytest.mark.parametrize(("args", "message"), [
    (["--controller", "tuned"], "--controller tuned needs --gains DIR, and --gains belongs to it alone"),
    (["--gains", "."], "--controller tuned needs --gains DIR"),
    (["--controller", "policies"], "--controller policies needs --runs DIR"),
    (["--designs", "bohb-a"], "designs: 'bohb-a' not in the paper's Table I"),
    (["--materials", "gravel"], "materials: 'gravel' not in the paper's Table I"),
    (["--table", "nothing.csv"], "nothing.csv: not readable as a bench table"),
    (["--load-mg", "6"], "'6' must be 'LOW,HIGH' in mg"),
])
def test_bad_arguments_are_one_line_errors(capsys, args, message):
    code, _, err = cli_run(capsys, "validate", *args)
    assert message in one_line_error(code, err)
