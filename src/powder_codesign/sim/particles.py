"""`ParticleSystem`: the particle state and the fused substep driver over one static collider grid."""

from __future__ import annotations

import numpy as np

from powder_codesign.sim import kernels as K
from powder_codesign.sim.config import SimConfig
from powder_codesign.sim.materials import ParticleParams
from powder_codesign.sim.pairs import make_pairs
from powder_codesign.sim.sdf_grid import SdfGrid

#: Half size (mm) of the scene box: a particle outside it is lost.
SCENE_HALF_MM = 60.0


class ParticleSystem:
    """Equal spheres in a frame where the collider *grid* is static.

    :param grid: tabulated signed distance of the collider in this frame.
    :param config: solver settings.
    :param pivot_x: x of the pitch axis (the frame may pitch about (pivot_x, ·, 0)).
    :param body_a: half extent (mm) of the body along x, for the "has left it" test.
    :param body_c: half extent (mm) of the body along z (the test is ``world z < −body − margin``).
    :param body_b: half extent (mm) of the body along y (default: body_a); a particle below z = 0 outside
        the ellipsoid (body_a, body_b, body_c), clear of the collider and falling has left too.
    """

    def __init__(self, grid: SdfGrid, config: SimConfig, pivot_x: float = 0.0, body_a: float = 1.0,
                 body_c: float = 1.0, body_b: float | None = None):
        self.grid = grid
        self.config = config
        self.pivot_x = pivot_x
        self.solver = config.solver()
        self.body = K.Body(float(pivot_x), float(body_a), float(body_a if body_b is None else body_b),
                           float(body_c), float(config.remove_margin), SCENE_HALF_MM)
        self.tool = K.Tool(grid.values, grid.origin, float(grid.spacing))
        ParticleSystem.load(self, np.zeros((0, 3)), ParticleParams())  # empty until a subclass loads

    def load(self, positions: np.ndarray, params: ParticleParams) -> None:
        """Start from particles at rest at *positions* (mm), clock 0."""
        n = len(positions)
        self.params = params
        self.material = params.kernel_material()
        self.particles = K.Particles(np.ascontiguousarray(positions, dtype=np.float64).copy(), np.zeros((n, 3)),
                                     np.zeros(n, dtype=np.int8), np.full((n, 7), np.nan), np.zeros(n),
                                     np.zeros(4, dtype=np.int64),
                                     np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.int64), np.zeros(n))
        self.pairs = make_pairs(n, self.config.max_neighbours)
        self.scratch = K.make_scratch(n, len(self.pairs.j))
        self.substep = 0
        self.simulated = 0  # substeps the kernel ran (the clock may also advance without simulating)
        self.pitch = 0.0

    # the state arrays, by name
    @property
    def pos(self) -> np.ndarray:
        return self.particles.pos

    @property
    def vel(self) -> np.ndarray:
        return self.particles.vel

    @property
    def state(self) -> np.ndarray:
        return self.particles.state

    @property
    def removal(self) -> np.ndarray:
        """(n, 7) rows [substep, world x, y, z, world vx, vy, vz] of each particle when it left (NaN: in)."""
        return self.particles.removal

    def run(self, schedule: np.ndarray, settle: bool = False) -> int:
        """Run the substeps of *schedule* (see :mod:`powder_codesign.sim.motion`); with *settle*, stop once
        the particles are at rest. Returns the number of substeps run."""
        self.particles.counters[K.REST] = 0
        return self.advance(schedule, 0, len(schedule), 0 if settle else len(schedule))

    def advance(self, schedule: np.ndarray, begin: int, end: int, settle_from: int) -> int:
        """Run rows *begin* to *end* of *schedule*, stopping early once at rest from row *settle_from* on;
        the rest counter carries over from the previous call. Returns the number of substeps run."""
        if end <= begin or len(self.pos) == 0:
            return 0
        schedule = np.ascontiguousarray(schedule, dtype=np.float64)
        stop = K.run_substeps(self.particles, self.pairs, self.scratch, schedule, begin, end, settle_from,
                              self.substep, self.solver, self.body, self.material, self.tool)
        needed = int(self.particles.counters[K.OVERFLOW])
        if needed:
            raise RuntimeError(f"neighbour lists overflowed ({needed} pairs > {len(self.pairs.j)}, max_neighbours="
                               f"{self.config.max_neighbours} per particle): particles overlap far too much; "
                               "lower dt")
        done = stop - begin
        self.substep += done
        self.simulated += done
        if done:
            self.pitch = float(schedule[stop - 1, K.THETA])
        return done

    @property
    def time(self) -> float:
        return self.substep * self.config.dt

    @property
    def in_scene(self) -> np.ndarray:
        return self.state == K.IN_SCENE

    def positions(self) -> np.ndarray:
        """Positions (mm) of the particles still in the scene, in this frame."""
        return self.pos[self.in_scene].copy()
