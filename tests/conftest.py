"""Shared fixtures."""

from __future__ import annotations

import numpy as np
import pytest

from powder_codesign import ToolDesign
from powder_codesign.morphology import configuration_space
from powder_codesign.morphology.presets import PRESETS


def random_designs(n: int, seed: int = 0) -> list[ToolDesign]:
    """*n* designs drawn from the search space."""
    return [ToolDesign.from_configuration(c) for c in configuration_space(seed).sample_configuration(n)]


@pytest.fixture(scope="session")
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


ALL_TEST_DESIGNS = {
    **{f"preset:{k}": v for k, v in PRESETS.items()},
    **{f"random:{i}": d for i, d in enumerate(random_designs(50))},
}
