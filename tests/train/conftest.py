"""Shared by the training tests: each test's own bed cache, and a policy's weights as one vector."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _bed_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("POWDER_CODESIGN_CACHE", str(tmp_path / "cache"))


def policy_weights(model) -> np.ndarray:
    """Every parameter of *model*'s policy (actor and critics), flattened into one vector."""
    return np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()])
