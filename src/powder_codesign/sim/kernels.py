"""Numba kernels of the position-based-dynamics granular solver (Macklin et al. 2014).

Particles live in the *tool frame*: the tool is static there and its motion (pitch about the tip, a
translation along the tool axis) enters as fictitious accelerations. A substep runs five stages, each a
small function below, under one fused driver loop (:func:`run_substeps`):

1. :func:`predict` — integrate the accelerations into predicted positions, sample the tool's SDF;
2. :func:`~powder_codesign.sim.pairs.rebuild_pairs` — when a particle has drifted half the skin;
3. :func:`solve_contacts` then :func:`solve_walls`, ``iterations`` times — Jacobi constraint passes over
   the pairs :func:`select_near` found near at the first (and again once a particle has moved far enough
   for another pair to come within reach);
4. :func:`remember_static_slip` — the slip memory of the contacts that held;
5. :func:`finish` — velocities from the displacement, departures from the scene.

Each contact pair is stored once (a half list, :mod:`powder_codesign.sim.pairs`) and its correction added
to both particles, then averaged per particle and applied: still Jacobi, so the result does not depend on
the order of the pairs up to round-off. The kernels are serial: at a thousand particles a second thread
costs more than it saves (docs/sim.md), and the two cores are used by stepping two environments at once.

Settings arrive as typed named tuples (:class:`Solver`, :class:`Body`, :class:`Material`), the state as
named tuples of arrays (:class:`Particles`, :class:`Scratch`, :class:`~powder_codesign.sim.pairs.Pairs`).
Particle state codes: 0 in the scene, 1 dispensed (fell below the tool), 2 lost (left the scene box).
"""

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from powder_codesign.sim.pairs import IN_SCENE, JIT, Pairs, carry_slip, rebuild_pairs
from powder_codesign.sim.sdf_grid import sample_sdf

DISPENSED, LOST = 1, 2  # and IN_SCENE = 0 (pairs.py: only particles in the scene are listed)

# columns of the per-substep motion schedule (see powder_codesign.sim.motion)
THETA, OMEGA, ALPHA, SHIFT, SHIFT_V, SHIFT_A = range(6)

# the counters array of Particles: the rest counter, the pair count a rebuild needed when it overflowed, the
# number of rebuilds since the load, and of near-pair selections after a substep's first (select_near)
REST, OVERFLOW, REBUILDS, RESELECTIONS = 0, 1, 2, 3

#: mm beyond the reach within which a pair is near (select_near): the passes solve only the near pairs, selected
#: again once a particle has moved half of it (a tenth of the diameter)
NEAR_MARGIN = 0.036


class Solver(NamedTuple):
    """Solver settings (from :class:`~powder_codesign.sim.config.SimConfig`): lengths in mm, time in s."""

    dt: float  # substep
    iterations: int  # Jacobi passes per substep
    sor: float  # over-relaxation of the averaged corrections
    shock: float  # shock propagation: inverse mass e^(shock·h/d) along effective gravity
    radius: float  # particle radius
    skin: float  # neighbour-list skin (mm)
    gravity: float  # mm/s²
    rest_speed: float  # mm/s: slower than this is at rest...
    rest_steps: int  # ...for this many substeps
    sleep_speed: float  # mm/s: a particle slower than this (0: never)...
    sleep_steps: int  # ...for this many substeps while the tool does not translate falls asleep
    wake_speed: float  # mm/s: a sleeper touched by a particle faster than this wakes
    wake_angle: float  # rad: a sleeper wakes once the pitch has changed this much since it fell asleep


class Body(NamedTuple):
    """The collider in its frame, for the departure tests: a particle has left when it is ``remove_margin``
    below the body's lowest point, outside the box of half size ``scene_half``, or below z = 0 outside the
    ellipsoid (a, b, c), clear of the walls and falling."""

    tip_x: float  # x of the pitch axis (through the tool tip)
    a: float
    b: float
    c: float
    remove_margin: float
    scene_half: float


class Material(NamedTuple):
    """Contact parameters of the powder (from :class:`~powder_codesign.sim.materials.ParticleParams`)."""

    mu_s: float
    mu_k: float
    cohesion: float
    cohesion_range: float
    wall_mu_s: float
    wall_mu_k: float
    damping: float


class Tool(NamedTuple):
    """The tabulated SDF of the collider (see :class:`~powder_codesign.sim.sdf_grid.SdfGrid`)."""

    values: np.ndarray
    origin: np.ndarray
    spacing: float


class Particles(NamedTuple):
    """The state carried between substeps and calls."""

    pos: np.ndarray  # (n, 3) positions
    vel: np.ndarray  # (n, 3) velocities
    state: np.ndarray  # (n,) int8 IN_SCENE / DISPENSED / LOST
    removal: np.ndarray  # (n, 7) [substep, world x, y, z, world vx, vy, vz] written when a particle leaves
    wall: np.ndarray  # (n,) tool SDF at the last position (mm)
    counters: np.ndarray  # (4,) int64: REST, OVERFLOW, REBUILDS, RESELECTIONS
    asleep: np.ndarray  # (n,) bool: at rest in the tool frame, not solved (see run_substeps)
    quiet: np.ndarray  # (n,) int64 substeps it has been slower than the sleep speed
    sleep_pitch: np.ndarray  # (n,) pitch (rad) when it fell asleep


class Scratch(NamedTuple):
    """Per-substep work arrays, allocated once per load."""

    pred: np.ndarray  # (n, 3) predicted positions
    delta: np.ndarray  # (n, 3) summed corrections of a pass
    count: np.ndarray  # (n,) contacts contributing to them
    pull: np.ndarray  # (n, 3) summed cohesive pulls of a pass (averaged apart from the contacts)
    pull_count: np.ndarray  # (n,) pairs contributing to them
    inv_mass: np.ndarray  # (n,) shock-propagation inverse mass
    normal: np.ndarray  # (n, 3) tool SDF gradient at the prediction
    near_start: np.ndarray  # (n + 1,) int64 row offsets of the near pairs (select_near), rows as in Pairs
    near_j: np.ndarray  # (capacity,) int64 partner of each near pair
    near_k: np.ndarray  # (capacity,) int64 its index in the pair list
    stale: np.ndarray  # (capacity,) int64 the other pairs that carry slip...
    stale_count: np.ndarray  # (1,) int64 ...this many (the near ones: near_start[n])


class Frame(NamedTuple):
    """The tool frame's motion at one substep, and gravity in it."""

    theta: float
    omega: float
    alpha: float
    shift_v: float
    shift_a: float
    sin: float
    cos: float
    gx: float
    gz: float
    up_x: float  # "up" along the effective gravity, for shock propagation
    up_z: float
    shift: float
    translating: bool  # the tool moves along its axis (a shake): no particle sleeps


def make_scratch(n: int, capacity: int) -> Scratch:
    """Work arrays for *n* particles and a pair list of *capacity*."""
    return Scratch(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3)), np.zeros(n), np.ones(n),
                   np.zeros((n, 3)),
                   np.zeros(n + 1, dtype=np.int64), np.zeros(capacity, dtype=np.int64),
                   np.zeros(capacity, dtype=np.int64), np.zeros(capacity, dtype=np.int64), np.zeros(1, dtype=np.int64))


@njit(**JIT)
def frame_at(schedule: np.ndarray, s: int, gravity: float) -> Frame:
    theta = schedule[s, THETA]
    st, ct = math.sin(theta), math.cos(theta)
    # gravity in the tool frame (tool→world is a rotation by θ about +y: x̂ ↦ (cos θ, 0, −sin θ))
    gx, gz = gravity * st, -gravity * ct
    gnorm = math.sqrt(gx * gx + gz * gz)
    return Frame(theta, schedule[s, OMEGA], schedule[s, ALPHA], schedule[s, SHIFT_V], schedule[s, SHIFT_A], st, ct,
                 gx, gz, -gx / gnorm, -gz / gnorm, schedule[s, SHIFT],
                 schedule[s, SHIFT_V] != 0.0 or schedule[s, SHIFT_A] != 0.0)


@njit(**JIT)
def predict(p: Particles, sc: Scratch, f: Frame, solver: Solver, mat: Material, body: Body, tool: Tool) -> None:
    """Predicted positions under gravity and the frame's fictitious accelerations; the tool's SDF there.
    A sleeper stays where it is unless the tool translates or has pitched by more than the wake angle since
    it fell asleep: then it wakes."""
    dt, r = solver.dt, solver.radius
    damping = max(0.0, 1.0 - mat.damping * dt)
    shock = solver.shock / (2.0 * r)
    limit = r / dt
    om2 = f.omega * f.omega
    for i in range(p.pos.shape[0]):
        if p.state[i] != IN_SCENE:
            continue
        if p.asleep[i]:
            if not f.translating and abs(f.theta - p.sleep_pitch[i]) <= solver.wake_angle:
                sc.pred[i, 0], sc.pred[i, 1], sc.pred[i, 2] = p.pos[i, 0], p.pos[i, 1], p.pos[i, 2]
                continue  # its inverse mass stays as it was when it fell asleep
            p.asleep[i] = False
            p.quiet[i] = 0
        rx = p.pos[i, 0] - body.tip_x
        rz = p.pos[i, 2]
        ax = f.gx - f.shift_a - f.alpha * rz + om2 * rx - 2.0 * f.omega * p.vel[i, 2]
        az = f.gz + f.alpha * rx + om2 * rz + 2.0 * f.omega * p.vel[i, 0]
        vx = (p.vel[i, 0] + ax * dt) * damping
        vy = p.vel[i, 1] * damping
        vz = (p.vel[i, 2] + az * dt) * damping
        # near the tool no particle may cross more than its radius per substep (the walls are 0.8 mm,
        # 4.4 r, thick: a particle moving r per substep cannot reach the far side of the SDF)
        if p.wall[i] < 1.0:
            speed2 = vx * vx + vy * vy + vz * vz
            if speed2 > limit * limit:
                scale = limit / math.sqrt(speed2)
                vx *= scale
                vy *= scale
                vz *= scale
        p.vel[i, 0], p.vel[i, 1], p.vel[i, 2] = vx, vy, vz
        px, py, pz = p.pos[i, 0] + vx * dt, p.pos[i, 1] + vy * dt, p.pos[i, 2] + vz * dt
        sc.pred[i, 0], sc.pred[i, 1], sc.pred[i, 2] = px, py, pz
        wall, wx, wy, wz = sample_sdf(tool.values, tool.origin, tool.spacing, px, py, pz)
        p.wall[i] = wall
        wn2 = wx * wx + wy * wy + wz * wz
        if wn2 > 0.0:
            inv = 1.0 / math.sqrt(wn2)
            sc.normal[i, 0], sc.normal[i, 1], sc.normal[i, 2] = wx * inv, wy * inv, wz * inv
        else:
            sc.normal[i, 0], sc.normal[i, 1], sc.normal[i, 2] = 0.0, 0.0, 1.0
        sc.inv_mass[i] = math.exp(shock * (px * f.up_x + pz * f.up_z)) if shock > 0.0 else 1.0


@njit(**JIT)
def drift(p: Particles, sc: Scratch, pairs: Pairs) -> float:
    """How far the particles in the scene have moved since the pairs were built, relative to each other:
    the largest distance of a displacement from the centre of all displacements' bounding box. A pair's
    distance has changed by at most twice that, so a rebuild is due once it exceeds half the skin; a common
    motion (the bed sliding as a block in a shake) needs none."""
    lo0 = lo1 = lo2 = 1e30
    hi0 = hi1 = hi2 = -1e30
    for i in range(p.pos.shape[0]):
        if p.state[i] == IN_SCENE:
            dx = sc.pred[i, 0] - pairs.build_pos[i, 0]
            dy = sc.pred[i, 1] - pairs.build_pos[i, 1]
            dz = sc.pred[i, 2] - pairs.build_pos[i, 2]
            lo0, hi0 = min(lo0, dx), max(hi0, dx)
            lo1, hi1 = min(lo1, dy), max(hi1, dy)
            lo2, hi2 = min(lo2, dz), max(hi2, dz)
    c0, c1, c2 = 0.5 * (lo0 + hi0), 0.5 * (lo1 + hi1), 0.5 * (lo2 + hi2)
    moved = 0.0
    for i in range(p.pos.shape[0]):
        if p.state[i] == IN_SCENE:
            dx = sc.pred[i, 0] - pairs.build_pos[i, 0] - c0
            dy = sc.pred[i, 1] - pairs.build_pos[i, 1] - c1
            dz = sc.pred[i, 2] - pairs.build_pos[i, 2] - c2
            moved = max(moved, dx * dx + dy * dy + dz * dz)
    return math.sqrt(moved)


@njit(**JIT)
def reach(solver: Solver, mat: Material) -> float:
    """The largest distance (mm) at which two particles interact: in contact, or within the cohesion range
    of it when the powder is cohesive (without cohesion a pair just apart does nothing)."""
    return 2.0 * solver.radius + (mat.cohesion_range if mat.cohesion > 0.0 else 0.0)


@njit(**JIT)
def tangential_slip(pred: np.ndarray, pos: np.ndarray, i: int, j: int, nx: float, ny: float, nz: float,
                    ox: float, oy: float, oz: float) -> tuple[float, float, float]:
    """The tangential part (to the normal n) of i's displacement relative to j in this substep plus the
    slip (ox, oy, oz) the static contact carried over from earlier substeps (its anchor)."""
    rx = (pred[i, 0] - pos[i, 0]) - (pred[j, 0] - pos[j, 0]) + ox
    ry = (pred[i, 1] - pos[i, 1]) - (pred[j, 1] - pos[j, 1]) + oy
    rz = (pred[i, 2] - pos[i, 2]) - (pred[j, 2] - pos[j, 2]) + oz
    rn = rx * nx + ry * ny + rz * nz
    return rx - rn * nx, ry - rn * ny, rz - rn * nz


@njit(**JIT)
def select_near(p: Particles, sc: Scratch, pairs: Pairs, solver: Solver, mat: Material, first: bool) -> None:
    """List in ``sc.near`` the pairs closer than the reach plus :data:`NEAR_MARGIN` (in the pair list's
    order, so that sums over them are the sums over the whole list), and in ``sc.stale`` the others that
    still carry slip. Until a particle has moved half the margin, no other pair can come within reach, so
    the passes solve only the near ones. A pair of sleepers is in neither: it keeps its memory. The
    *first* selection of a substep also clears each pair's first-pass penetration."""
    near2 = (reach(solver, mat) + NEAR_MARGIN) ** 2
    pred = sc.pred
    near = stale = 0
    for i in range(pred.shape[0]):
        sc.near_start[i] = near
        if p.state[i] != IN_SCENE:
            continue
        sleeper = p.asleep[i]
        for k in range(pairs.start[i], pairs.start[i + 1]):
            j = np.int64(pairs.j[k])
            if sleeper and p.asleep[j]:
                continue
            if first:
                pairs.pen0[k] = 0.0
            dx = pred[i, 0] - pred[j, 0]
            dy = pred[i, 1] - pred[j, 1]
            dz = pred[i, 2] - pred[j, 2]
            if p.state[j] == IN_SCENE and dx * dx + dy * dy + dz * dz < near2:
                sc.near_j[near], sc.near_k[near] = j, k
                near += 1
            elif pairs.slip[k, 0] != 0.0 or pairs.slip[k, 1] != 0.0 or pairs.slip[k, 2] != 0.0:
                sc.stale[stale] = k
                stale += 1
    sc.near_start[pred.shape[0]] = near
    sc.stale_count[0] = stale


@njit(**JIT)
def solve_contacts(p: Particles, sc: Scratch, pairs: Pairs, solver: Solver, mat: Material, first: bool) -> None:
    """One Jacobi pass over the near pairs (:func:`select_near`): contact, Coulomb friction (bounded by the
    contact's first-pass penetration, its normal impulse) and cohesion; each pair's correction is added to
    both particles in proportion to their inverse masses (a sleeper's share is then dropped: it does not
    move, and its awake neighbour takes only its own share, as if both were awake)."""
    d0 = 2.0 * solver.radius
    reach2 = reach(solver, mat) ** 2
    pred, delta, count, w = sc.pred, sc.delta, sc.count, sc.inv_mass
    pull_sum, pull_count = sc.pull, sc.pull_count
    pos, pen0, slip = p.pos, pairs.pen0, pairs.slip
    delta[:, :] = 0.0
    count[:] = 0.0
    if mat.cohesion > 0.0:  # without cohesion the pulls are never written: they stay zero from make_scratch
        pull_sum[:, :] = 0.0
        pull_count[:] = 0.0
    for i in range(pred.shape[0]):
        for q in range(sc.near_start[i], sc.near_start[i + 1]):
            j, k = sc.near_j[q], sc.near_k[q]
            dx = pred[i, 0] - pred[j, 0]
            dy = pred[i, 1] - pred[j, 1]
            dz = pred[i, 2] - pred[j, 2]
            dist2 = dx * dx + dy * dy + dz * dz
            if dist2 >= reach2 or dist2 <= 1e-24:
                continue
            inv_dist = 1.0 / math.sqrt(dist2)
            dist = dist2 * inv_dist
            nx, ny, nz = dx * inv_dist, dy * inv_dist, dz * inv_dist
            inv_sum = 1.0 / (w[i] + w[j])
            share_i, share_j = w[i] * inv_sum, w[j] * inv_sum
            if dist < d0:
                pen = d0 - dist
                if first:
                    pen0[k] = pen
                fpen = max(pen, pen0[k])
                cx, cy, cz = pen * nx, pen * ny, pen * nz
                tx, ty, tz = tangential_slip(pred, pos, i, j, nx, ny, nz, slip[k, 0], slip[k, 1], slip[k, 2])
                tl2 = tx * tx + ty * ty + tz * tz
                if tl2 > 0.0:
                    hold = mat.mu_s * fpen
                    fr = 1.0 if tl2 < hold * hold else min(mat.mu_k * fpen / math.sqrt(tl2), 1.0)
                    cx -= fr * tx
                    cy -= fr * ty
                    cz -= fr * tz
            elif mat.cohesion > 0.0:  # a pull, averaged apart: it must not dilute the contacts' corrections
                pull = -mat.cohesion * (dist - d0)
                pull_sum[i, 0] += share_i * pull * nx
                pull_sum[i, 1] += share_i * pull * ny
                pull_sum[i, 2] += share_i * pull * nz
                pull_sum[j, 0] -= share_j * pull * nx
                pull_sum[j, 1] -= share_j * pull * ny
                pull_sum[j, 2] -= share_j * pull * nz
                pull_count[i] += 1.0
                pull_count[j] += 1.0
                continue
            else:
                continue
            delta[i, 0] += share_i * cx
            delta[i, 1] += share_i * cy
            delta[i, 2] += share_i * cz
            delta[j, 0] -= share_j * cx
            delta[j, 1] -= share_j * cy
            delta[j, 2] -= share_j * cz
            count[i] += 1.0
            count[j] += 1.0


@njit(**JIT)
def solve_walls(p: Particles, sc: Scratch, solver: Solver, mat: Material) -> float:
    """Apply the averaged corrections, then project out of the tool (its SDF linearised about the
    prediction) with friction against it (the tool is static in this frame). Returns the largest distance
    a particle moved."""
    r, sor = solver.radius, solver.sor
    pred, delta, count, normal = sc.pred, sc.delta, sc.count, sc.normal
    moved2 = 0.0
    for i in range(pred.shape[0]):
        if p.state[i] != IN_SCENE or p.asleep[i]:
            continue
        scale = sor / count[i] if count[i] > 0.0 else 0.0
        ddx, ddy, ddz = scale * delta[i, 0], scale * delta[i, 1], scale * delta[i, 2]
        if sc.pull_count[i] > 0.0:
            pscale = sor / sc.pull_count[i]
            ddx += pscale * sc.pull[i, 0]
            ddy += pscale * sc.pull[i, 1]
            ddz += pscale * sc.pull[i, 2]
        px, py, pz = pred[i, 0] + ddx, pred[i, 1] + ddy, pred[i, 2] + ddz
        wx, wy, wz = normal[i, 0], normal[i, 1], normal[i, 2]
        wall = p.wall[i] + wx * ddx + wy * ddy + wz * ddz
        if wall < r and p.wall[i] < 2.0 * r:
            pen = r - wall
            px += pen * wx
            py += pen * wy
            pz += pen * wz
            p.wall[i] = r
            rx, ry, rz = px - p.pos[i, 0], py - p.pos[i, 1], pz - p.pos[i, 2]
            rn = rx * wx + ry * wy + rz * wz
            tx, ty, tz = rx - rn * wx, ry - rn * wy, rz - rn * wz
            tl2 = tx * tx + ty * ty + tz * tz
            if tl2 > 0.0:
                hold = mat.wall_mu_s * pen
                fr = 1.0 if tl2 < hold * hold else min(mat.wall_mu_k * pen / math.sqrt(tl2), 1.0)
                px -= fr * tx
                py -= fr * ty
                pz -= fr * tz
        else:
            p.wall[i] = wall
        mx, my, mz = px - pred[i, 0], py - pred[i, 1], pz - pred[i, 2]
        moved2 = max(moved2, mx * mx + my * my + mz * mz)
        pred[i, 0], pred[i, 1], pred[i, 2] = px, py, pz
    return math.sqrt(moved2)


@njit(**JIT)
def remember_static_slip(p: Particles, sc: Scratch, pairs: Pairs, solver: Solver, mat: Material) -> None:
    """A contact that held keeps its residual tangential slip, which the next substeps correct (a Jacobi
    pass removes only part of it, and without memory the remainder would become velocity and creep); a
    contact that slid or opened forgets it, and so do the pairs that are no longer near (``sc.stale``). A
    sleeper touched by a particle faster than the wake speed wakes (at the next substep)."""
    d0 = 2.0 * solver.radius
    near2 = (1.02 * d0) ** 2
    wake2 = (solver.wake_speed * solver.dt) ** 2
    pred, pos, pen0, slip = sc.pred, p.pos, pairs.pen0, pairs.slip
    for q in range(sc.stale_count[0]):
        k = sc.stale[q]
        slip[k, 0] = slip[k, 1] = slip[k, 2] = 0.0
    for i in range(pred.shape[0]):
        for q in range(sc.near_start[i], sc.near_start[i + 1]):
            j, k = sc.near_j[q], sc.near_k[q]
            ox, oy, oz = slip[k, 0], slip[k, 1], slip[k, 2]
            slip[k, 0] = slip[k, 1] = slip[k, 2] = 0.0
            if pen0[k] <= 0.0:
                continue
            dx = pred[i, 0] - pred[j, 0]
            dy = pred[i, 1] - pred[j, 1]
            dz = pred[i, 2] - pred[j, 2]
            dist2 = dx * dx + dy * dy + dz * dz
            if dist2 >= near2 or dist2 <= 1e-24:
                continue
            if p.asleep[i] or p.asleep[j]:
                a, b = (j, i) if p.asleep[i] else (i, j)  # a awake, b asleep
                ex, ey, ez = pred[a, 0] - pos[a, 0], pred[a, 1] - pos[a, 1], pred[a, 2] - pos[a, 2]
                if ex * ex + ey * ey + ez * ez > wake2:
                    p.asleep[b] = False
                    p.quiet[b] = 0
            inv_dist = 1.0 / math.sqrt(dist2)
            nx, ny, nz = dx * inv_dist, dy * inv_dist, dz * inv_dist
            tx, ty, tz = tangential_slip(pred, pos, i, j, nx, ny, nz, ox, oy, oz)
            if tx * tx + ty * ty + tz * tz <= (mat.mu_s * pen0[k]) ** 2:
                slip[k, 0], slip[k, 1], slip[k, 2] = tx, ty, tz


@njit(**JIT)
def finish(p: Particles, sc: Scratch, f: Frame, solver: Solver, body: Body, clock: int) -> float:
    """Velocities from the substep's displacement; particles that left the scene are marked, with their
    world position and velocity at *clock*; a particle slow for long enough falls asleep. Returns the
    squared speed of the fastest particle still in."""
    dt, r = solver.dt, solver.radius
    st, ct, shift = f.sin, f.cos, f.shift
    z_centre = st * body.tip_x - st * shift
    z_low = z_centre - math.sqrt((body.a * st) ** 2 + (body.c * ct) ** 2) - body.remove_margin
    half = body.scene_half
    sleep2 = solver.sleep_speed * solver.sleep_speed
    fastest = 0.0
    for i in range(p.pos.shape[0]):
        if p.state[i] != IN_SCENE or p.asleep[i]:
            continue
        px, py, pz = sc.pred[i, 0], sc.pred[i, 1], sc.pred[i, 2]
        vx = (px - p.pos[i, 0]) / dt
        vy = (py - p.pos[i, 1]) / dt
        vz = (pz - p.pos[i, 2]) / dt
        p.vel[i, 0], p.vel[i, 1], p.vel[i, 2] = vx, vy, vz
        p.pos[i, 0], p.pos[i, 1], p.pos[i, 2] = px, py, pz
        rx = px - body.tip_x
        zw = -st * rx + ct * pz - st * shift
        far = abs(px) > half or abs(py) > half or abs(pz) > half
        # in free fall clear of the tool: below the rim, outside the bowl, away from any wall and falling —
        # nothing but the vial lies below, so it has left (no need to follow its fall)
        falling = -st * (vx + f.omega * pz) + ct * (vz - f.omega * rx) - st * f.shift_v < 0.0
        clear = (pz < 0.0 and p.wall[i] > 3.0 * r and falling
                 and (px / body.a) ** 2 + (py / body.b) ** 2 + (pz / body.c) ** 2 > 1.0)
        if zw < z_low or far or clear:
            p.state[i] = LOST if far else DISPENSED
            # world position and velocity (rigid-body velocity of the frame plus the relative one)
            vrx = vx + f.omega * pz
            vrz = vz - f.omega * rx
            p.removal[i, 0] = clock
            p.removal[i, 1] = ct * rx + st * pz + ct * shift
            p.removal[i, 2] = py
            p.removal[i, 3] = zw
            p.removal[i, 4] = ct * vrx + st * vrz + ct * f.shift_v
            p.removal[i, 5] = vy
            p.removal[i, 6] = -st * vrx + ct * vrz - st * f.shift_v
            continue
        speed2 = vx * vx + vy * vy + vz * vz
        fastest = max(fastest, speed2)
        if speed2 < sleep2 and not f.translating:
            p.quiet[i] += 1
            if p.quiet[i] >= solver.sleep_steps:
                p.asleep[i] = True
                p.sleep_pitch[i] = f.theta
                p.vel[i, 0] = p.vel[i, 1] = p.vel[i, 2] = 0.0
        else:
            p.quiet[i] = 0
    return fastest


@njit(**JIT)
def run_substeps(p: Particles, pairs: Pairs, sc: Scratch, schedule: np.ndarray, begin: int, end: int,
                 settle_from: int, clock: int, solver: Solver, body: Body, mat: Material, tool: Tool) -> int:
    """Advance the particles through rows ``begin`` to ``end`` of *schedule*.

    From row *settle_from* on, stop early once every particle in the scene has stayed slower than the rest
    speed for ``rest_steps`` substeps (the counter, ``p.counters[REST]``, carries over between calls, so a
    step run in pieces gives the same result as in one call). *clock* is the caller's substep number of row
    *begin* (recorded when a particle leaves). Returns the row after the last one run; if a rebuild
    overflowed the pair list, ``p.counters[OVERFLOW]`` holds the pairs it needed and the run stops there.
    """
    cutoff = 2.0 * solver.radius + mat.cohesion_range + solver.skin  # the cohesion range is a margin too
    for s in range(begin, end):
        f = frame_at(schedule, s, solver.gravity)
        predict(p, sc, f, solver, mat, body, tool)
        if drift(p, sc, pairs) > 0.5 * solver.skin:
            needed = rebuild_pairs(sc.pred, p.state, cutoff, pairs)
            if needed > pairs.j.shape[0]:
                p.counters[OVERFLOW] = needed
                return s
            carry_slip(pairs)
            p.counters[REBUILDS] += 1
        moved = 0.0  # since the last selection: no pair's distance has changed by more than twice that
        for it in range(solver.iterations):
            if it == 0 or 2.0 * moved >= NEAR_MARGIN:
                select_near(p, sc, pairs, solver, mat, it == 0)
                p.counters[RESELECTIONS] += it > 0
                moved = 0.0
            solve_contacts(p, sc, pairs, solver, mat, it == 0)
            moved += solve_walls(p, sc, solver, mat)
        remember_static_slip(p, sc, pairs, solver, mat)
        fastest = finish(p, sc, f, solver, body, clock + s - begin)
        if s >= settle_from:
            if math.sqrt(fastest) < solver.rest_speed:
                p.counters[REST] += 1
                if p.counters[REST] >= solver.rest_steps:
                    return s + 1
            else:
                p.counters[REST] = 0
    return end
