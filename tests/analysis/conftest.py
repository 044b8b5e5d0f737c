"""Fixtures of the analysis tests: two real tiny runs made once per session, and headless Chromium."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from powder_codesign import ToolDesign
from powder_codesign.cli.search import search_demo
from powder_codesign.search import run_grid
from tests.search.conftest import small_demo
from tests.sim.conftest import _bed_cache  # noqa: F401  (settled beds cached once per session)

GRID_DESIGNS = ("grid-d0.7-w0.7-manual", "grid-d1.5-w0.7-manual")


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory) -> tuple[Path, dict]:
    """The demo's similarity-BOHB search (``powder-codesign demo``) cut to 2 episodes, with the report it writes."""
    out = tmp_path_factory.mktemp("demo") / "search"
    config = small_demo(eval_episodes=1, challengers=200, n_initial=4, min_trials=3)
    return out, search_demo(out, budget_episodes=2, config=config, compare_episodes=1)


@pytest.fixture(scope="session")
def grid_run(tmp_path_factory) -> Path:
    """A grid run of two designs, two seeds each, evaluated in both fidelities."""
    config = small_demo(eval_episodes=1, grid_budget=4, grid_seeds=2,
                     grid_fidelities=("low", "high"))
    out = tmp_path_factory.mktemp("grid") / "grid"
    run_grid(config, out, designs=[ToolDesign.preset(name) for name in GRID_DESIGNS], log=lambda m: None)
    return out


@pytest.fixture(scope="session")
def chromium() -> str:
    """The path of Debian's ``chromium``, installed with apt-get if absent (the test machines are root)."""
    path = shutil.which("chromium")
    if path is None:
        env = {"DEBIAN_FRONTEND": "noninteractive", "PATH": "/usr/sbin:/usr/bin:/sbin:/bin"}
        install = ["apt-get", "install", "-y", "-q", "chromium"]
        if subprocess.run(install, capture_output=True, timeout=900, env=env).returncode != 0:  # stale lists
            subprocess.run(["apt-get", "update", "-q"], check=True, capture_output=True, timeout=600, env=env)
            subprocess.run(install, check=True, capture_output=True, timeout=900, env=env)
        path = shutil.which("chromium")
    assert path is not None, "chromium: not found after 'apt-get install -y chromium'"
    return path
