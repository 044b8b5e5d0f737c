"""A scripted controller for comparison: incline until the powder flows, then shake in proportion to the
mass still missing, and tilt back once the target is reached."""

from __future__ import annotations

import numpy as np


class ScriptedController:
    """Maps an observation (w_current, w_target, pitch), scaled as the environment does, to an action.

    :param flow_fraction: the powder counts as flowing once this fraction of the target is dispensed.
    :param gain: shake strength per missing fraction of the target (1: full shake when all is missing).
    :param stop_fraction: stop shaking and tilt back when the missing mass is below this fraction.
    """

    def __init__(self, flow_fraction: float = 0.05, gain: float = 2.0, stop_fraction: float = 0.03):
        self.flow_fraction, self.gain, self.stop_fraction = flow_fraction, gain, stop_fraction

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        weight, target = float(observation[0]), float(observation[1])
        missing = (target - weight) / target if target > 0 else 0.0
        if missing <= self.stop_fraction:
            return np.array([-1.0, -1.0], dtype=np.float32)  # tilt back, no shake
        if weight < self.flow_fraction * target:
            return np.array([1.0, 1.0], dtype=np.float32)  # not flowing yet: tilt further, shake hard
        shake = float(np.clip(self.gain * missing, 0.0, 1.0))
        incline = 0.3 if missing > 0.5 else 0.0
        return np.array([incline, 2.0 * shake - 1.0], dtype=np.float32)
