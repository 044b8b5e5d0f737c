"""The task's configuration: actions, load, targets and materials (SPEC §3)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim.config import SimConfig
from powder_codesign.sim.loading import DEFAULT_FILL, load_range, middle_load
from powder_codesign.sim.materials import IN_DISTRIBUTION_AOR, IN_DISTRIBUTION_NAMES
from powder_codesign.sim.motion import MotionConfig, MotionLimitError
from powder_codesign.utils import checks
from powder_codesign.utils.config import from_mapping

IN_DISTRIBUTION = IN_DISTRIBUTION_NAMES
OUT_OF_DISTRIBUTION = ("sodium_bicarbonate", "pectin", "flour")
assert len(IN_DISTRIBUTION) == len(IN_DISTRIBUTION_AOR)
#: The default dose (mg): the one place it is stated (SPEC §3).
DEFAULT_TARGET_MG = 15.0
#: The doses a task (and an episode's ``reset(options={"target_mg": ...})``) may ask for (mg).
TARGET_MG_BOUNDS = (0.1, 1000.0)
#: The longest shake time a task accepts (s, each way): a slower retraction is no shake.
MAX_SHAKE_TIME_S = 1.0


def _range(value: float | Sequence[float], field_name: str, lo: float, hi: float) -> tuple[float, float]:
    """A (low, high) range from a number or a pair, within [lo, hi]."""
    message = f"{field_name}: {value!r} must be a number or a (low, high) pair of numbers within [{lo}, {hi}]"

    def number(v: object) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise InputError(message)  # a string such as "15" is not read as the pair ("1", "5")
        return float(v)

    pair = tuple(number(v) for v in value) if isinstance(value, (list, tuple, np.ndarray)) else (number(value),) * 2
    if len(pair) != 2 or not (lo <= pair[0] <= pair[1] <= hi):
        raise InputError(message)
    return pair  # type: ignore[return-value]


@dataclass(frozen=True)
class TaskConfig:
    """The weighing task, the one description of it that the environment, training, search, export and
    deployment pass along (``gymnasium.make(ENV_ID, task=...)``, ``TrainingRun(..., task=...)``,
    ``SearchConfig(task=...)``).

    :param target_mg: target dose (mg), or a (low, high) range drawn uniformly per episode.
    :param fill: the initial load as a fraction of the tool's measured capacity (a scoop), or a (low, high)
        range drawn uniformly per episode; the default 80–100 % is about 43–53 mg for the standard tool
        (:func:`~powder_codesign.sim.loading.brim_full_particles`).
    :param load_mg: instead of *fill*, the initial load of the *standard* tool in mg (a design carries this
        times capacity(design) / capacity(standard)); ``None``: use *fill*.
    :param materials: materials drawn uniformly per episode (default: the four in-distribution powders).
    :param steps: steps per episode T.
    :param max_incline_deg: pitch change at action +1 (degrees; the action range is symmetric). 5° (SPEC §3
        said 3°): with 3° the pitch reaches only 30° in 10 steps, where semolina has barely started to flow
        (4–8 mg after 10 maximal steps, measured); 5° in 0.2 s is within the arm's limits.
    :param max_shake_mm: retraction at shake action +1 (mm); action −1 is no shake.
    :param shake_time_s: the twin's shake: its retraction and its return each take this long (s, at most
        1), so a shake of d peaks at 2π d / T² (0.05 s: 7.5 m/s² for 3 mm, Γ 0.77, the FR3-feasible profile
        ``deploy`` commands). A bench parameter: a real arm may execute a weaker shake than it is commanded,
        and the design effects hinge on the Γ the powder feels (docs/sim.md, "The design effects"); measure a
        bench's with ``powder-codesign shake-test``, which prints the shake time that gives the twin its Γ.
    """

    target_mg: float | tuple[float, float] = DEFAULT_TARGET_MG
    fill: float | tuple[float, float] = DEFAULT_FILL
    load_mg: float | tuple[float, float] | None = None
    materials: tuple[str, ...] = field(default=IN_DISTRIBUTION)
    steps: int = 10
    max_incline_deg: float = 5.0
    max_shake_mm: float = 3.0
    shake_time_s: float = MotionConfig.retract_time

    def __post_init__(self) -> None:
        object.__setattr__(self, "target_mg", _range(self.target_mg, "target_mg", *TARGET_MG_BOUNDS))
        object.__setattr__(self, "fill", _range(self.fill, "fill", 0.01, 1.0))
        if self.load_mg is not None:
            object.__setattr__(self, "load_mg", _range(self.load_mg, "load_mg", 0.5, 5000.0))
        if isinstance(self.materials, str):
            object.__setattr__(self, "materials", (self.materials,))
        if not isinstance(self.materials, (list, tuple)):
            raise InputError(f"materials: {self.materials!r} must be a list of material names")
        object.__setattr__(self, "materials", tuple(self.materials))
        if not all(isinstance(m, str) and m for m in self.materials):
            raise InputError(f"materials: {self.materials!r} must be material names (non-empty strings)")
        if not self.materials:
            raise InputError("materials: at least one material is required")
        checks.unique(self.materials, "materials", "material")
        if isinstance(self.steps, bool) or not (isinstance(self.steps, int) and self.steps >= 1):
            raise InputError(f"steps: {self.steps!r} must be an integer ≥ 1")
        for name in ("max_incline_deg", "max_shake_mm", "shake_time_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value < float("inf"):
                raise InputError(f"{name}: {value!r} must be a positive finite number")
        if not self.shake_time_s <= MAX_SHAKE_TIME_S:
            raise InputError(f"shake_time_s: {self.shake_time_s!r} s is not allowed; a retraction takes at most "
                             f"{MAX_SHAKE_TIME_S:g} s (each way)")
        try:
            self.motion().check_shake(self.max_shake_mm)
        except MotionLimitError as exc:  # at the default time the distance is at fault, else the time
            name = "max_shake_mm" if self.shake_time_s == MotionConfig.retract_time else "shake_time_s"
            raise InputError(f"{name}: a {self.max_shake_mm:g} mm shake out and back in {self.shake_time_s:g} s "
                             f"each is beyond the arm's limits: {exc}") from None

    def motion(self) -> MotionConfig:
        """The twin's primitive timing for this task: ``MotionConfig``'s, with the shake's *shake_time_s*."""
        return MotionConfig(retract_time=self.shake_time_s, return_time=self.shake_time_s)

    def particle_range(self, design: ToolDesign, config: SimConfig | None = None) -> tuple[int, int]:
        """The (fewest, most) particles of *design*'s initial load (:func:`initial_load`; every load is
        counted at :func:`~powder_codesign.sim.loading.load_settings`, *config* is not used)."""
        return load_range(design, self.fill, self.load_mg)  # type: ignore[arg-type]

    def middle_load(self, design: ToolDesign) -> int:
        """The middle of *design*'s load range (a single scripted run or a deployed twin)."""
        return middle_load(design, self.fill, self.load_mg)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (lists for the ranges): the form checkpoints, sidecars and run folders hold."""
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None, section: str = "task") -> TaskConfig:
        """From a plain mapping (unknown keys are errors; lists become tuples)."""
        data = {} if data is None else data
        if not isinstance(data, Mapping):
            raise InputError(f"{section}: expected a mapping, got {type(data).__name__}")
        data = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return from_mapping(cls, data, section)

    @property
    def target_scale(self) -> float:
        """Mass (mg) that the observation scales to 1: the largest target."""
        return self.target_mg[1]  # type: ignore[index]


def initial_load(design: ToolDesign, task: TaskConfig | None = None) -> tuple[int, int]:
    """The (fewest, most) particles *design* starts an episode of *task* (default: the default task) with:
    a fill of its measured capacity, or the standard tool's load in mg scaled by capacity (SPEC §3)."""
    return (task or TaskConfig()).particle_range(design)
