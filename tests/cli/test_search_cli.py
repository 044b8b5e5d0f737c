"""``powder-codesign grid`` and ``search`` through the real entry point."""

from __future__ import annotations

import json
import os
import subprocess
import sys

from tests.search.conftest import SMALL_DEMO_YAML


def run(*args: str, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powder_codesign.cli.main", *args], capture_output=True,
                          text=True, timeout=600, env=env)


def test_bad_options_fail_in_one_line(tmp_path):
    out, grid = str(tmp_path / "s"), str(tmp_path / "g")
    workers = "'--workers': 0 must be an integer in [1, 1024]"
    for args, message in [(("search", "--workers", "0", "--out", out), workers),
                          (("search", "--scheduler", "tcp://127.0.0.1:9", "--out", out),
                           "scheduler: 'tcp://127.0.0.1:9' is unreachable (Connection refused)"),
                          (("search", "--settings", "fast"), "'fast' is not one of"),
                          (("grid", "--designs", "nope", "--out", grid), "preset: 'nope'"),
                          (("grid", "--workers", "2", "--scheduler", "tcp://127.0.0.1:9", "--out", grid),
                           "workers: 2 with a scheduler"),
                          (("grid", "--workers", "0", "--out", grid), workers)]:
        proc = run(*args)
        assert proc.returncode == 2, proc.stderr
        assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not (tmp_path / "s").exists() and not (tmp_path / "g").exists()  # nothing was started


def test_grid_and_search_with_a_settings_file(tmp_path):
    env = dict(os.environ, POWDER_CODESIGN_CACHE=str(tmp_path / "cache"))
    settings = tmp_path / "tiny.yaml"
    settings.write_text(SMALL_DEMO_YAML + "eval_episodes: 1\ngrid_budget: 1\nn_initial: 2\nchallengers: 100\n")
    proc = run("grid", "--config", str(settings), "--designs", "standard", "--out", str(tmp_path / "grid"), "--json",
               env=env)
    assert proc.returncode == 0, proc.stderr
    grid = json.loads(proc.stdout)
    assert grid["designs"] == 1 and grid["best"] == "d1.00-w1.00-s00000000000000"
    proc = run("search", "--config", str(settings), "--budget-episodes", "2", "--out", str(tmp_path / "s"), "--json",
               env=env)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["episodes_spent"] <= 2 and summary["similarity"] is True
    assert "search: stopped (episode budget" in proc.stderr
    proc = run("search", "--config", str(settings), "--out", str(tmp_path / "s"))
    assert proc.returncode == 2 and "pass --resume" in proc.stderr
