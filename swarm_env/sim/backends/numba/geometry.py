"""Geometry kernels of the numba backend: formation frame, slot takeovers, topology, coverage.

For one swarm ``b`` each function computes what the numpy reference
(:mod:`swarm_env.sim.backends.numpy`) computes for all swarms at once (the mirrored
function is named in its docstring); see
:mod:`.kernels` for the shared conventions and the constants layout ``C_*``.
"""

from __future__ import annotations

import numpy as np

from swarm_env.sim import coverage
from swarm_env.sim.backends.numba.kernels import (
    C_ALTITUDE,
    C_COLS,
    C_COMM,
    C_FILL_RADIUS,
    C_FILL_TOL,
    C_FVX,
    C_FVY,
    C_ROWS,
    C_SAFE,
    C_SCALES,
    C_SIDE,
    C_SPACING,
    _clip,
)
from swarm_env.sim.jit import compile_in_place

# The coverage functions the kernels call (compiled with them at the end of the module).
_claim_slots = coverage.claim_slots
_assign_surplus = coverage.assign_surplus
_interval_overlap = coverage.interval_overlap
HELPERS = ("_claim_slots", "_assign_surplus", "_interval_overlap")



def update_origin(b, state, alive, slot_of, offsets, origin, locked, step_x, step_y, c):
    """Kernel form of ``coverage.follow_origin`` for swarm b (in place on origin, locked)."""
    n = alive.shape[1]
    spacing = c[C_SPACING]
    px = origin[b, 0] + step_x
    py = origin[b, 1] + step_y
    limit = (0.5 * spacing) ** 2
    lock2 = (coverage.FRAME_LOCK_RADII * c[C_FILL_RADIUS]) ** 2
    hold2 = coverage.FRAME_HOLD_SPEED ** 2
    inlier = np.zeros(n, dtype=np.bool_)
    holding = np.zeros(n, dtype=np.bool_)
    n_alive = 0
    n_in = 0
    n_hold = 0
    for i in range(n):
        if alive[b, i]:
            n_alive += 1
            rx = state[b, i, 0] - offsets[slot_of[b, i], 0]
            ry = state[b, i, 1] - offsets[slot_of[b, i], 1]
            d2 = (rx - px) ** 2 + (ry - py) ** 2
            inlier[i] = d2 < limit
            vx = state[b, i, 3] - c[C_FVX]
            vy = state[b, i, 4] - c[C_FVY]
            holding[i] = d2 < lock2 and vx * vx + vy * vy < hold2
            if inlier[i]:
                n_in += 1
            if holding[i]:
                n_hold += 1
    half = max(n_alive, 1)
    tracking = locked[b] and n_hold > 0
    inliers_only = n_in * 2 >= half
    sx = 0.0
    sy = 0.0
    total = 0.0
    for i in range(n):
        if not alive[b, i]:
            continue
        if tracking:
            if not holding[i]:
                continue
        elif inliers_only and not inlier[i]:
            continue
        sx += state[b, i, 0] - offsets[slot_of[b, i], 0]
        sy += state[b, i, 1] - offsets[slot_of[b, i], 1]
        total += 1.0
    if total > 0:
        origin[b, 0] = sx / total
        origin[b, 1] = sy / total
    else:
        origin[b, 0] = px
        origin[b, 1] = py
    locked[b] = tracking or n_hold * 2 >= half


def _walk(links, start, removed, seen, stack):
    """Mark in ``seen`` the UAVs reachable from ``start`` over ``links`` (N, 4) without
    passing ``removed``; return how many were newly marked (``start`` included)."""
    seen[start] = True
    stack[0] = start
    top = 1
    reached = 1
    while top > 0:
        top -= 1
        u = stack[top]
        for k in range(4):
            v = links[u, k]
            if v >= 0 and v != removed and not seen[v]:
                seen[v] = True
                stack[top] = v
                top += 1
                reached += 1
    return reached


def connected_without(links, alive, removed):
    """Whether the alive UAVs other than ``removed`` form one connected graph.

    ``links`` (N, 4) is each UAV's linked UAV per grid direction (-1 for none); an empty
    or single-node set counts as connected (as ``topology.is_connected``).
    """
    n = alive.shape[0]
    start = -1
    total = 0
    for i in range(n):
        if alive[i] and i != removed:
            total += 1
            if start < 0:
                start = i
    if total <= 1:
        return True
    seen = np.zeros(n, dtype=np.bool_)
    stack = np.empty(n, dtype=np.int64)
    return _walk(links, start, removed, seen, stack) == total


def count_components(links, alive):
    """Connected components of the alive UAVs over ``links`` (N, 4) (``topology.components``)."""
    n = alive.shape[0]
    seen = np.zeros(n, dtype=np.bool_)
    stack = np.empty(n, dtype=np.int64)
    count = 0
    for start in range(n):
        if alive[start] and not seen[start]:
            count += 1
            _walk(links, start, -1, seen, stack)
    return count


def jammed_uavs(b, state, time, jam):
    """Kernel form of ``comm.jammed`` for swarm b: (N,) bool, inside an active zone."""
    n = state.shape[1]
    out = np.zeros(n, dtype=np.bool_)
    t = time[b]
    for z in range(jam.shape[1]):
        start = jam[b, z, 0]
        if not (t >= start - 1e-9 and t < start + jam[b, z, 1] - 1e-9):
            continue
        elapsed = t - start
        cx = jam[b, z, 2] + jam[b, z, 5] * elapsed
        cy = jam[b, z, 3] + jam[b, z, 6] * elapsed
        limit = jam[b, z, 4] * jam[b, z, 4]
        for i in range(n):
            dx = state[b, i, 0] - cx
            dy = state[b, i, 1] - cy
            if dx * dx + dy * dy < limit:
                out[i] = True
    return out


def refresh(b, state, alive, slot_of, origin, time, c, offsets, rank, neighbours, g,
             prev_links, prev_alive, connected_cache, cut_cache, partitions_cache, jam):
    """Kernel form of ``SwarmEngine._refresh`` for swarm b: writes row b of ``g``."""
    n = alive.shape[1]
    n_slots = offsets.shape[0]
    rows = int(c[C_ROWS])
    cols = int(c[C_COLS])
    spacing = c[C_SPACING]
    altitude = c[C_ALTITUDE]
    ox = origin[b, 0]
    oy = origin[b, 1]

    # filled slots, nearest slot, claims (coverage.filled_slots, coverage.claim_slots)
    nearest = np.empty(n, dtype=np.int64)
    on_slot = np.zeros(n, dtype=np.bool_)
    filled = np.zeros(n_slots, dtype=np.bool_)
    claim = False
    n_alive = 0
    for i in range(n):
        rx = state[b, i, 0] - ox
        ry = state[b, i, 1] - oy
        col = _clip(np.rint(rx / spacing), 0.0, cols - 1.0)
        row = _clip(np.rint(ry / spacing), 0.0, rows - 1.0)
        d = np.hypot(rx - spacing * col, ry - spacing * row)
        s = int(row) * cols + int(col)
        nearest[i] = s
        if alive[b, i]:
            n_alive += 1
            if d <= c[C_FILL_RADIUS] and abs(state[b, i, 2] - altitude) <= c[C_FILL_TOL]:
                on_slot[i] = True
                filled[s] = True
                claim = claim or s != slot_of[b, i]
    if claim:
        _claim_slots(slot_of[b], alive[b], nearest, on_slot)

    # target shape and holes (coverage.target_mask)
    n_target = 0
    n_holes = 0
    for s in range(n_slots):
        t = rank[s] >= n_slots - n_alive
        g.target[b, s] = t
        g.holes[b, s] = t and not filled[s]
        if t:
            n_target += 1
            if not filled[s]:
                n_holes += 1

    # footprint coverage (coverage.footprint_coverage), only over reachable slots
    side = c[C_SIDE]
    half0 = 0.5 * side
    best = g.best_overlap[b]
    best[:] = 0.0
    for i in range(n):
        if not alive[b, i]:
            continue
        rx = state[b, i, 0] - ox
        ry = state[b, i, 1] - oy
        half = half0 * _clip(state[b, i, 2] / altitude, 0.0, 2.0) if c[C_SCALES] else half0
        cap = 2.0 * min(half, half0)
        reach = half0 + half
        c_lo = max(np.floor((rx - reach) / spacing - 1e-9), 0.0)
        c_hi = min(np.ceil((rx + reach) / spacing + 1e-9), cols - 1.0)
        r_lo = max(np.floor((ry - reach) / spacing - 1e-9), 0.0)
        r_hi = min(np.ceil((ry + reach) / spacing + 1e-9), rows - 1.0)
        if c_lo > c_hi or r_lo > r_hi:
            continue
        for r in range(int(r_lo), int(r_hi) + 1):
            for cc in range(int(c_lo), int(c_hi) + 1):
                s = r * cols + cc
                area = (_interval_overlap(half0, half, cap, abs(offsets[s, 0] - rx))
                        * _interval_overlap(half0, half, cap, abs(offsets[s, 1] - ry)))
                if area > best[s]:
                    best[s] = area
    covered = 0.0
    for s in range(n_slots):
        best[s] /= side * side
        if g.target[b, s]:
            covered += best[s]
    g.coverage[b] = covered / n_target if n_target > 0 else 1.0

    # pair distances (coverage.pair_distances): near pairs, their count, the minimum.
    # Exact shortcuts: sqrt is monotonic, so the minimum distance is the root of the
    # minimum square; the root is taken only for pairs that can be nearer than `safe`.
    safe = c[C_SAFE]
    screen = safe * safe * (1.0 + 1e-9)
    near = g.near[b]
    near[:, :] = False
    g.near_count[b, :] = 0
    closest = np.inf
    for i in range(n):
        if not alive[b, i]:
            continue
        for j in range(i + 1, n):
            if not alive[b, j]:
                continue
            dx = state[b, i, 0] - state[b, j, 0]
            dy = state[b, i, 1] - state[b, j, 1]
            dz = state[b, i, 2] - state[b, j, 2]
            d2 = dx * dx + dy * dy + dz * dz
            closest = min(closest, d2)
            if d2 < screen and np.sqrt(d2) < safe:
                near[i, j] = True
                near[j, i] = True
                g.near_count[b, i] += 1
                g.near_count[b, j] += 1
    g.min_distance[b] = np.sqrt(closest)

    # owners, links (links.uav_links), cached connectivity and cut vertices
    owner = g.owner[b]
    owner[:] = -1
    for i in range(n):
        if alive[b, i]:
            owner[slot_of[b, i]] = i
    comm = c[C_COMM]
    jammed = jammed_uavs(b, state, time, jam)
    links = prev_links[b]  # (N, 4): the UAV linked in each grid direction, -1 for none
    changed = False
    for i in range(n):
        if alive[b, i] != prev_alive[b, i]:
            changed = True
        for k in range(4):
            j = -1
            t = neighbours[slot_of[b, i], k]
            if alive[b, i] and t >= 0 and owner[t] >= 0 and not jammed[i] and \
                    not jammed[owner[t]]:
                j = owner[t]
                if comm > 0:
                    dx = state[b, i, 0] - state[b, j, 0]
                    dy = state[b, i, 1] - state[b, j, 1]
                    dz = state[b, i, 2] - state[b, j, 2]
                    if dx * dx + dy * dy + dz * dz > comm * comm:
                        j = -1
            if links[i, k] != j:
                links[i, k] = j
                changed = True
    if changed:  # the topology changed: adjacency, connectivity and cut vertices anew
        adjacency = g.adjacency[b]
        adjacency[:, :] = False
        for i in range(n):
            for k in range(4):
                if links[i, k] >= 0:
                    adjacency[i, links[i, k]] = True
        connected_cache[b] = connected_without(links, alive[b], -1)
        for v in range(n):
            cut_cache[b, v] = alive[b, v] and not connected_without(links, alive[b], v)
        partitions_cache[b] = count_components(links, alive[b])
        prev_alive[b] = alive[b]
    g.connected[b] = connected_cache[b]
    g.partitions[b] = partitions_cache[b]

    # slots in the world, distances to the own slot, snapshot of the state
    for s in range(n_slots):
        g.slot_world[b, s, 0] = ox + offsets[s, 0]
        g.slot_world[b, s, 1] = oy + offsets[s, 1]
        g.slot_world[b, s, 2] = altitude
    for i in range(n):
        s = slot_of[b, i]
        g.alive[b, i] = alive[b, i]
        g.slot_of[b, i] = s
        g.cut[b, i] = cut_cache[b, i] and alive[b, i]
        for k in range(3):
            g.pos[b, i, k] = state[b, i, k]
            g.vel[b, i, k] = state[b, i, 3 + k]
            g.att[b, i, k] = state[b, i, 6 + k]
            g.rate[b, i, k] = state[b, i, 9 + k]
        if alive[b, i]:
            ex = state[b, i, 0] - g.slot_world[b, s, 0]
            ey = state[b, i, 1] - g.slot_world[b, s, 1]
            ez = state[b, i, 2] - altitude
            g.slot_distance[b, i] = np.sqrt(ex * ex + ey * ey + ez * ez)
            g.slot_distance_xy[b, i] = np.sqrt(ex * ex + ey * ey)
        else:
            g.slot_distance[b, i] = 0.0
            g.slot_distance_xy[b, i] = 0.0
    total = 0.0
    count = 0
    for i in range(n):
        if alive[b, i] and g.target[b, slot_of[b, i]]:
            total += g.slot_distance_xy[b, i]
            count += 1
    g.formation_error_pct[b] = 100.0 * total / max(count, 1) / spacing
    g.origin[b, 0] = ox
    g.origin[b, 1] = oy
    g.time[b] = time[b]
    _assign_surplus(g.pos[b], g.alive[b], g.slot_of[b], g.target[b], g.owner[b],
                    g.slot_world[b], g.assigned[b])
    return n_holes


KERNELS = (update_origin, _walk, connected_without, count_components, jammed_uavs, refresh)

compile_in_place(globals(), KERNELS, HELPERS)
