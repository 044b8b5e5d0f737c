"""Fixtures of the hardening tests: one tiny trained run and its exported policy, made once per session."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from powder_codesign.cli.common import run_cli
from powder_codesign.cli.main import cli
from tests.sim.conftest import _bed_cache  # noqa: F401  (settled beds cached once per session)

TINY = ["--materials", "salt", "--target-mg", "2", "--load-mg", "6,8", "--learner-name", "sac",
        "--sac", "net_arch=16,16", "--sac", "batch_size=16", "--sac", "learning_starts_episodes=1"]


def cli_run(capsys, *args: str) -> tuple[int, str, str]:
    """Run the CLI in this process: (exit code, stdout, stderr). A traceback would fail the test."""
    capsys.readouterr()
    code = run_cli(cli, [str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def one_line_error(code: int, err: str) -> str:
    """The one error line of a refused command (exit 2)."""
    lines = [line for line in err.splitlines() if line.startswith("powder-codesign: error:")]
    assert code == 2 and len(lines) == 1, (code, err)
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory) -> Path:
    """A run trained for 2 episodes (read-only: copy it before changing it)."""
    root = tmp_path_factory.mktemp("train")
    assert run_cli(cli, ["train", "--preset", "standard", "--episodes", "2", "--out", str(root), *TINY]) == 0
    return next(root.glob("*/seed-0"))


@pytest.fixture
def run_copy(trained_run, tmp_path) -> Path:
    """A copy of the trained run, at the same depth (<root>/<key>/seed-0)."""
    copy = tmp_path / "root" / trained_run.parent.name / "seed-0"
    shutil.copytree(trained_run, copy)
    return copy


@pytest.fixture(scope="session")
def exported_policy(trained_run, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("policy") / "policy.onnx"
    assert run_cli(cli, ["export-policy", "--run", str(trained_run), "--out", str(out)]) == 0
    return out
