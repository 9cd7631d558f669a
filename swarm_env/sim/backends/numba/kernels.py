"""Per-swarm kernels of the numba backend: the numpy reference as loops over UAVs.

Each function here computes, for one swarm ``b``, what the numpy reference
(:mod:`swarm_env.sim.backends.numpy`) computes for all swarms at once (the function it
mirrors is named in its docstring); the drivers of :mod:`.backend` run them inside one
``prange`` loop over swarms, so one control step of B swarms is one pass over memory
instead of a few hundred numpy calls (at B = 1 those calls cost 20x the physics). Written
in numba's subset of Python and compiled on first use.

Formulas that read the same on arrays and scalars are shared, not copied: the footprint
overlap (:func:`swarm_env.sim.coverage.interval_overlap`), the slot takeover
(:func:`~swarm_env.sim.coverage.claim_slots`), the surplus matching
(:func:`~swarm_env.sim.coverage.assign_surplus`), the repair potential
(:func:`swarm_env.sim.reward.repair_potential`), eq. 19 and the speed limit
(``dynamics._desired_attitude``, ``dynamics._govern_speed``) are the reference's own
functions, compiled. What differs is the loop structure, plus exact shortcuts: footprint
overlaps only for the slots a footprint can reach, the communication graph kept as each
UAV's four grid links (compared with the last step's to detect a topology change, and
walked instead of a dense matrix product), and square roots of pair distances only where
they can decide something.

``g`` is the backend's :class:`~swarm_env.sim.geometry.Geometry` and ``c`` the packed
constants whose layout is the ``C_*`` indices below. The geometry kernels (frame, slot
takeovers, topology, coverage) are in :mod:`.geometry`.
"""

from __future__ import annotations

import numpy as np

from swarm_env.sim import dynamics, reward
from swarm_env.sim.jit import compile_in_place
from swarm_env.sim.observation import OBS_DIM, VELOCITY_SCALE
from swarm_env.sim.reward import REWARD_TERMS

# The reference functions the kernels call (compiled with them at the end of the module).
_desired_attitude = dynamics._desired_attitude
_govern_speed = dynamics._govern_speed
_repair_potential = reward.repair_potential
HELPERS = ("_desired_attitude", "_govern_speed", "_repair_potential")


# Layout of the packed float64 constants vector (backend.pack_constants).
(C_ROWS, C_COLS, C_SPACING, C_ALTITUDE, C_FILL_RADIUS, C_FILL_TOL, C_SIDE, C_SCALES,
 C_SAFE, C_COMM, C_DT, C_RESTORED, C_OBS_CLIP, C_FVX, C_FVY, C_MODE, C_ACCEL_XY,
 C_ACCEL_Z, C_GRAVITY, C_TORQUE, C_MAX_SPEED, C_GROUND, C_ENVELOPE, C_LOSS, C_LATENCY,
 C_HOLD, C_SENSE, C_KNOWLEDGE, C_WEIGHTS) = range(29)
CRASHED, OUT_OF_BOUNDS = 2, 3  # death causes (swarm_env.sim.backends.base.DEATH_CAUSES)
NUM_CONSTANTS = C_WEIGHTS + len(REWARD_TERMS)

# Start index of each observation block, passed to the kernel as an array (``layout``) so
# that a layout change in observation.py can never meet a stale compiled cache.
OBS_BLOCKS = ("slot_error", "velocity_error", "attitude", "angular_rate", "neighbour_+x",
              "nearest_hole", "assigned_hole", "hole_fraction", "in_target", "trailing_rank",
              "cut_vertex", "formation_velocity", "alive_fraction")
(O_SLOT, O_VEL, O_ATT, O_RATE, O_NBR, O_HOLE, O_ASSIGNED, O_HOLE_FRAC, O_IN_TARGET, O_RANK,
 O_CUT, O_FV, O_ALIVE) = range(len(OBS_BLOCKS))
NEIGHBOUR_BLOCK = 7

if REWARD_TERMS != ("coverage", "holes", "formation", "collision", "connectivity", "effort",
                    "repair", "unfilled", "rematch"):
    raise RuntimeError("reward terms changed: update swarm_env.sim.backends.numba.kernels.rewards")


def _clip(x, low, high):
    return min(max(x, low), high)


def envelope(b, state, alive, slot_of, origin, offsets, c, lost):
    """Kernel form of ``NumpyBackend._envelope`` for swarm b: ends (alive = False) the UAVs
    below the ground or outside the envelope radius, with their cause in ``lost``."""
    n = alive.shape[1]
    px = origin[b, 0] + c[C_FVX] * c[C_DT]
    py = origin[b, 1] + c[C_FVY] * c[C_DT]
    radius2 = c[C_ENVELOPE] * c[C_ENVELOPE]
    for i in range(n):
        lost[b, i] = 0
        if not alive[b, i]:
            continue
        if state[b, i, 2] < c[C_GROUND]:
            lost[b, i] = CRASHED
        else:
            dx = state[b, i, 0] - px - offsets[slot_of[b, i], 0]
            dy = state[b, i, 1] - py - offsets[slot_of[b, i], 1]
            dz = state[b, i, 2] - c[C_ALTITUDE]
            if dx * dx + dy * dy + dz * dz > radius2:
                lost[b, i] = OUT_OF_BOUNDS
        if lost[b, i] > 0:
            alive[b, i] = False


def rewards(b, g, c, actions, receives, repair_slot, repair_before, terms, out):
    """Kernel form of ``reward.reward_terms`` with ``reward.repair_progress`` for swarm b:
    weighted terms (T, B, N) and their sum (B, N)."""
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
    raw = np.zeros(9)
    for i in range(n):
        raw[:] = 0.0
        if receives[b, i]:
            raw[0] = g.coverage[b]
            raw[1] = -hole_fraction
            if g.target[b, g.slot_of[b, i]]:
                raw[2] = -min(g.slot_distance[b, i] / spacing, 1.0)
            if g.alive[b, i] and (not g.target[b, g.slot_of[b, i]]
                                  or g.holes[b, g.slot_of[b, i]]):
                raw[7] = -1.0
            raw[3] = -float(g.near_count[b, i])
            raw[4] = -split
            effort = 0.0
            for k in range(actions.shape[2]):
                effort += actions[b, i, k] * actions[b, i, k]
            raw[5] = -effort
            h = repair_slot[b, i]
            if h >= 0:  # potential-based progress towards the hole flown to
                dx = g.slot_world[b, h, 0] - g.pos[b, i, 0]
                dy = g.slot_world[b, h, 1] - g.pos[b, i, 1]
                dz = g.slot_world[b, h, 2] - g.pos[b, i, 2]
                after = np.sqrt(dx * dx + dy * dy + dz * dz)
                phi_after = _repair_potential(after, spacing, c[C_FILL_RADIUS])
                raw[6] = (_repair_potential(repair_before[b, i], spacing, c[C_FILL_RADIUS])
                          - phi_after)
                now = g.assigned[b, i]  # the potential left, to the hole matched now
                phi_now = 0.0
                if now >= 0:
                    dx = g.slot_world[b, now, 0] - g.pos[b, i, 0]
                    dy = g.slot_world[b, now, 1] - g.pos[b, i, 1]
                    dz = g.slot_world[b, now, 2] - g.pos[b, i, 2]
                    phi_now = _repair_potential(np.sqrt(dx * dx + dy * dy + dz * dz), spacing,
                                                c[C_FILL_RADIUS])
                raw[8] = phi_after - phi_now
        total = 0.0
        for k in range(9):
            terms[k, b, i] = c[C_WEIGHTS + k] * raw[k]
            total += terms[k, b, i]
        out[b, i] = total


def accumulate(b, g, c, n_holes, time, prev_near, m_min_distance, m_hole_seconds,
               m_hole_seconds_after, m_first_strike, m_disconnected, m_collisions,
               m_coverage_sum, m_formation_sum, m_restored, m_restored_since):
    """Kernel form of ``NumpyBackend._accumulate`` for swarm b (a step, not a reset)."""
    dt = c[C_DT]
    m_min_distance[b] = min(m_min_distance[b], g.min_distance[b])
    m_hole_seconds[b] += n_holes * dt
    if time[b] > m_first_strike[b]:
        m_hole_seconds_after[b] += n_holes * dt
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
    restored = n_holes == 0 and g.coverage[b] >= c[C_RESTORED]
    if not restored:
        m_restored_since[b] = np.inf
    elif not m_restored[b]:
        m_restored_since[b] = time[b]
    m_restored[b] = restored


def observe(b, row, g, c, layout, rank_fraction, neighbours, out):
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


def prepare(b, actions, alive, state, g, c, clipped, cmd, receives, repair_slot,
            repair_before):
    """Kernel form of ``NumpyBackend.prepare`` for swarm b: clipped, masked actions, physics
    commands (``NumpyBackend.physics_commands``), the rewarded UAVs and their repair
    targets; returns the first alive UAV with a non-finite action, or -1."""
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
        if c[C_MODE] == dynamics.MODE_ATTITUDE:
            ax, ay = _govern_speed(clipped[b, i, 0] * c[C_ACCEL_XY],
                                   clipped[b, i, 1] * c[C_ACCEL_XY], state[b, i, 3],
                                   state[b, i, 4], c[C_MAX_SPEED], c[C_DT])
            thrust, roll, pitch = _desired_attitude(
                ax, ay, clipped[b, i, 2] * c[C_ACCEL_Z] + c[C_GRAVITY], 0.0, 1.0)
            cmd[b, i, 0] = thrust
            cmd[b, i, 1] = roll
            cmd[b, i, 2] = pitch
            cmd[b, i, 3] = 0.0
        else:
            cmd[b, i, 0] = c[C_GRAVITY] * (1.0 + clipped[b, i, 0])
            for j in range(1, 4):
                cmd[b, i, j] = c[C_TORQUE] * clipped[b, i, j]
        receives[b, i] = alive[b, i]
        h = g.assigned[b, i] if alive[b, i] else -1
        repair_slot[b, i] = h
        if h >= 0:
            dx = g.slot_world[b, h, 0] - g.pos[b, i, 0]
            dy = g.slot_world[b, h, 1] - g.pos[b, i, 1]
            dz = g.slot_world[b, h, 2] - g.pos[b, i, 2]
            repair_before[b, i] = np.sqrt(dx * dx + dy * dy + dz * dz)
        else:
            repair_before[b, i] = 0.0
    return bad


KERNELS = (_clip, envelope, rewards, accumulate, observe, prepare)

compile_in_place(globals(), KERNELS, HELPERS)
