"""`SimulatedRobot`: the digital twin, a Robot that drives the powder simulator (`PowderSim`).

Each command runs the primitive in the simulator and then waits for the powder to settle as the
environment's step does (bounded; in high fidelity also until the powder has landed in the vial and the
simulated balance has settled). The masses after the last command (dispensed, spilled, in the tool) are
kept as a snapshot that other threads may read, e.g. a ``SimulatedSartorius`` through ``mass_source()``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from powder_codesign.deploy.robot import Robot, RobotLimits
from powder_codesign.morphology import ToolDesign
from powder_codesign.sim.config import Fidelity, fidelity_config
from powder_codesign.sim.loading import middle_load, settle_settings, settled_bed
from powder_codesign.sim.materials import ParticleParams
from powder_codesign.sim.motion import MotionConfig
from powder_codesign.sim.simulator import MAX_PITCH_DEG, PowderSim, StepResult
from powder_codesign.utils import checks


class SimulatedRobot(Robot):
    """A Robot whose tool is the simulated one in *sim* (a loaded PowderSim; see ``from_design``).

    With *settle_after_incline* false an incline only moves and the next shake settles, so that
    ``incline(a); shake(b)`` is exactly the environment's ``sim.step(a, b)``.
    """

    def __init__(
        self,
        sim: PowderSim,
        limits: RobotLimits | None = None,
        *,
        settle_after_incline: bool = True,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not isinstance(sim, PowderSim):
            raise ValueError(f"sim: {sim!r} must be a PowderSim")
        super().__init__(limits, motion=sim.motion, clock=clock)
        if not hasattr(sim, "n_initial"):
            raise ValueError("sim: the PowderSim has no powder; call sim.load(positions, params) first")
        if self.limits.min_pitch_deg < 0 or self.limits.max_pitch_deg > MAX_PITCH_DEG:
            raise ValueError(
                f"limits: pitch range [{self.limits.min_pitch_deg:g}°, {self.limits.max_pitch_deg:g}°] is not "
                f"allowed; the simulator supports pitches in [0°, {MAX_PITCH_DEG:g}°]"
            )
        pitch = math.degrees(sim.pitch)
        if not self.limits.min_pitch_deg - 1e-9 <= pitch <= self.limits.max_pitch_deg + 1e-9:
            raise ValueError(
                f"sim: its pitch {pitch:g}° is outside the pitch range "
                f"[{self.limits.min_pitch_deg:g}°, {self.limits.max_pitch_deg:g}°] of the limits"
            )
        self.sim = sim
        self.settle_after_incline = settle_after_incline
        #: What the simulator reported after the last settling wait (None before the first).
        self.last_result: StepResult | None = None
        self._snapshot = (0.0, 0.0, 0.0)
        self._take_snapshot()

    @classmethod
    def from_design(
        cls,
        design: ToolDesign | str = "standard",
        params: ParticleParams | None = None,
        *,
        fidelity: str | Fidelity = Fidelity.LOW,
        n_particles: int | None = None,
        seed: int = 0,
        motion: MotionConfig | None = None,
        limits: RobotLimits | None = None,
        settle_after_incline: bool = True,
        clock: Callable[[], float] = time.monotonic,
    ) -> SimulatedRobot:
        """A twin holding *design* (a ToolDesign or preset name) loaded with *n_particles* of powder *params*,
        settled in the level tool (the cached bed of the environment), in fidelity ``low`` or ``high``.
        The default load is the task's middle one, 90 % of the tool's measured capacity."""
        if isinstance(design, str):
            design = ToolDesign.preset(design)
        config = fidelity_config(fidelity)  # a bad fidelity is refused before a capacity is measured
        if n_particles is None:
            n_particles = middle_load(design)
        checks.count(n_particles, "n_particles", checks.MAX_PARTICLES)
        params = params or ParticleParams()
        sim = PowderSim(design, config, motion, seed=seed)
        sim.load(settled_bed(design, params, n_particles, settle_settings(config), seed=seed), params)
        return cls(sim, limits, settle_after_incline=settle_after_incline, clock=clock)

    # ------------------------------------------------------------------ state

    @property
    def pitch_deg(self) -> float:
        return math.degrees(self.sim.pitch)

    @property
    def dispensed_mg(self) -> float:
        """Powder dispensed after the last command (mg): what landed in the vial (both fidelities)."""
        return self._snapshot[0]

    @property
    def spilled_mg(self) -> float:
        """Powder that left the tool and missed the vial (mg)."""
        return self._snapshot[1]

    @property
    def in_tool_mg(self) -> float:
        """Powder still in the tool (mg)."""
        return self._snapshot[2]

    @property
    def time_s(self) -> float:
        """Simulated time (s)."""
        return self.sim.time

    def mass_source(self, vial_mg: float = 0.0) -> Callable[[], float]:
        """A callable giving the load on the balance pan (mg): *vial_mg* (the empty vial) plus the dispensed
        mass; pass it to ``SimulatedSartorius``. Safe to call from another thread."""
        if isinstance(vial_mg, bool) or not isinstance(vial_mg, (int, float)) or not math.isfinite(vial_mg):
            raise ValueError(f"vial_mg: {vial_mg!r} must be a finite number of mg")
        base = float(vial_mg)
        return lambda: base + self.dispensed_mg

    # ------------------------------------------------------------------ primitives

    def _incline(self, delta_deg: float) -> None:
        if self.settle_after_incline:
            self._settled(delta_deg, 0.0)
        else:
            self.sim.incline(delta_deg)
            self._take_snapshot()

    def _shake(self, distance_mm: float) -> None:
        self._settled(0.0, distance_mm)

    def _home(self, pitch_deg: float) -> None:
        """Back to *pitch_deg* in moves no larger than ``max_incline_deg`` and the arm's largest feasible incline,
        then settle."""
        remaining = pitch_deg - self.pitch_deg
        largest = min(self.limits.max_incline_deg, self.motion.max_incline_deg())
        moves = math.ceil(abs(remaining) / largest - 1e-9)
        for left in range(moves, 0, -1):
            self.sim.incline((pitch_deg - self.pitch_deg) / left)
        self._settled(0.0, 0.0)

    def _settled(self, incline_deg: float, shake_mm: float) -> None:
        self.last_result = self.sim.step(incline_deg, shake_mm)
        self._take_snapshot()

    def _take_snapshot(self) -> None:
        """Masses now, from the particles' state (without reading the simulated balance, whose noise
        would change the simulator's random stream)."""
        sim = self.sim
        in_tool = int(np.sum(sim.in_scene))
        left = sim.n_initial - in_tool
        dispensed = int(np.sum(sim.in_vial))
        m = sim.config.particle_mass_mg
        self._snapshot = (dispensed * m, (left - dispensed) * m, in_tool * m)  # one assignment: thread-safe
