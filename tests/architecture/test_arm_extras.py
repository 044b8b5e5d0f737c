"""Skipped arm-driver tests are counted in the session's output, and fail it when the drivers are required
(tests/arm_extras.py; issue 31 item 6). A real pytest subprocess with the drivers' modules made missing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _pytest(tmp_path: Path, required: str) -> subprocess.CompletedProcess:
    for name in ("pylibfranka", "rtde_control", "rtde_receive"):  # importing them raises ModuleNotFoundError
        (tmp_path / name).mkdir(exist_ok=True)
        (tmp_path / name / "__init__.py").write_text(f"raise ModuleNotFoundError('missing', name={name!r})\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT / "src")]),
           "POWDER_CODESIGN_REQUIRE_ARM_DRIVERS": required}
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--collect-only",
                           "tests/deploy/test_franka.py", "tests/deploy/test_ur.py"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.slow  # two pytest sessions, ~6 s
def test_a_missing_driver_is_a_counted_skip_or_a_failure_when_required(tmp_path):
    quiet = _pytest(tmp_path, "0")
    assert quiet.returncode == pytest.ExitCode.NO_TESTS_COLLECTED, quiet.stdout  # both modules skipped, no error
    assert "not required" in quiet.stdout and "2 skipped for a missing extra" in quiet.stdout, quiet.stdout
    strict = _pytest(tmp_path, "1")
    assert strict.returncode == pytest.ExitCode.INTERRUPTED  # the skips are collection errors now
    assert "requires the arm drivers here" in strict.stdout and "the franka extra" in strict.stdout, strict.stdout


@pytest.mark.parametrize("value, wanted", [("0", False), ("", False), ("1", True), ("auto", None)])
def test_the_requirement_is_read_from_the_environment(monkeypatch, value, wanted):
    from tests import arm_extras

    monkeypatch.setenv(arm_extras.ENV, value)
    assert arm_extras.required() == (arm_extras.wheels_exist() if wanted is None else wanted)
    monkeypatch.setenv(arm_extras.ENV, "yes")
    with pytest.raises(ValueError, match=arm_extras.ENV):
        arm_extras.required()
