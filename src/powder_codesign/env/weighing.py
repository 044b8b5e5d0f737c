"""`PowderWeighingEnv`: dispense a target mass of powder with incline and shake actions (SPEC §3)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from powder_codesign.env.task import TARGET_MG_BOUNDS, TaskConfig
from powder_codesign.errors import InputError
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim import PowderSim
from powder_codesign.sim.config import Fidelity
from powder_codesign.sim.library import MaterialLibrary
from powder_codesign.sim.loading import scoop, settle_settings
from powder_codesign.sim.materials import Material, load_library
from powder_codesign.sim.simulator import MAX_PITCH_DEG, StepResult
from powder_codesign.utils import checks


def _action(action: Any) -> np.ndarray:
    """*action* as two float64 numbers; anything else (NaN, ±inf, strings, another shape) is a ValueError."""
    allowed = "two finite numbers, e.g. np.array([0.5, -1.0]) (values outside [-1, 1] are clipped)"
    try:
        raw = np.asarray(action)
    except (TypeError, ValueError):
        raise InputError(f"action: {action!r} is not allowed; give {allowed}") from None
    if raw.dtype.kind not in "iuf" or raw.size != 2:
        raise InputError(f"action: {action!r} is not allowed; give {allowed}")
    a = raw.astype(np.float64).reshape(2)
    if not np.isfinite(a).all():
        raise InputError(f"action: {a.tolist()!r} is not allowed; give {allowed}")
    return a


#: The keys ``reset(options=...)`` takes, and their checks (those of the constructor's task for the target).
RESET_OPTIONS = ("material", "parameter_set", "target_mg", "n_particles")


def _reset_options(options: Any) -> dict[str, Any]:
    """*options* of :meth:`PowderWeighingEnv.reset`, checked (a ``ValueError`` names the key)."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise InputError(f"options: {options!r} must be a dict with keys among {', '.join(RESET_OPTIONS)}")
    unknown = sorted(map(str, set(options) - set(RESET_OPTIONS)))
    if unknown:
        raise InputError(f"options: {', '.join(unknown)} not known; allowed are {', '.join(RESET_OPTIONS)}")
    checked = dict(options)
    if options.get("material") is not None:
        checked["material"] = checks.identifier(options["material"], "options['material']")
    for key in ("parameter_set", "n_particles"):
        if options.get(key) is not None:
            checked[key] = checks.number(options[key], f"options[{key!r}]", 0 if key == "parameter_set" else 1,
                                         integer=True)
        else:
            checked.pop(key, None)
    if "target_mg" in options:
        checked["target_mg"] = checks.number(options["target_mg"], "options['target_mg']", *TARGET_MG_BOUNDS)
    return checked


class PowderWeighingEnv(gym.Env):
    """Weigh out a dose with a loaded tool held above the vial.

    Observation (float32, order 1): (w_current, w_target) / the largest target, and pitch / 45°.
    ``w_current`` is the dispensed mass (low fidelity) or the balance reading (high fidelity).
    Action in [−1, 1]² (finite values outside are clipped; NaN, ±inf, strings or another shape than two
    numbers are a ``ValueError``): ``a[0]`` changes the pitch by ``a[0] × 5°`` (tip
    down positive, pitch kept in [0°, 45°]: a step clamped there says so in its info, ``pitch_clamped`` and
    ``clamped_deg``, the commanded incline not applied); ``a[1]`` sets the shake's retraction ``(a[1] + 1) / 2 × 3 mm``.
    Each step inclines, shakes once and waits for the powder to settle. Reward
    R_t = (Δ_{t−1} − Δ_t) / w_target with Δ_t = |w_target − w_t|, Δ_0 = w_target, so the return is
    1 − Δ_T / w_target. The episode ends (``terminated``) after the task's T steps (10 by default): the
    task is over then.

    :param design: a :class:`ToolDesign` or a preset name.
    :param fidelity: a :class:`~powder_codesign.sim.config.Fidelity` or its name: ``low`` (training) or
        ``high`` (the bench's digital twin).
    :param task: the task (:class:`~powder_codesign.env.task.TaskConfig`); or, instead of it, its fields
        *materials*, *target_mg*, *fill*, *load_mg* one by one (giving both is a ``ValueError``; defaults
        are :class:`TaskConfig`'s).
    :param render_mode: ``None`` or ``"rgb_array"``.
    :param library: materials by name (default: the fidelity's calibrated library, the user's merged over the
        shipped one).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(self, design: ToolDesign | str = "standard", fidelity: str | Fidelity = Fidelity.LOW,
                 materials: Sequence[str] | None = None, target_mg: float | tuple[float, float] | None = None,
                 fill: float | tuple[float, float] | None = None, load_mg: float | tuple[float, float] | None = None,
                 render_mode: str | None = None,
                 library: dict[str, Material] | None = None, task: TaskConfig | None = None):
        if render_mode not in (None, "rgb_array"):
            raise InputError(f"render_mode: {render_mode!r} is not supported; use None or 'rgb_array'")
        self.design = ToolDesign.preset(design) if isinstance(design, str) else design
        if not isinstance(self.design, ToolDesign):
            raise InputError(f"design: {design!r} must be a ToolDesign or a preset name")
        self.fidelity = Fidelity.parse(fidelity)
        self.config = self.fidelity.config
        loose = {k: v for k, v in (("materials", None if materials is None else tuple(materials)),
                                   ("target_mg", target_mg), ("fill", fill), ("load_mg", load_mg)) if v is not None}
        if task is None:
            task = TaskConfig(**loose)
        elif loose:
            raise InputError(f"task: given together with {', '.join(sorted(loose))}; give the task alone "
                             f"(e.g. dataclasses.replace(task, target_mg=...)) or only its fields")
        if not isinstance(task, TaskConfig):
            raise InputError(f"task: {task!r} must be a TaskConfig")
        self.task = task
        self.library = library if library is not None else load_library(fidelity=self.fidelity)
        if isinstance(self.library, MaterialLibrary):  # a plain mapping of materials is the caller's to vouch for
            self.library.check(self.config)
        unknown = [m for m in task.materials if m not in self.library]
        if unknown:
            raise InputError(f"materials: {unknown} not in the library; choose from {', '.join(self.library)}")
        self.render_mode = render_mode
        self.particle_range = task.particle_range(self.design)
        self.observation_space = spaces.Box(low=np.array([0.0, 0.0, 0.0], dtype=np.float32),
                                            high=np.array([10.0, 10.0, 1.0], dtype=np.float32), dtype=np.float32)
        self.action_space = spaces.Box(low=-1.0, high=1.0, shape=(2,), dtype=np.float32)
        self.sim: PowderSim | None = None
        self._beds: dict[tuple[str, int], np.ndarray] = {}

    # ------------------------------------------------------------------------------ episode
    def _bed(self, material: Material, index: int) -> np.ndarray:
        """The scoop (:func:`~powder_codesign.sim.loading.scoop`) of the largest load for this material and
        parameter set, settled at this fidelity's stepping (cached): its lowest n particles are a load of n."""
        key = (material.name, index)
        if key not in self._beds:
            self._beds[key] = scoop(self.design, material.parameter_sets[index], self.particle_range[1],
                                    settle_settings(self.config))
        return self._beds[key]

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Draw a material, a parameter set, a target and a load; start with the level, loaded tool.

        ``options`` may fix ``material`` (name), ``parameter_set`` (index), ``target_mg`` or ``n_particles``;
        they are checked as the constructor checks the task (:data:`RESET_OPTIONS`), other keys are refused.
        """
        if seed is not None:
            checks.seed(seed)
        options = _reset_options(options)
        super().reset(seed=seed)
        rng = self.np_random
        self.episode_rng_state = rng.bit_generator.state  # what this episode is drawn from (checkpoints keep it)
        name = options.get("material") or self.task.materials[int(rng.integers(len(self.task.materials)))]
        material = self.library.get(name, None)
        if material is None:
            raise InputError(f"material: {name!r} is not in the library")
        index = options.get("parameter_set")
        if index is None:
            index = int(rng.integers(len(material.parameter_sets)))
        elif index >= len(material.parameter_sets):
            raise InputError(f"options['parameter_set']: {index} is not a parameter set of {name!r}; allowed are "
                             f"0 … {len(material.parameter_sets) - 1}")
        lo, hi = self.task.target_mg  # type: ignore[misc]
        self.target = float(options.get("target_mg", rng.uniform(lo, hi) if hi > lo else lo))
        drawn = "n_particles" not in options
        n = int(options.get("n_particles", rng.integers(self.particle_range[0], self.particle_range[1] + 1)))
        bed = self._bed(material, index)
        if drawn:  # settling may lose a particle or two over the rim: the drawn load is at most the bed
            n = min(n, len(bed))
        if not 1 <= n <= len(bed):
            raise InputError(f"n_particles: {n} must be in [1, {len(bed)}]")
        self.sim = PowderSim(self.design, self.config, self.task.motion(), seed=int(rng.integers(2**31)))
        self.sim.load(bed[:n], material.parameter_sets[index])
        self.material, self.parameter_set = material, index
        self.steps_done = 0
        self.error = self.target  # Δ_0
        self.last = self.sim.result()
        return self._observation(0.0), self._info(self.last)

    def replay_episode(self, rng_state: dict[str, Any]) -> None:
        """Set the random stream to *rng_state* (an ``episode_rng_state``), so that the next ``reset()``
        without a seed draws that episode again: a resumed training run continues the stream it was killed in."""
        name = rng_state.get("bit_generator") if isinstance(rng_state, dict) else None
        if name not in ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64"):
            raise InputError(f"rng_state: bit generator {name!r} is not one of numpy's")
        generator = np.random.Generator(getattr(np.random, name)())
        generator.bit_generator.state = rng_state
        self.np_random = generator

    def step(self, action):
        if self.sim is None:
            raise RuntimeError("step() before reset()")
        if self.steps_done >= self.task.steps:
            raise RuntimeError(f"the episode is over after {self.task.steps} steps; call reset()")
        a = np.clip(_action(action), -1.0, 1.0)
        incline = float(a[0]) * self.task.max_incline_deg
        shake = (float(a[1]) + 1.0) / 2.0 * self.task.max_shake_mm
        result = self.sim.step(incline, shake)
        self.steps_done += 1
        weight = result.reading_mg
        error = abs(self.target - weight)
        reward = (self.error - error) / self.target
        self.error = error
        self.last = result
        terminated = self.steps_done >= self.task.steps
        return self._observation(weight), float(reward), terminated, False, self._info(result)

    # ------------------------------------------------------------------------------ views
    def _observation(self, weight: float) -> np.ndarray:
        obs = np.array([weight / self.task.target_scale, self.target / self.task.target_scale,
                        math.degrees(self.sim.pitch) / MAX_PITCH_DEG], dtype=np.float32)
        return np.clip(obs, self.observation_space.low, self.observation_space.high)

    def _info(self, result: StepResult) -> dict[str, Any]:
        return {
            "dispensed_mg": result.dispensed_mg,
            "reading_mg": result.reading_mg,
            "error_mg": abs(self.target - result.reading_mg),
            "spilled_mg": result.spilled_mg,
            "in_tool_mg": result.in_tool_mg,
            "material": self.material.name,
            "aor_deg": self.material.aor_deg,
            "parameter_set": self.parameter_set,
            "target_mg": self.target,
            "pitch_deg": result.pitch_deg,
            # the pitch is kept in [0°, 45°] (SPEC §3): an action that would leave the range is clamped, said here
            "pitch_clamped": result.pitch_clamped,
            "clamped_deg": result.clamped_deg,
            "step": self.steps_done,
        }

    def render(self):
        if self.render_mode != "rgb_array" or self.sim is None:
            return None
        from powder_codesign.viz.frames import render_rgb

        return render_rgb(self.sim, reading_mg=self.last.reading_mg)
