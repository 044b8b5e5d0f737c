"""``powder-codesign simulate`` through the real entry point (a subprocess), on small loads."""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

# two maximal feasible steps (3°, 3 mm: a larger incline is beyond the arm's limits, SPEC §2.2)
SMALL = ["--friction", "0.1", "--particles", "250", "--actions", "3,3;3,3", "--frames-per-step", "2"]


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    return {**os.environ, "POWDER_CODESIGN_CACHE": str(tmp_path_factory.mktemp("cache"))}


def run(env, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powder_codesign.cli.main", "simulate", *args],
                          capture_output=True, text=True, env=env, timeout=300)


def test_json_prints_one_object_and_writes_its_files(env, tmp_path):
    proc = run(env, *SMALL, "--out", str(tmp_path), "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["n_particles"] == 250 and result["material"] is None and len(result["steps"]) == 2
    assert result["dispensed_mg"] == result["steps"][-1]["dispensed_mg"]
    assert set(result["files"]) == {"gif", "csv", "png", "json"}
    with Image.open(result["files"]["gif"]) as gif:
        assert gif.n_frames == result["instants"]
    with open(result["files"]["csv"]) as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == result["instants"]
    ends = [r for r in rows if r["phase"] == "end"]
    assert [float(r["dispensed_mg"]) for r in ends] == pytest.approx([s["dispensed_mg"] for s in result["steps"]])
    assert Path(result["files"]["png"]).read_bytes()[:4] == b"\x89PNG"
    assert json.loads((tmp_path / "summary.json").read_text())["steps"] == result["steps"]
    assert "step 2/2" in proc.stderr  # progress on stderr, stdout stays one JSON object
    # what the motion demanded (SPEC §2.2): two 3° inclines in 0.2 s and 3 mm shakes in 0.05 s each way,
    # cycloidal: peak acceleration 2π·d/T², jerk 4π²·d/T³
    assert result["peak_acceleration_m_s2"] == pytest.approx(2 * math.pi * 0.003 / 0.05**2)
    assert result["peak_jerk_m_s3"] == pytest.approx(4 * math.pi**2 * 0.003 / 0.05**3)
    assert result["peak_angular_acceleration_rad_s2"] == pytest.approx(2 * math.pi * math.radians(3.0) / 0.2**2)


def test_no_gif_skips_the_animation(env, tmp_path):
    proc = run(env, *SMALL, "--no-gif", "--fidelity", "high", "--out", str(tmp_path), "--json")
    assert proc.returncode == 0, proc.stderr
    assert "gif" not in json.loads(proc.stdout)["files"]
    assert not (tmp_path / "rollout.gif").exists() and (tmp_path / "mass.csv").exists()


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--actions", "3,x"], "actions[0]"),
        (["--actions", "3,9"], "shake 9 mm is outside [0, 3] mm"),
        (["--fidelity", "mid"], "'mid'"),
        (["--cohesion", "2"], "'--cohesion': 2.0 must be a finite number in [0, 1]"),
        (["--friction", "0.1", "--material", "sand"], "at most one of --material and --friction"),
        (["--friction", "0.1", "--particles", "0"], "--particles"),
        (["--friction", "0.1", "--depth", "2"], "depth_scale: 2.0"),
        (["--material", "sand", "--library", "{tmp}/missing.json"], "--friction/--cohesion"),
    ],
)
def test_bad_arguments_give_one_line_and_exit_code_2(env, tmp_path, args, fragment):
    proc = run(env, *[a.format(tmp=tmp_path) for a in args], "--out", str(tmp_path))
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr


def test_actions_beyond_the_arms_limits_are_refused_before_simulating(env, tmp_path):
    proc = run(env, "--friction", "0.1", "--particles", "100", "--actions", "3,3;10,3", "--out", str(tmp_path))
    assert proc.returncode == 2 and proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "incline" in lines[0] and "10" in lines[0], proc.stderr
