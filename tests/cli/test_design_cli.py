"""``powder-codesign design …`` and ``demo`` through the real entry point (a subprocess)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh

from powder_codesign import ToolDesign


def run(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "powder_codesign.cli.main", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def test_show_json_prints_exactly_one_object():
    proc = run("design", "show", "--preset", "simbohb-b", "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    design = ToolDesign.preset("simbohb-b")
    assert info["key"] == design.key
    assert info["volume_mm3"] == pytest.approx(design.volume())
    assert info["capacity_mm3"] == pytest.approx(design.capacity())


def test_show_from_parameters_accepts_paper_spellings():
    proc = run(
        "design", "show", "--depth", "1.1", "--width", "0.7", "--spikes", "0,0,0,1,1,1,1,1,1,1,1,0,0,0", "--json"
    )
    assert json.loads(proc.stdout)["key"] == ToolDesign.preset("config-2").key
    proc = run("design", "show", "--spikes", "0.33,0.66,1/3,2/3,0,0,0,0,0,0,0,0,0,0", "--json")
    assert json.loads(proc.stdout)["design"]["spikes"][:4] == [1 / 3, 2 / 3, 1 / 3, 2 / 3]


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["design", "show", "--depth", "1.6"], "depth_scale: 1.6 is outside the allowed range [0.7, 1.5]"),
        (["design", "show", "--spikes", "0,1"], "exactly 14"),
        (["design", "show", "--spikes", "0.5" + ",0" * 13], "spikes[0]: 0.5"),
        (["design", "show", "--preset", "nope"], "preset: 'nope'"),
        (["design", "show", "--preset", "standard", "--depth", "1"], "cannot be combined"),
        (["design", "show", "--depth", "deep"], "deep"),
        (["design", "frobnicate"], "frobnicate"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_code_2(args, fragment):
    proc = run(*args)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_export_writes_stl_png_and_json(tmp_path):
    proc = run("design", "export", "--preset", "config-7", "--out", str(tmp_path), "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    mesh = trimesh.load(info["stl"])
    assert mesh.is_watertight
    assert Path(info["png"]).read_bytes()[:4] == b"\x89PNG"
    assert ToolDesign.from_json(Path(info["json"]).read_text()) == ToolDesign.preset("config-7")
    assert "exporting" in proc.stderr  # progress on stderr, stdout stays one JSON object


def test_help_explains_every_option():
    proc = run("design", "export", "--help")
    assert proc.returncode == 0
    for option in ("--preset", "--depth", "--width", "--spikes", "--out", "--layer-height", "--json"):
        assert option in proc.stdout


def test_demo_designs_exports_both_designs_and_their_similarity(tmp_path):
    proc = run("demo", "--designs", "--out", str(tmp_path), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert set(result["designs"]) == {"standard", "simbohb-b"}
    assert result["similarity"] == pytest.approx(0.75912, abs=1e-5)
    assert (tmp_path / "simbohb-b.stl").exists() and (tmp_path / "standard.png").exists()


@pytest.mark.slow  # about a minute on a quiet machine, three on a busy one (tests/analysis runs the same code small)
def test_demo_runs_the_search_and_prints_the_best_design_against_the_standard_tool(tmp_path):
    # the real demo settings (the shipped base policy, two Dask workers), cut to one trial of one episode
    proc = run("demo", "--out", str(tmp_path), "--budget-episodes", "1", "--compare-episodes", "1", "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["episodes_spent"] == 1 and result["similarity"] is True
    best = result["best"][0]
    trials = [json.loads(line) for line in (tmp_path / "search" / "trials.jsonl").read_text().splitlines()]
    assert best["error_mg"] == min(t["score"] for t in trials if t["kind"] == "trial")
    assert [t["base"] for t in trials] == ["d1.00-w1.00-s00000000000000"]  # it started from the shipped policy
    comparison = result["comparison"]
    assert comparison["best"]["key"] == best["key"] and comparison["standard"]["key"] == "d1.00-w1.00-s00000000000000"
    assert len(comparison["standard"]["errors"]["sand"]) == 1 and comparison["settings"]["fidelity"] == "high"
    assert Path(best["stl"]).exists() and Path(result["report"]).exists()
    assert "search" in proc.stderr  # progress goes to stderr
