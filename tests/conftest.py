"""Shared fixtures."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from powder_codesign import ToolDesign
from powder_codesign.morphology import configuration_space
from powder_codesign.morphology.presets import PRESETS
from tests import arm_extras


def random_designs(n: int, seed: int = 0) -> list[ToolDesign]:
    """*n* designs drawn from the search space."""
    return [ToolDesign.from_configuration(c) for c in configuration_space(seed).sample_configuration(n)]


def fresh_bed_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Point the bed and capacity cache at a fresh folder for as long as the calling fixture lives."""
    mp = pytest.MonkeyPatch()
    mp.setenv("POWDER_CODESIGN_CACHE", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


@pytest.fixture(scope="session")
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


ALL_TEST_DESIGNS = {
    **{f"preset:{k}": v for k, v in PRESETS.items()},
    **{f"random:{i}": d for i, d in enumerate(random_designs(50))},
}


@pytest.fixture(scope="session", autouse=True)
def empty_user_library(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """The user's material library in a fresh folder: the suite sees the shipped powders alone, and never
    writes into the user's real data directory."""
    mp = pytest.MonkeyPatch()
    mp.setenv("POWDER_CODESIGN_DATA", str(tmp_path_factory.mktemp("user-data")))
    yield
    mp.undo()


# ------------------------------------------------------------------------------ arm-driver skips (tests/arm_extras.py)
@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    arm_extras.fail_if_required(outcome.get_result())


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    arm_extras.fail_if_required(outcome.get_result())


def pytest_terminal_summary(terminalreporter):
    terminalreporter.write_line(arm_extras.summary_line(terminalreporter.stats))
