"""Communication kernels of the numba backend: messages, heard neighbours, sensing,
relayed knowledge, and the local observation.

For one swarm ``b`` each function computes what the numpy reference computes for all
swarms at once: :func:`exchange` mirrors ``swarm_env.sim.comm.exchange`` (its loss draws
are that module's own :func:`~swarm_env.sim.comm.unit_draw`, compiled), and
:func:`observe_local` mirrors ``swarm_env.sim.local_observation.build_local_observations``
with :mod:`swarm_env.sim.knowledge`'s belief rules. The loop structure differs: each UAV
walks its four grid directions instead of (N, N) tables, and with latency 0 the knowledge
floods by in-place sweeps whose direction alternates (a grid converges in a few; the
numpy reference iterates whole-table merges), which reach the same fixed point because
every merge keeps the newest stamp and one stamp is one sensed fact. See :mod:`.kernels`
for the constants layout ``C_*``.
"""

from __future__ import annotations

import numpy as np

from swarm_env.sim import comm
from swarm_env.sim.backends.numba.kernels import (
    C_ALTITUDE,
    C_COLS,
    C_DT,
    C_FVX,
    C_FVY,
    C_HOLD,
    C_KNOWLEDGE,
    C_LATENCY,
    C_LOSS,
    C_OBS_CLIP,
    C_ROWS,
    C_SENSE,
    C_SPACING,
    _clip,
)
from swarm_env.sim.jit import compile_in_place, njit_cached, numba
from swarm_env.sim.local_observation import LOCAL_OBS_DIM
from swarm_env.sim.observation import VELOCITY_SCALE

# The reference's scalar-style helpers, compiled (unit_draw calls mix64 by name).
_link_counter = comm.link_counter
_unit_draw = comm.unit_draw
if numba is not None:
    _link_counter = njit_cached(comm.link_counter)
    _unit_draw = njit_cached(comm.unit_draw,
                             namespace={**vars(comm), "mix64": njit_cached(comm.mix64)})

# Start of each local observation block, passed as an array (``layout``).
LOCAL_BLOCKS = ("slot_error", "velocity_error", "attitude", "angular_rate", "heard_+x",
                "believed_hole_fraction", "believed_surplus", "trailing_rank",
                "nearest_believed_hole", "matched_hole", "formation_velocity")
(L_SLOT, L_VEL, L_ATT, L_RATE, L_HEARD, L_HOLE_FRAC, L_SURPLUS, L_RANK, L_NEAREST,
 L_MATCHED, L_FV) = range(len(LOCAL_BLOCKS))
HEARD_BLOCK = 8


def commit(b, step, g, cm):
    """Kernel form of ``comm._commit`` for swarm b: what the last step left, kept."""
    if cm.step[b] == step:
        return
    cm.held_uav[b] = cm.next_uav[b]
    cm.held_sent[b] = cm.next_sent[b]
    cm.held_arrived[b] = cm.next_arrived[b]
    cm.held_pos[b] = cm.next_pos[b]
    cm.held_vel[b] = cm.next_vel[b]
    cm.base_owner[b] = g.known_owner[b]
    cm.base_time[b] = g.known_time[b]
    cm.step[b] = step


def exchange(b, steps, time, g, links, neighbours, cm, c):
    """Kernel form of ``comm.exchange`` for swarm b; ``links`` (B, N, 4) the UAV each
    UAV is physically linked to per grid direction (-1: none), as the geometry kernel
    left it for this step."""
    n = g.alive.shape[1]
    loss = c[C_LOSS]
    latency = int(c[C_LATENCY])
    hold = int(c[C_HOLD])
    dt = c[C_DT]
    step = steps[b]
    commit(b, step, g, cm)
    R = cm.ring_from.shape[1]
    ring = step % R
    due = (step - latency) % R
    current = np.empty((n, 4), dtype=np.int64)
    sent = 0
    delivered = 0
    dropped = 0
    blocked = 0
    for i in range(n):
        for k in range(4):
            j = -1
            if g.alive[b, i]:
                t = neighbours[g.slot_of[b, i], k]
                if t >= 0:
                    j = g.owner[b, t]
            current[i, k] = j
            cm.ring_from[b, ring, i, k] = -1
            if j < 0:
                continue
            sent += 1
            if links[b, i, k] != j:
                blocked += 1
            elif loss > 0 and _unit_draw(cm.key[b], _link_counter(step, i, k, n)) < loss:
                dropped += 1
            else:
                delivered += 1
                cm.ring_from[b, ring, i, k] = j
        for d in range(3):
            cm.ring_pos[b, ring, i, d] = g.pos[b, i, d]
            cm.ring_vel[b, ring, i, d] = g.vel[b, i, d]
    g.messages_sent[b] = sent
    g.messages_delivered[b] = delivered
    g.messages_dropped[b] = dropped
    g.messages_blocked[b] = blocked
    arrived = cm.ring_from[b, due]
    for i in range(n):
        for k in range(4):
            j = current[i, k]
            found = False
            if j >= 0:
                for m in range(4):
                    if arrived[i, m] == j:
                        found = True
            if found:
                cm.next_uav[b, i, k] = j
                cm.next_sent[b, i, k] = step - latency
                cm.next_arrived[b, i, k] = step
                for d in range(3):
                    cm.next_pos[b, i, k, d] = cm.ring_pos[b, due, j, d]
                    cm.next_vel[b, i, k, d] = cm.ring_vel[b, due, j, d]
            else:
                cm.next_uav[b, i, k] = j if cm.held_uav[b, i, k] == j else -1
                cm.next_sent[b, i, k] = cm.held_sent[b, i, k]
                cm.next_arrived[b, i, k] = cm.held_arrived[b, i, k]
                for d in range(3):
                    cm.next_pos[b, i, k, d] = cm.held_pos[b, i, k, d]
                    cm.next_vel[b, i, k, d] = cm.held_vel[b, i, k, d]
            heard = cm.next_uav[b, i, k] >= 0 and step - cm.next_arrived[b, i, k] <= hold
            g.heard[b, i, k] = heard
            if heard:
                age = step - cm.next_sent[b, i, k]
                g.heard_uav[b, i, k] = cm.next_uav[b, i, k]
                g.heard_age[b, i, k] = age
                for d in range(3):
                    g.heard_vel[b, i, k, d] = cm.next_vel[b, i, k, d]
                    g.heard_pos[b, i, k, d] = (cm.next_pos[b, i, k, d]
                                               + cm.next_vel[b, i, k, d] * (age * dt))
            else:
                g.heard_uav[b, i, k] = -1
                g.heard_age[b, i, k] = 0
                for d in range(3):
                    g.heard_vel[b, i, k, d] = 0.0
                    g.heard_pos[b, i, k, d] = 0.0
    if c[C_KNOWLEDGE] > 0:
        g.known_owner[b] = cm.base_owner[b]
        g.known_time[b] = cm.base_time[b]
        if step > 0:
            sense(b, time, g, c)
        if latency == 0:
            flood(b, g, arrived)
        else:
            merge(b, g, arrived, cm.ring_owner[b, due], cm.ring_time[b, due])
            cm.ring_owner[b, ring] = g.known_owner[b]
            cm.ring_time[b, ring] = g.known_time[b]
    g.plan_origin[b, 0] = cm.plan_start[b, 0] + c[C_FVX] * time[b]
    g.plan_origin[b, 1] = cm.plan_start[b, 1] + c[C_FVY] * time[b]


def accumulate_comm(b, g, m):
    """The message counts and partitions of swarm b's step into its accumulators (the
    communication part of ``NumpyBackend._accumulate``)."""
    m.messages_sent[b] += g.messages_sent[b]
    m.messages_delivered[b] += g.messages_delivered[b]
    m.messages_dropped[b] += g.messages_dropped[b]
    m.messages_blocked[b] += g.messages_blocked[b]
    m.partitions_sum[b] += g.partitions[b]
    m.partitions_max[b] = max(m.partitions_max[b], g.partitions[b])


def sense(b, time, g, c):
    """Kernel form of ``comm._sense``: slots within the sensing radius, and the own slot."""
    n = g.alive.shape[1]
    cols = int(c[C_COLS])
    rows = int(c[C_ROWS])
    spacing = c[C_SPACING]
    radius = c[C_SENSE]
    limit = radius * radius
    t = time[b]
    for i in range(n):
        if not g.alive[b, i]:
            continue
        rx = g.pos[b, i, 0] - g.origin[b, 0]
        ry = g.pos[b, i, 1] - g.origin[b, 1]
        c_lo = int(max(np.floor((rx - radius) / spacing) - 1.0, 0.0))
        c_hi = int(min(np.ceil((rx + radius) / spacing) + 1.0, cols - 1.0))
        r_lo = int(max(np.floor((ry - radius) / spacing) - 1.0, 0.0))
        r_hi = int(min(np.ceil((ry + radius) / spacing) + 1.0, rows - 1.0))
        for row in range(r_lo, r_hi + 1):
            for col in range(c_lo, c_hi + 1):
                s = row * cols + col
                dx = g.pos[b, i, 0] - g.slot_world[b, s, 0]
                dy = g.pos[b, i, 1] - g.slot_world[b, s, 1]
                if dx * dx + dy * dy <= limit:
                    g.known_owner[b, i, s] = g.owner[b, s]
                    g.known_time[b, i, s] = t
        g.known_owner[b, i, g.slot_of[b, i]] = i
        g.known_time[b, i, g.slot_of[b, i]] = t


def merge(b, g, senders, tables_owner, tables_time):
    """Kernel form of ``comm._merge``: the senders' tables (N, S) into each alive UAV's."""
    n = g.alive.shape[1]
    n_slots = g.known_owner.shape[2]
    for i in range(n):
        if not g.alive[b, i]:
            continue
        for m in range(4):
            j = senders[i, m]
            if j < 0:
                continue
            for s in range(n_slots):
                if tables_time[j, s] > g.known_time[b, i, s]:
                    g.known_time[b, i, s] = tables_time[j, s]
                    g.known_owner[b, i, s] = tables_owner[j, s]


def flood(b, g, sends):
    """Kernel form of ``comm._flood``: merges over the delivered links, in place, sweeping
    the UAVs forwards and backwards until a sweep changes nothing."""
    n = g.alive.shape[1]
    n_slots = g.known_owner.shape[2]
    changed = True
    sweep = 0
    while changed:
        changed = False
        for step in range(n):
            i = step if sweep % 2 == 0 else n - 1 - step
            if not g.alive[b, i]:
                continue
            for m in range(4):
                j = sends[i, m]
                if j < 0:
                    continue
                for s in range(n_slots):
                    if g.known_time[b, j, s] > g.known_time[b, i, s]:
                        g.known_time[b, i, s] = g.known_time[b, j, s]
                        g.known_owner[b, i, s] = g.known_owner[b, j, s]
                        changed = True
        sweep += 1


def _own_hole(b, i, g, rank, offsets, surplus, holes):
    """``knowledge.own_hole`` of UAV i (its table, row i of ``g.known_owner``): greedy
    closest pair first until its own slot is matched; ``surplus``, ``holes`` (S,) scratch."""
    n_slots = rank.shape[0]
    own = g.slot_of[b, i]
    dead = 0
    for s in range(n_slots):
        if g.known_owner[b, i, s] < 0:
            dead += 1
    for s in range(n_slots):
        target = rank[s] >= dead
        holes[s] = target and g.known_owner[b, i, s] < 0
        surplus[s] = not target and g.known_owner[b, i, s] >= 0
    if not surplus[own]:
        return -1
    while True:
        best = np.inf
        pick_s = -1
        pick_h = -1
        for s in range(n_slots):
            if not surplus[s]:
                continue
            for h in range(n_slots):
                if not holes[h]:
                    continue
                dx = offsets[h, 0] - offsets[s, 0]
                dy = offsets[h, 1] - offsets[s, 1]
                d2 = dx * dx + dy * dy
                if d2 < best:
                    best = d2
                    pick_s = s
                    pick_h = h
        if pick_s < 0:
            return -1
        if pick_s == own:
            return pick_h
        surplus[pick_s] = False
        holes[pick_h] = False


def observe_local(b, row, g, c, layout, rank, rank_fraction, offsets, out):
    """Kernel form of ``local_observation.build_local_observations`` for swarm b: out[row]."""
    n = g.alive.shape[1]
    n_slots = rank.shape[0]
    spacing = c[C_SPACING]
    altitude = c[C_ALTITUDE]
    clip = c[C_OBS_CLIP]
    dt = c[C_DT]
    fv = (c[C_FVX], c[C_FVY], 0.0)
    plan = np.empty((n_slots, 3))
    for s in range(n_slots):
        plan[s, 0] = g.plan_origin[b, 0] + offsets[s, 0]
        plan[s, 1] = g.plan_origin[b, 1] + offsets[s, 1]
        plan[s, 2] = altitude
    surplus = np.empty(n_slots, dtype=np.bool_)
    holes = np.empty(n_slots, dtype=np.bool_)
    v = np.zeros(LOCAL_OBS_DIM)
    for i in range(n):
        v[:] = 0.0
        own = g.slot_of[b, i]
        for k in range(3):
            v[layout[L_SLOT] + k] = (g.pos[b, i, k] - plan[own, k]) / spacing
            v[layout[L_VEL] + k] = (g.vel[b, i, k] - fv[k]) / VELOCITY_SCALE
            v[layout[L_ATT] + k] = g.att[b, i, k]
            v[layout[L_RATE] + k] = g.rate[b, i, k] / VELOCITY_SCALE
        for d in range(4):
            if g.heard[b, i, d]:
                o = layout[L_HEARD] + HEARD_BLOCK * d
                v[o] = 1.0
                for k in range(3):
                    v[o + 1 + k] = (g.heard_pos[b, i, d, k] - g.pos[b, i, k]) / spacing
                    v[o + 4 + k] = (g.heard_vel[b, i, d, k] - g.vel[b, i, k]) / VELOCITY_SCALE
                v[o + 7] = g.heard_age[b, i, d] * dt
        dead = 0
        for s in range(n_slots):
            if g.known_owner[b, i, s] < 0:
                dead += 1
        n_target = 0
        n_holes = 0
        best = np.inf
        pick = -1
        for s in range(n_slots):
            if rank[s] >= dead:
                n_target += 1
                if g.known_owner[b, i, s] < 0:
                    n_holes += 1
                    dx = plan[s, 0] - g.pos[b, i, 0]
                    dy = plan[s, 1] - g.pos[b, i, 1]
                    dz = plan[s, 2] - g.pos[b, i, 2]
                    d2 = dx * dx + dy * dy + dz * dz
                    if d2 < best:
                        best = d2
                        pick = s
        v[layout[L_HOLE_FRAC]] = n_holes / max(n_target, 1)
        v[layout[L_SURPLUS]] = 0.0 if rank[own] >= dead else 1.0
        v[layout[L_RANK]] = rank_fraction[own]
        if pick >= 0:
            o = layout[L_NEAREST]
            v[o] = 1.0
            for k in range(3):
                v[o + 1 + k] = (plan[pick, k] - g.pos[b, i, k]) / spacing
        h = _own_hole(b, i, g, rank, offsets, surplus, holes)
        if h >= 0:
            o = layout[L_MATCHED]
            v[o] = 1.0
            for k in range(3):
                v[o + 1 + k] = (plan[h, k] - g.pos[b, i, k]) / spacing
        v[layout[L_FV]] = c[C_FVX] / VELOCITY_SCALE
        v[layout[L_FV] + 1] = c[C_FVY] / VELOCITY_SCALE
        for k in range(LOCAL_OBS_DIM):
            out[row, i, k] = _clip(v[k], -clip, clip)


KERNELS = (accumulate_comm, sense, merge, flood, _own_hole, commit, exchange, observe_local)

compile_in_place(globals(), KERNELS)
