"""Registration of ``PowderWeighing-v0`` with Gymnasium (cheap: the environment module loads on make)."""

from __future__ import annotations

import gymnasium

ENV_ID = "PowderWeighing-v0"


def register_envs() -> None:
    """Register the environment once (``import powder_codesign`` does this)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="powder_codesign.env.weighing:PowderWeighingEnv")
