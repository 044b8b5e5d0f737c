"""The first simulator's solver, kept as the oracle of tests/sim/test_kernels.py: a straightforward kernel
(full neighbour lists, each particle gathering its own corrections) of the same position-based dynamics as
``powder_codesign.sim.kernels`` (Macklin et al. 2014).

Particle state codes: 0 in the scene, 1 dispensed (fell below the tool), 2 lost (left the scene box).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange  # prange runs serially in a kernel compiled without parallel=True

from powder_codesign.sim.sdf_grid import sample_sdf

IN_SCENE, DISPENSED, LOST = 0, 1, 2

# indices into the per-substep motion schedule
THETA, OMEGA, ALPHA, SHIFT, SHIFT_V, SHIFT_A = range(6)
# indices into the material parameter vector
MU_S, MU_K, COHESION, COHESION_RANGE, WALL_MU_S, WALL_MU_K, DAMPING = range(7)
# indices into the solver settings vector
DT, ITERATIONS, SOR, SHOCK, RADIUS, SKIN, GRAVITY, TIP_X, REMOVE_MARGIN, SCENE_HALF, REST_SPEED, REST_STEPS, \
    BOWL_A, BOWL_B, BOWL_C = range(15)
N_SETTINGS = 15


def _build_neighbours_impl(pos, state, cutoff, nbr, nbr_count):
    """Fill neighbour lists (pairs closer than *cutoff*) with a counting-sort uniform grid."""
    n = pos.shape[0]
    max_nbr = nbr.shape[1]
    lo = np.full(3, 1e30)
    hi = np.full(3, -1e30)
    for i in range(n):
        if state[i] == IN_SCENE:
            for d in range(3):
                lo[d] = min(lo[d], pos[i, d])
                hi[d] = max(hi[d], pos[i, d])
    dims = np.empty(3, dtype=np.int64)
    for d in range(3):
        dims[d] = max(1, int((hi[d] - lo[d]) / cutoff) + 1)
    n_cells = dims[0] * dims[1] * dims[2]
    cell_of = np.empty(n, dtype=np.int64)
    counts = np.zeros(n_cells + 1, dtype=np.int64)
    for i in range(n):
        if state[i] == IN_SCENE:
            cx = int((pos[i, 0] - lo[0]) / cutoff)
            cy = int((pos[i, 1] - lo[1]) / cutoff)
            cz = int((pos[i, 2] - lo[2]) / cutoff)
            c = (cx * dims[1] + cy) * dims[2] + cz
            cell_of[i] = c
            counts[c + 1] += 1
        else:
            cell_of[i] = -1
    for c in range(n_cells):
        counts[c + 1] += counts[c]
    start = counts.copy()
    order = np.empty(counts[n_cells], dtype=np.int64)
    fill = counts[:n_cells].copy()
    for i in range(n):
        c = cell_of[i]
        if c >= 0:
            order[fill[c]] = i
            fill[c] += 1
    cutoff2 = cutoff * cutoff
    for i in prange(n):
        nbr_count[i] = 0
        if state[i] != IN_SCENE:
            continue
        cx = int((pos[i, 0] - lo[0]) / cutoff)
        cy = int((pos[i, 1] - lo[1]) / cutoff)
        cz = int((pos[i, 2] - lo[2]) / cutoff)
        k = 0
        for ax in range(max(cx - 1, 0), min(cx + 2, dims[0])):
            for ay in range(max(cy - 1, 0), min(cy + 2, dims[1])):
                for az in range(max(cz - 1, 0), min(cz + 2, dims[2])):
                    c = (ax * dims[1] + ay) * dims[2] + az
                    for s in range(start[c], start[c + 1]):
                        j = order[s]
                        if j == i:
                            continue
                        dx = pos[i, 0] - pos[j, 0]
                        dy = pos[i, 1] - pos[j, 1]
                        dz = pos[i, 2] - pos[j, 2]
                        if dx * dx + dy * dy + dz * dz < cutoff2:
                            if k < max_nbr:
                                nbr[i, k] = j
                            k += 1  # may exceed the capacity: the caller checks for overflow
        nbr_count[i] = k


def _run_substeps_impl(pos, vel, state, removal, schedule, settings, material, grid, origin, spacing, nbr,
                       nbr_count, build_pos, settle, step_offset, slip):
    """Advance the particles through ``schedule.shape[0]`` substeps.

    :param removal: (n, 7) rows [substep, world x, y, z, world vx, vy, vz] written when a particle leaves.
    :param settle: stop early once every particle in the scene has stayed slower than the rest speed
        for ``REST_STEPS`` substeps.
    :param step_offset: index of the first substep in the caller's clock (stored in ``removal``).
    :param slip: (n, max_neighbours, 3) residual tangential slip of each static contact (per neighbour slot),
        carried between substeps and calls.
    :returns: the number of substeps run.
    """
    n = pos.shape[0]
    dt = settings[DT]
    iters = int(settings[ITERATIONS])
    sor = settings[SOR]
    r = settings[RADIUS]
    d0 = 2.0 * r
    skin = settings[SKIN]
    g = settings[GRAVITY]
    tip = settings[TIP_X]
    shock = settings[SHOCK] / d0
    mu_s, mu_k = material[MU_S], material[MU_K]
    coh, coh_range = material[COHESION], material[COHESION_RANGE]
    wall_mu_s, wall_mu_k = material[WALL_MU_S], material[WALL_MU_K]
    damping = max(0.0, 1.0 - material[DAMPING] * dt)
    rest_speed = settings[REST_SPEED]
    rest_needed = int(settings[REST_STEPS])
    big_a = settings[BOWL_A]
    big_b = settings[BOWL_B]
    big_c = settings[BOWL_C]
    cutoff = d0 + coh_range + skin
    max_nbr = nbr.shape[1]
    pred = np.empty_like(pos)
    delta = np.zeros_like(pos)
    inv_mass = np.ones(n)
    wall_value = np.zeros(n)  # tool SDF at the predicted position, linearised during the iterations
    wall_normal = np.empty((n, 3))
    rest_count = 0
    pen0 = np.zeros((n, max_nbr))  # penetration of each contact at the first iteration: its normal impulse
    old_nbr = np.empty_like(nbr)
    old_count = np.empty_like(nbr_count)
    old_slip = np.empty_like(slip)
    n_sub = schedule.shape[0]
    for s in range(n_sub):
        theta, omega, alpha = schedule[s, THETA], schedule[s, OMEGA], schedule[s, ALPHA]
        shift, shift_v, shift_a = schedule[s, SHIFT], schedule[s, SHIFT_V], schedule[s, SHIFT_A]
        st, ct = math.sin(theta), math.cos(theta)
        # gravity in the tool frame (tool→world is a rotation by θ about +y: x̂ ↦ (cos θ, 0, −sin θ))
        gx, gz = g * st, -g * ct
        # shock propagation: heavier particles lower down along the effective gravity
        gnorm = math.sqrt(gx * gx + gz * gz)
        ux, uz = -gx / gnorm, -gz / gnorm  # "up"
        # ---- predict
        for i in prange(n):
            if state[i] != IN_SCENE:
                continue
            rx = pos[i, 0] - tip
            rz = pos[i, 2]
            ax = gx - shift_a - alpha * rz + omega * omega * rx - 2.0 * omega * vel[i, 2]
            az = gz + alpha * rx + omega * omega * rz + 2.0 * omega * vel[i, 0]
            vx = (vel[i, 0] + ax * dt) * damping
            vy = vel[i, 1] * damping
            vz = (vel[i, 2] + az * dt) * damping
            # near the tool no particle may cross more than its radius per substep (the walls are 0.8 mm,
            # 4.4 r, thick: a particle moving r per substep cannot reach the far side of the SDF)
            if wall_value[i] < 1.0:
                speed = math.sqrt(vx * vx + vy * vy + vz * vz)
                limit = r / dt
                if speed > limit:
                    scale = limit / speed
                    vx *= scale
                    vy *= scale
                    vz *= scale
            vel[i, 0], vel[i, 1], vel[i, 2] = vx, vy, vz
            pred[i, 0] = pos[i, 0] + vx * dt
            pred[i, 1] = pos[i, 1] + vy * dt
            pred[i, 2] = pos[i, 2] + vz * dt
            wall, wx, wy, wz = sample_sdf(grid, origin, spacing, pred[i, 0], pred[i, 1], pred[i, 2])
            wn = math.sqrt(wx * wx + wy * wy + wz * wz)
            wall_value[i] = wall
            if wn > 0.0:
                wall_normal[i, 0], wall_normal[i, 1], wall_normal[i, 2] = wx / wn, wy / wn, wz / wn
            else:
                wall_normal[i, 0], wall_normal[i, 1], wall_normal[i, 2] = 0.0, 0.0, 1.0
            inv_mass[i] = math.exp(shock * (pred[i, 0] * ux + pred[i, 2] * uz)) if shock > 0.0 else 1.0
        # ---- neighbour lists by displacement since the last build
        moved = 0.0
        for i in range(n):
            if state[i] == IN_SCENE:
                dx = pred[i, 0] - build_pos[i, 0]
                dy = pred[i, 1] - build_pos[i, 1]
                dz = pred[i, 2] - build_pos[i, 2]
                moved = max(moved, dx * dx + dy * dy + dz * dz)
        if math.sqrt(moved) > 0.5 * skin:
            old_nbr[:, :] = nbr
            old_count[:] = nbr_count
            old_slip[:, :, :] = slip
            build_neighbours(pred, state, cutoff, nbr, nbr_count)
            # the static contacts' slip follows them into the new lists
            for i in prange(n):
                for k in range(min(nbr_count[i], max_nbr)):
                    j = nbr[i, k]
                    slip[i, k, 0] = slip[i, k, 1] = slip[i, k, 2] = 0.0
                    for q in range(min(old_count[i], max_nbr)):
                        if old_nbr[i, q] == j:
                            slip[i, k, 0] = old_slip[i, q, 0]
                            slip[i, k, 1] = old_slip[i, q, 1]
                            slip[i, k, 2] = old_slip[i, q, 2]
                            break
            for i in range(n):
                build_pos[i, 0], build_pos[i, 1], build_pos[i, 2] = pred[i, 0], pred[i, 1], pred[i, 2]
        # ---- constraint iterations (Jacobi with over-relaxation)
        for it in range(iters):
            for i in prange(n):
                delta[i, 0] = delta[i, 1] = delta[i, 2] = 0.0
                if state[i] != IN_SCENE:
                    continue
                sx = sy = sz = 0.0
                fx = fy = fz = 0.0
                cx = cy = cz = 0.0
                count = 0
                pulls = 0
                for k in range(min(nbr_count[i], max_nbr)):
                    j = nbr[i, k]
                    if it == 0:
                        pen0[i, k] = 0.0
                    if state[j] != IN_SCENE:
                        continue
                    dx = pred[i, 0] - pred[j, 0]
                    dy = pred[i, 1] - pred[j, 1]
                    dz = pred[i, 2] - pred[j, 2]
                    dist2 = dx * dx + dy * dy + dz * dz
                    reach = d0 + coh_range
                    if dist2 >= reach * reach or dist2 <= 1e-24:
                        continue
                    dist = math.sqrt(dist2)
                    nx, ny, nz = dx / dist, dy / dist, dz / dist
                    share = inv_mass[i] / (inv_mass[i] + inv_mass[j])
                    if it == 0:
                        pen0[i, k] = max(d0 - dist, 0.0)
                    if dist < d0:
                        pen = d0 - dist
                        # Coulomb bound from the contact's normal impulse (its initial penetration)
                        fpen = max(pen, pen0[i, k])
                        sx += share * pen * nx
                        sy += share * pen * ny
                        sz += share * pen * nz
                        # friction on the relative tangential displacement of this substep plus the slip
                        # a static contact carried over from earlier substeps (its anchor)
                        rx = (pred[i, 0] - pos[i, 0]) - (pred[j, 0] - pos[j, 0])
                        ry = (pred[i, 1] - pos[i, 1]) - (pred[j, 1] - pos[j, 1])
                        rz = (pred[i, 2] - pos[i, 2]) - (pred[j, 2] - pos[j, 2])
                        rx += slip[i, k, 0]
                        ry += slip[i, k, 1]
                        rz += slip[i, k, 2]
                        rn = rx * nx + ry * ny + rz * nz
                        tx, ty, tz = rx - rn * nx, ry - rn * ny, rz - rn * nz
                        tl = math.sqrt(tx * tx + ty * ty + tz * tz)
                        if tl > 0.0:
                            f = 1.0 if tl < mu_s * fpen else min(mu_k * fpen / tl, 1.0)
                            fx -= share * f * tx
                            fy -= share * f * ty
                            fz -= share * f * tz
                        count += 1
                    elif coh > 0.0:  # cohesive pulls are averaged apart from the contacts
                        gap = dist - d0
                        cx -= share * coh * gap * nx
                        cy -= share * coh * gap * ny
                        cz -= share * coh * gap * nz
                        pulls += 1
                if count > 0:
                    delta[i, 0] = sor * (sx + fx) / count
                    delta[i, 1] = sor * (sy + fy) / count
                    delta[i, 2] = sor * (sz + fz) / count
                if pulls > 0:
                    delta[i, 0] += sor * cx / pulls
                    delta[i, 1] += sor * cy / pulls
                    delta[i, 2] += sor * cz / pulls
            for i in prange(n):
                if state[i] != IN_SCENE:
                    continue
                px = pred[i, 0] + delta[i, 0]
                py = pred[i, 1] + delta[i, 1]
                pz = pred[i, 2] + delta[i, 2]
                # the tool: project out of the wall (SDF linearised about the predicted position), with
                # friction against the tool, which is static in this frame
                wx, wy, wz = wall_normal[i, 0], wall_normal[i, 1], wall_normal[i, 2]
                wall = wall_value[i] + wx * delta[i, 0] + wy * delta[i, 1] + wz * delta[i, 2]
                if wall < r and wall_value[i] < 2.0 * r:
                    pen = r - wall
                    px += pen * wx
                    py += pen * wy
                    pz += pen * wz
                    wall_value[i] = r
                    rx, ry, rz = px - pos[i, 0], py - pos[i, 1], pz - pos[i, 2]
                    rn = rx * wx + ry * wy + rz * wz
                    tx, ty, tz = rx - rn * wx, ry - rn * wy, rz - rn * wz
                    tl = math.sqrt(tx * tx + ty * ty + tz * tz)
                    if tl > 0.0:
                        f = 1.0 if tl < wall_mu_s * pen else min(wall_mu_k * pen / tl, 1.0)
                        px -= f * tx
                        py -= f * ty
                        pz -= f * tz
                else:
                    wall_value[i] = wall
                pred[i, 0], pred[i, 1], pred[i, 2] = px, py, pz
        # ---- static friction: a contact that held keeps its residual tangential slip, which the next
        # substeps correct (a Jacobi pass removes only part of it, and without memory the remainder
        # would become velocity and creep); a contact that slid or opened forgets it
        for i in prange(n):
            if state[i] != IN_SCENE:
                continue
            for k in range(min(nbr_count[i], max_nbr)):
                j = nbr[i, k]
                ox, oy, oz = slip[i, k, 0], slip[i, k, 1], slip[i, k, 2]
                slip[i, k, 0] = slip[i, k, 1] = slip[i, k, 2] = 0.0
                if state[j] != IN_SCENE or pen0[i, k] <= 0.0:
                    continue
                dx = pred[i, 0] - pred[j, 0]
                dy = pred[i, 1] - pred[j, 1]
                dz = pred[i, 2] - pred[j, 2]
                dist2 = dx * dx + dy * dy + dz * dz
                if dist2 >= (d0 * 1.02) ** 2 or dist2 <= 1e-24:
                    continue
                dist = math.sqrt(dist2)
                nx, ny, nz = dx / dist, dy / dist, dz / dist
                rx = (pred[i, 0] - pos[i, 0]) - (pred[j, 0] - pos[j, 0]) + ox
                ry = (pred[i, 1] - pos[i, 1]) - (pred[j, 1] - pos[j, 1]) + oy
                rz = (pred[i, 2] - pos[i, 2]) - (pred[j, 2] - pos[j, 2]) + oz
                rn = rx * nx + ry * ny + rz * nz
                tx, ty, tz = rx - rn * nx, ry - rn * ny, rz - rn * nz
                if tx * tx + ty * ty + tz * tz <= (mu_s * pen0[i, k]) ** 2:
                    slip[i, k, 0], slip[i, k, 1], slip[i, k, 2] = tx, ty, tz
        z_centre = st * tip - st * shift
        z_low = z_centre - math.sqrt((big_a * st) ** 2 + (big_c * ct) ** 2) - settings[REMOVE_MARGIN]
        half = settings[SCENE_HALF]
        fastest = 0.0
        for i in prange(n):
            if state[i] != IN_SCENE:
                continue
            vx = (pred[i, 0] - pos[i, 0]) / dt
            vy = (pred[i, 1] - pos[i, 1]) / dt
            vz = (pred[i, 2] - pos[i, 2]) / dt
            vel[i, 0], vel[i, 1], vel[i, 2] = vx, vy, vz
            pos[i, 0], pos[i, 1], pos[i, 2] = pred[i, 0], pred[i, 1], pred[i, 2]
            speed2 = vx * vx + vy * vy + vz * vz
            rx = pos[i, 0] - tip
            zw = -st * rx + ct * pos[i, 2] - st * shift
            far = abs(pos[i, 0]) > half or abs(pos[i, 1]) > half or abs(pos[i, 2]) > half
            # in free fall clear of the tool: below the rim, outside the bowl, away from any wall and
            # falling — nothing but the vial lies below, so it has left (no need to follow its fall)
            falling = -st * (vx + omega * pos[i, 2]) + ct * (vz - omega * rx) - st * shift_v < 0.0
            clear = (pos[i, 2] < 0.0 and wall_value[i] > 3.0 * r and falling
                     and (pos[i, 0] / big_a) ** 2 + (pos[i, 1] / big_b) ** 2 + (pos[i, 2] / big_c) ** 2 > 1.0)
            if zw < z_low or far or clear:
                state[i] = LOST if far else DISPENSED
                # world position and velocity (rigid-body velocity of the frame plus the relative one)
                xw = ct * rx + st * pos[i, 2] + ct * shift
                vrx = vx + omega * pos[i, 2]
                vrz = vz - omega * rx
                removal[i, 0] = step_offset + s
                removal[i, 1] = xw
                removal[i, 2] = pos[i, 1]
                removal[i, 3] = zw
                removal[i, 4] = ct * vrx + st * vrz + ct * shift_v
                removal[i, 5] = vy
                removal[i, 6] = -st * vrx + ct * vrz - st * shift_v
            else:
                fastest = max(fastest, speed2)
        if settle:
            if math.sqrt(fastest) < rest_speed:
                rest_count += 1
                if rest_count >= rest_needed:
                    return s + 1
            else:
                rest_count = 0
    return n_sub


build_neighbours = njit(error_model="numpy")(_build_neighbours_impl)
run_substeps = njit(error_model="numpy")(_run_substeps_impl)


def settings_vector(config, bowl_a: float, bowl_b: float, bowl_c: float, tip_x: float,
                    scene_half: float = 60.0) -> np.ndarray:
    """The first simulator's settings array for a tool with outer semi-axes (a, b, c) and tip at tip_x."""
    v = np.zeros(N_SETTINGS)
    v[DT], v[ITERATIONS], v[SOR], v[SHOCK] = config.dt, config.iterations, config.sor, config.shock
    v[RADIUS], v[SKIN], v[GRAVITY], v[TIP_X] = config.radius_mm, config.skin * config.radius_mm, 9810.0, tip_x
    v[REMOVE_MARGIN], v[SCENE_HALF], v[REST_SPEED] = config.remove_margin, scene_half, config.rest_speed
    v[REST_STEPS] = max(1, round(config.rest_time / config.dt))
    v[BOWL_A], v[BOWL_B], v[BOWL_C] = bowl_a, bowl_b, bowl_c
    return v


def material_vector(params) -> np.ndarray:
    """The first simulator's material array."""
    return np.array([params.friction_static, min(params.friction_dynamic, params.friction_static), params.cohesion,
                     params.cohesion_range, params.wall_friction_static,
                     min(params.wall_friction_dynamic, params.wall_friction_static), params.damping])
