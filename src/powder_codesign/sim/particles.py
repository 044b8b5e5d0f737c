"""`ParticleSystem`: the particle state and the fused substep driver over one static collider grid."""

from __future__ import annotations

import numba
import numpy as np

from powder_codesign.sim import kernels as K
from powder_codesign.sim.config import SimConfig
from powder_codesign.sim.materials import ParticleParams
from powder_codesign.sim.sdf_grid import SdfGrid


class ParticleSystem:
    """Equal spheres in a frame where the collider *grid* is static.

    :param grid: tabulated signed distance of the collider in this frame.
    :param config: solver settings.
    :param pivot_x: x of the pitch axis (the frame may pitch about (pivot_x, ·, 0)).
    :param body_a: half extent (mm) of the body along x, for the "has left it" test.
    :param body_c: half extent (mm) of the body along z (the test is ``world z < −body − margin``).
    :param body_b: half extent (mm) of the body along y (default: body_a); a particle below z = 0 outside
        the ellipsoid (body_a, body_b, body_c), clear of the collider and falling has left too.
    :param threads: numba threads for the per-particle loops (1: the serial kernel). Results are the
        same for any thread count.
    """

    def __init__(self, grid: SdfGrid, config: SimConfig, pivot_x: float = 0.0, body_a: float = 1.0,
                 body_c: float = 1.0, threads: int = 1, body_b: float | None = None):
        if not (isinstance(threads, int) and threads >= 1):
            raise ValueError(f"threads: {threads!r} must be an integer ≥ 1")
        self.threads = threads
        self.grid = grid
        self.config = config
        self.pivot_x = pivot_x
        self.settings = config.settings_vector(body_a, body_c, pivot_x, bowl_b=body_b)
        self.pos = np.zeros((0, 3))
        self.state = np.zeros(0, dtype=np.int8)
        self.substep = 0
        self.simulated = 0  # substeps the kernel ran (the clock may also advance without simulating)
        self.pitch = 0.0

    def load(self, positions: np.ndarray, params: ParticleParams) -> None:
        """Start from particles at rest at *positions* (mm), clock 0."""
        n = len(positions)
        self.params = params
        self.material = params.vector()
        self.pos = np.ascontiguousarray(positions, dtype=np.float64).copy()
        self.vel = np.zeros((n, 3))
        self.state = np.zeros(n, dtype=np.int8)
        self.removal = np.full((n, 7), np.nan)
        self.nbr = np.zeros((n, self.config.max_neighbours), dtype=np.int64)
        self.nbr_count = np.zeros(n, dtype=np.int64)
        self.build_pos = np.full((n, 3), 1e9)
        self.slip = np.zeros((n, self.config.max_neighbours, 3))
        self.substep = 0
        self.simulated = 0
        self.pitch = 0.0

    def run(self, schedule: np.ndarray, settle: bool = False) -> int:
        """Run the substeps of *schedule* (see :mod:`powder_codesign.sim.motion`); with *settle*, stop once
        the particles are at rest. Returns the number of substeps run."""
        if len(schedule) == 0 or len(self.pos) == 0:
            return 0
        kernel = K.run_substeps
        if self.threads > 1:
            numba.set_num_threads(min(self.threads, numba.config.NUMBA_NUM_THREADS))
            kernel = K.run_substeps_parallel
        done = kernel(self.pos, self.vel, self.state, self.removal, np.ascontiguousarray(schedule), self.settings,
                      self.material, self.grid.values, self.grid.origin, self.grid.spacing, self.nbr, self.nbr_count,
                      self.build_pos, settle, self.substep, self.slip)
        self.substep += done
        self.simulated += done
        self.pitch = float(schedule[done - 1, K.THETA])
        if self.nbr_count.max(initial=0) > self.config.max_neighbours:
            raise RuntimeError(f"neighbour lists overflowed ({self.nbr_count.max()} > max_neighbours="
                               f"{self.config.max_neighbours}): particles overlap far too much; lower dt")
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
