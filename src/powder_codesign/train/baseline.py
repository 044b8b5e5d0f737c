"""A scripted controller for comparison: tilt and shake until the dose is well on its way, then hold the
pitch and keep shaking, tilt back as the last step's increment nears what is missing, and stop as soon as
the next shake would more likely overshoot than help.

Every shake is a full one: under the arm's limits a short shake moves almost nothing, so the dose is metered
by the pitch (how much powder lies at the tip) and by the number of shakes.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from powder_codesign.errors import InputError

#: The values each gain may take (the constructor refuses others).
GAIN_LIMITS: dict[str, tuple[float, float]] = {"hold_fraction": (0.0, 1.0), "ease": (0.0, 10.0),
                                               "overshoot": (0.0, 1.0)}
#: The box :func:`~powder_codesign.train.tuning.tune_baseline` searches, inside :data:`GAIN_LIMITS`:
#: ``hold_fraction`` from tilting until nine tenths of the dose are in (0.1) to holding once a tenth is (0.9;
#: at 1 it would never tilt); ``ease`` from never easing back (0) to easing back while four increments are
#: still missing; ``overshoot`` from stopping only when the target is reached (0) to stopping a whole
#: increment early (1), around the 0.5 that is right when the next increment equals the last.
GAIN_BOUNDS: dict[str, tuple[float, float]] = {"hold_fraction": (0.1, 0.9), "ease": (0.0, 4.0),
                                               "overshoot": (0.0, 1.0)}


class ScriptedController:
    """Maps an observation (w_current, w_target, pitch), scaled as the environment does, to an action.

    It remembers the last step's increment of the reading (a new episode starts at zero mass and zero
    pitch) and predicts the next step's from it.

    :param hold_fraction: tilt further (a full step, 5°) while more than this fraction of the target is missing;
        below it hold the pitch.
    :param ease: tilt back a step (less powder at the tip, a smaller next increment) while shaking once the
        missing mass is less than this many times the last step's increment.
    :param overshoot: stop once the missing mass is less than this fraction of the last step's increment
        (0.5: stop when the next shake, if it released as much again, would leave a larger error).
    """

    def __init__(self, hold_fraction: float = 0.5, ease: float = 1.5, overshoot: float = 0.5):
        for name, value in (("hold_fraction", hold_fraction), ("ease", ease), ("overshoot", overshoot)):
            low, high = GAIN_LIMITS[name]
            if (isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))
                    or not low <= value <= high):
                raise InputError(f"{name}: {value!r} must be a number in [{low:g}, {high:g}]")
        self.hold_fraction, self.ease, self.overshoot = float(hold_fraction), float(ease), float(overshoot)
        self._last: float | None = None

    @property
    def gains(self) -> dict[str, float]:
        """The three gains by name (what :meth:`from_dict` takes)."""
        return {"hold_fraction": self.hold_fraction, "ease": self.ease, "overshoot": self.overshoot}

    @classmethod
    def from_dict(cls, gains: Mapping[str, Any], section: str = "gains") -> ScriptedController:
        """A controller from gains by name; the ones not given keep their defaults.

        :param section: what the error messages call the mapping (e.g. a file's name).
        :raises InputError: *gains* is not a mapping, names an unknown gain or holds a value outside
            :data:`GAIN_LIMITS` (the message names the field, the value and what is allowed).
        """
        if not isinstance(gains, Mapping):
            raise InputError(f"{section}: expected a mapping of gains, got {type(gains).__name__}")
        unknown = sorted(set(gains) - set(GAIN_LIMITS), key=str)
        if unknown:
            raise InputError(f"{section}: unknown gain(s) {unknown}; allowed are {sorted(GAIN_LIMITS)}")
        try:
            return cls(**gains)
        except InputError as error:
            raise InputError(f"{section}: {error}") from None

    def __repr__(self) -> str:
        return f"ScriptedController({', '.join(f'{k}={v!r}' for k, v in self.gains.items())})"

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        weight, target, pitch = float(observation[0]), float(observation[1]), float(observation[2])
        if weight == 0.0 and pitch == 0.0:  # a new episode
            self._last = None
        increment = 0.0 if self._last is None else max(weight - self._last, 0.0)
        self._last = weight
        missing = target - weight
        if target <= 0 or missing <= 0 or missing < self.overshoot * increment:
            return np.array([-1.0, -1.0], dtype=np.float32)  # done: tilt back, no shake
        if missing > self.hold_fraction * target:
            incline = 1.0  # far from the target: tilt further
        elif missing < self.ease * increment:
            incline = -1.0  # the next increment would be about what is missing: ease it
        else:
            incline = 0.0
        return np.array([incline, 1.0], dtype=np.float32)  # always a full shake
