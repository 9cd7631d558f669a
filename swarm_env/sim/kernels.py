"""Compiled per-step work of the batched engine: geometry, observations, rewards, metrics.

The numpy modules (:mod:`swarm_env.sim.coverage`, :mod:`swarm_env.sim.topology`,
:mod:`swarm_env.sim.observation`, :mod:`swarm_env.sim.reward` and the metric code of
:mod:`swarm_env.sim.engine`) are the readable reference, vectorised over swarms. This module
computes the same quantities with numba as loops over UAVs inside one ``prange`` loop
over swarms, so one control step of B swarms costs one pass over memory instead of a few
hundred numpy calls (at B = 1 those calls cost 20x the physics). The engine picks it when
``config.backend`` resolves to ``numba``; ``tests/test_kernels.py`` checks that both paths
give the same trajectories, observations, rewards and metrics on episodes with strikes.

Formulas that read the same on arrays and scalars are shared, not copied: the footprint
overlap (:func:`swarm_env.sim.coverage.interval_overlap`), the slot takeover
(:func:`swarm_env.sim.coverage.claim_slots`) and eq. 19 (``dynamics._desired_attitude``) are
the numpy path's own functions, compiled here.
What differs is only the loop structure, plus exact shortcuts: footprint overlaps are
evaluated only for the slots a footprint can reach, the communication graph is kept as
each UAV's four grid links (compared with the last step's to detect a topology change,
and walked instead of a dense matrix product), and square roots of pair distances are
taken only where they can decide something.

Every kernel is compiled on first use and cached on disk (:func:`swarm_env.sim.jit.njit_cached`;
set ``NUMBA_CACHE_DIR`` to move the cache). Each driver exists twice from one source: a
``parallel=True`` build for many swarms and a serial build for a few (thread start-up
costs more than the work at B = 1).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from swarm_env.sim import coverage, dynamics
from swarm_env.sim.jit import njit_cached
from swarm_env.sim.observation import OBS_DIM, OBS_SLICES, VELOCITY_SCALE
from swarm_env.sim.reward import REWARD_TERMS

try:  # numba is a core dependency, but the numpy path keeps working without it
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None

# Fields of the engine's geometry snapshot (``SwarmEngine.geo``), in kernel argument order.
GEOMETRY_FIELDS = (
    "pos", "vel", "att", "rate", "alive", "slot_of", "target", "holes", "coverage",
    "best_overlap", "near", "near_count", "min_distance", "adjacency", "connected", "cut",
    "owner", "slot_world", "slot_distance", "slot_distance_xy", "formation_error_pct",
    "origin", "time", "assigned",
)
Geometry = namedtuple("Geometry", GEOMETRY_FIELDS)

# Layout of the packed float64 constants vector (see :func:`pack_constants`).
(C_ROWS, C_COLS, C_SPACING, C_ALTITUDE, C_FILL_RADIUS, C_FILL_TOL, C_SIDE, C_SCALES,
 C_SAFE, C_COMM, C_DT, C_RESTORED, C_OBS_CLIP, C_FVX, C_FVY, C_WEIGHTS) = range(16)
NUM_CONSTANTS = C_WEIGHTS + len(REWARD_TERMS)

# Start index of each observation block, passed to the kernel as an array so that a
# layout change in observation.py can never meet a stale compiled cache.
OBS_BLOCKS = ("slot_error", "velocity_error", "attitude", "angular_rate", "neighbour_+x",
              "nearest_hole", "assigned_hole", "hole_fraction", "in_target", "trailing_rank",
              "cut_vertex", "formation_velocity", "alive_fraction")
(O_SLOT, O_VEL, O_ATT, O_RATE, O_NBR, O_HOLE, O_ASSIGNED, O_HOLE_FRAC, O_IN_TARGET, O_RANK,
 O_CUT, O_FV, O_ALIVE) = range(len(OBS_BLOCKS))
NEIGHBOUR_BLOCK = 7


if REWARD_TERMS != ("coverage", "holes", "formation", "collision", "connectivity", "effort",
                    "repair"):
    raise RuntimeError("reward terms changed: update swarm_env.sim.kernels._rewards")


def numba_available() -> bool:
    """Whether the compiled kernels can be used."""
    return numba is not None


def pack_constants(config) -> np.ndarray:
    """Float64 vector of the config values the kernels read (layout: ``C_*`` above)."""
    c = np.zeros(NUM_CONSTANTS)
    c[C_ROWS], c[C_COLS] = config.rows, config.cols
    c[C_SPACING], c[C_ALTITUDE] = config.spacing, config.altitude
    c[C_FILL_RADIUS], c[C_FILL_TOL] = config.fill_radius, config.fill_altitude_tolerance
    c[C_SIDE] = config.footprint_side
    c[C_SCALES] = float(config.footprint_scales_with_altitude)
    c[C_SAFE] = config.safe_distance
    c[C_COMM] = -1.0 if config.comm_radius is None else config.comm_radius
    c[C_DT], c[C_RESTORED] = config.control_dt, config.restored_coverage
    c[C_OBS_CLIP] = config.obs_clip
    c[C_FVX], c[C_FVY] = config.formation_velocity
    for k, name in enumerate(REWARD_TERMS):
        c[C_WEIGHTS + k] = getattr(config.reward, name)
    return c


def pack_command_constants(config) -> np.ndarray:
    """Float64 vector ``(mode, accel_limit_xy, accel_limit_z, gravity, torque_limit,
    max_speed (inf when None), control_dt)``."""
    mode = dynamics.MODE_ATTITUDE if config.action_mode == "acceleration" else \
        dynamics.MODE_DIRECT
    max_speed = np.inf if config.max_speed is None else config.max_speed
    return np.array([mode, config.accel_limit_xy, config.accel_limit_z, config.quad.gravity,
                     config.torque_limit, max_speed, config.control_dt], dtype=float)


def observation_layout() -> np.ndarray:
    """Start index of each block of ``OBS_BLOCKS`` in the observation vector, int64."""
    starts = np.array([OBS_SLICES[name].start for name in OBS_BLOCKS], dtype=np.int64)
    nbr = [OBS_SLICES[f"neighbour_{d}"].start for d in ("+x", "-x", "+y", "-y")]
    if np.any(np.diff(nbr) != NEIGHBOUR_BLOCK) or OBS_SLICES["nearest_hole"].stop != \
            starts[O_HOLE] + 4:
        raise RuntimeError("observation layout no longer matches swarm_env.sim.kernels")
    return starts


# --------------------------------------------------------------------- per-swarm pieces
def _clip(x, low, high):
    return min(max(x, low), high)


def _update_origin(b, state, alive, slot_of, offsets, origin, locked, step_x, step_y, c):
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


def _connected_without(links, alive, removed):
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
    return reached == total


def _refresh(b, state, alive, slot_of, origin, time, c, offsets, rank, neighbours, g,
             prev_links, prev_alive, connected_cache, cut_cache):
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

    # owners, links (topology.uav_adjacency), cached connectivity and cut vertices
    owner = g.owner[b]
    owner[:] = -1
    for i in range(n):
        if alive[b, i]:
            owner[slot_of[b, i]] = i
    comm = c[C_COMM]
    links = prev_links[b]  # (N, 4): the UAV linked in each grid direction, -1 for none
    changed = False
    for i in range(n):
        if alive[b, i] != prev_alive[b, i]:
            changed = True
        for k in range(4):
            j = -1
            t = neighbours[slot_of[b, i], k]
            if alive[b, i] and t >= 0 and owner[t] >= 0:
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
        connected_cache[b] = _connected_without(links, alive[b], -1)
        for v in range(n):
            cut_cache[b, v] = alive[b, v] and not _connected_without(links, alive[b], v)
        prev_alive[b] = alive[b]
    g.connected[b] = connected_cache[b]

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


def _rewards(b, g, c, actions, receives, terms, rewards):
    """Kernel form of ``reward.reward_terms`` for swarm b: terms (T, B, N), rewards (B, N)."""
    n = g.alive.shape[1]
    n_target = 0
    n_holes = 0
    for s in range(g.target.shape[1]):
        if g.target[b, s]:
            n_target += 1
        if g.holes[b, s]:
            n_holes += 1
    hole_fraction = n_holes / max(n_target, 1)
    split = 0.0 if g.connected[b] else 1.0
    spacing = c[C_SPACING]
    raw = np.zeros(7)
    for i in range(n):
        raw[:] = 0.0
        if receives[b, i]:
            raw[0] = g.coverage[b]
            raw[1] = -hole_fraction
            if g.target[b, g.slot_of[b, i]]:
                raw[2] = -min(g.slot_distance[b, i] / spacing, 1.0)
            raw[3] = -float(g.near_count[b, i])
            raw[4] = -split
            effort = 0.0
            for k in range(actions.shape[2]):
                effort += actions[b, i, k] * actions[b, i, k]
            raw[5] = -effort
            # raw[6], the repair progress, is added by the engine (reward.repair_progress)
        total = 0.0
        for k in range(7):
            terms[k, b, i] = c[C_WEIGHTS + k] * raw[k]
            total += terms[k, b, i]
        rewards[b, i] = total


def _metrics(b, g, c, n_holes, prev_near, m_min_distance, m_hole_seconds, m_disconnected,
             m_collisions, m_coverage_sum, m_formation_sum, restored):
    """Kernel form of ``SwarmEngine._update_metrics`` (a step, not a reset) for swarm b."""
    dt = c[C_DT]
    m_min_distance[b] = min(m_min_distance[b], g.min_distance[b])
    m_hole_seconds[b] += n_holes * dt
    m_disconnected[b] += (0.0 if g.connected[b] else 1.0) * dt
    n = g.alive.shape[1]
    onsets = 0
    for i in range(n):
        if g.near_count[b, i] > 0:
            for j in range(n):
                if g.near[b, i, j] and not prev_near[b, i, j]:
                    onsets += 1
    prev_near[b] = g.near[b]
    m_collisions[b] += onsets // 2
    m_coverage_sum[b] += g.coverage[b]
    m_formation_sum[b] += g.formation_error_pct[b]
    restored[b] = n_holes == 0 and g.coverage[b] >= c[C_RESTORED]


def _observe(b, row, g, c, layout, rank_fraction, neighbours, out):
    """Kernel form of ``observation.build_observations`` for swarm b: writes out[row]."""
    n = g.alive.shape[1]
    n_slots = g.target.shape[1]
    spacing = c[C_SPACING]
    clip = c[C_OBS_CLIP]
    holes = np.empty(n_slots, dtype=np.int64)
    n_holes = 0
    n_target = 0
    n_alive = 0
    for s in range(n_slots):
        if g.target[b, s]:
            n_target += 1
        if g.holes[b, s]:
            holes[n_holes] = s
            n_holes += 1
    for i in range(n):
        if g.alive[b, i]:
            n_alive += 1
    fv = (c[C_FVX], c[C_FVY], 0.0)
    v = np.zeros(OBS_DIM)
    for i in range(n):
        v[:] = 0.0
        s = g.slot_of[b, i]
        for k in range(3):
            v[layout[O_SLOT] + k] = (g.pos[b, i, k] - g.slot_world[b, s, k]) / spacing
            v[layout[O_VEL] + k] = (g.vel[b, i, k] - fv[k]) / VELOCITY_SCALE
            v[layout[O_ATT] + k] = g.att[b, i, k]
            v[layout[O_RATE] + k] = g.rate[b, i, k] / VELOCITY_SCALE
        for d in range(4):
            t = neighbours[s, d]
            j = g.owner[b, t] if t >= 0 else -1
            if j >= 0 and g.adjacency[b, i, j]:
                o = layout[O_NBR] + NEIGHBOUR_BLOCK * d
                v[o] = 1.0
                for k in range(3):
                    v[o + 1 + k] = (g.pos[b, j, k] - g.pos[b, i, k]) / spacing
                    v[o + 4 + k] = (g.vel[b, j, k] - g.vel[b, i, k]) / VELOCITY_SCALE
        if n_holes > 0:
            best = np.inf
            pick = 0
            for h in range(n_holes):
                dx = g.slot_world[b, holes[h], 0] - g.pos[b, i, 0]
                dy = g.slot_world[b, holes[h], 1] - g.pos[b, i, 1]
                dz = g.slot_world[b, holes[h], 2] - g.pos[b, i, 2]
                d2 = dx * dx + dy * dy + dz * dz
                if d2 < best:
                    best = d2
                    pick = holes[h]
            o = layout[O_HOLE]
            v[o] = 1.0
            for k in range(3):
                v[o + 1 + k] = (g.slot_world[b, pick, k] - g.pos[b, i, k]) / spacing
        a = g.assigned[b, i]
        if a >= 0:
            o = layout[O_ASSIGNED]
            v[o] = 1.0
            for k in range(3):
                v[o + 1 + k] = (g.slot_world[b, a, k] - g.pos[b, i, k]) / spacing
        v[layout[O_HOLE_FRAC]] = n_holes / max(n_target, 1)
        v[layout[O_IN_TARGET]] = 1.0 if g.target[b, s] else 0.0
        v[layout[O_RANK]] = rank_fraction[s]
        v[layout[O_CUT]] = 1.0 if g.cut[b, i] else 0.0
        v[layout[O_FV]] = c[C_FVX] / VELOCITY_SCALE
        v[layout[O_FV] + 1] = c[C_FVY] / VELOCITY_SCALE
        v[layout[O_ALIVE]] = n_alive / n
        for k in range(OBS_DIM):
            out[row, i, k] = _clip(v[k], -clip, clip)


def _prepare(b, actions, alive, state, k, clipped, cmd):
    """Kernel form of the start of ``SwarmEngine.step`` for swarm b: clipped, masked actions
    and physics commands (``SwarmEngine.commands``); returns the first alive UAV with a
    non-finite action, or -1."""
    n = alive.shape[1]
    dim = actions.shape[2]
    bad = -1
    for i in range(n):
        for j in range(dim):
            x = actions[b, i, j]
            if not alive[b, i]:
                x = 0.0
            elif not np.isfinite(x):
                bad = i if bad < 0 else bad
                x = 0.0
            clipped[b, i, j] = _clip(x, -1.0, 1.0)
        if k[0] == dynamics.MODE_ATTITUDE:
            ax, ay = _govern_speed(clipped[b, i, 0] * k[1], clipped[b, i, 1] * k[1],
                                   state[b, i, 3], state[b, i, 4], k[5], k[6])
            thrust, roll, pitch = _desired_attitude(ax, ay, clipped[b, i, 2] * k[2] + k[3],
                                                    0.0, 1.0)
            cmd[b, i, 0] = thrust
            cmd[b, i, 1] = roll
            cmd[b, i, 2] = pitch
            cmd[b, i, 3] = 0.0
        else:
            cmd[b, i, 0] = k[3] * (1.0 + clipped[b, i, 0])
            for j in range(1, 4):
                cmd[b, i, j] = k[4] * clipped[b, i, j]
    return bad


# ----------------------------------------------------------------------------- drivers
def _prepare_driver(actions, alive, state, k, clipped, cmd):
    """Clipped actions and commands of all swarms; flat index of the first bad UAV or -1."""
    first_bad = np.empty(alive.shape[0], dtype=np.int64)
    for b in numba.prange(alive.shape[0]):
        first_bad[b] = _prepare(b, actions, alive, state, k, clipped, cmd)
    for b in range(alive.shape[0]):
        if first_bad[b] >= 0:
            return b * alive.shape[1] + first_bad[b]
    return -1


def _step_driver(state, alive, slot_of, origin, locked, time, c, offsets, rank, neighbours, g,
                 prev_links, prev_alive, connected_cache, cut_cache, actions, receives,
                 terms, rewards, prev_near, m_min_distance, m_hole_seconds, m_disconnected,
                 m_collisions, m_coverage_sum, m_formation_sum, restored):
    """After the physics of a control step: frame, geometry, rewards, metrics of all swarms."""
    step_x = c[C_FVX] * c[C_DT]
    step_y = c[C_FVY] * c[C_DT]
    for b in numba.prange(alive.shape[0]):
        _update_origin(b, state, alive, slot_of, offsets, origin, locked, step_x, step_y, c)
        n_holes = _refresh(b, state, alive, slot_of, origin, time, c, offsets, rank,
                           neighbours, g, prev_links, prev_alive, connected_cache,
                           cut_cache)
        _rewards(b, g, c, actions, receives, terms, rewards)
        _metrics(b, g, c, n_holes, prev_near, m_min_distance, m_hole_seconds, m_disconnected,
                 m_collisions, m_coverage_sum, m_formation_sum, restored)


def _refresh_driver(indices, state, alive, slot_of, origin, time, c, offsets, rank, neighbours,
                    g, prev_links, prev_alive, connected_cache, cut_cache):
    """Geometry of the swarms ``indices`` (after a reset)."""
    for k in numba.prange(indices.shape[0]):
        _refresh(indices[k], state, alive, slot_of, origin, time, c, offsets, rank,
                 neighbours, g, prev_links, prev_alive, connected_cache, cut_cache)


def _observe_driver(indices, g, c, layout, rank_fraction, neighbours, out):
    """Observations of the swarms ``indices`` into ``out`` (len(indices), N, OBS_DIM)."""
    for k in numba.prange(indices.shape[0]):
        _observe(indices[k], k, g, c, layout, rank_fraction, neighbours, out)


_HELPERS = {"_clip": _clip, "_update_origin": _update_origin,
            "_connected_without": _connected_without, "_refresh": _refresh,
            "_rewards": _rewards,
            "_metrics": _metrics, "_observe": _observe, "_prepare": _prepare}
_DRIVERS = {"prepare": _prepare_driver, "step": _step_driver, "refresh": _refresh_driver,
            "observe": _observe_driver}
_compiled: dict[tuple[str, bool], object] = {}

# Swarms from which the parallel build of a driver pays for its thread start-up.
PARALLEL_FROM = 32

if numba is not None:  # compiled lazily, on the first call of a driver
    _claim_slots = njit_cached(coverage.claim_slots)
    _assign_surplus = njit_cached(coverage.assign_surplus)
    _interval_overlap = njit_cached(coverage.interval_overlap)
    _desired_attitude = njit_cached(dynamics._desired_attitude)
    _govern_speed = njit_cached(dynamics._govern_speed)
    for _name, _func in _HELPERS.items():
        globals()[_name] = njit_cached(_func)


def driver(name: str, num_swarms: int):
    """The compiled driver ``name`` (prepare/step/refresh/observe), parallel for many swarms."""
    parallel = num_swarms >= PARALLEL_FROM
    key = (name, parallel)
    if key not in _compiled:
        if numba is None:
            raise RuntimeError("the numba kernels need numba: pip install numba")
        _compiled[key] = njit_cached(_DRIVERS[name], parallel=parallel)
    return _compiled[key]
