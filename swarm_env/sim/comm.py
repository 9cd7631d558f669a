"""The communication model: messages over the links, their loss and latency, sensing and
relayed knowledge. The numpy reference (the numba backend mirrors it in
:mod:`swarm_env.sim.backends.numba.comm`, guarded by ``tests/test_kernels.py``).

Per control step, after the physics, the strikes and the slot update, with the physical
links of :mod:`swarm_env.sim.links` (grid pairs whose channel carries: within
``comm_radius``, neither end inside an active jamming zone):

1. **Broadcast.** Every alive UAV sends one message to each grid neighbour it is meant to
   talk to (the owner of a 4-connected neighbour slot; :data:`messages_sent` counts these
   directed pairs). It carries the sender's position, velocity and (with knowledge) its
   table as of this step.
2. **Delivery.** A message whose channel does not carry is *blocked*; one that is carried
   is *dropped* with probability ``CommConfig.packet_loss``, a counter-based draw
   (:func:`unit_draw`: splitmix64 of the swarm's key, the step, the receiver and the
   direction) that every backend computes alike and ``reset(seed)`` fixes.
3. **Arrival** ``latency`` steps later (a ring buffer of the last ``max(latency, 1)``
   steps' messages per swarm, cleared at reset: nothing sent before the episode arrives).
4. **Heard neighbours.** Per UAV and grid direction the last message that arrived from
   the UAV that owns that neighbour slot now, while at most ``hold`` steps have passed
   since it arrived; a neighbour that no longer owns the slot (struck, or a takeover) is
   dropped at once (its grid neighbours sense the slot). Its position is dead-reckoned to
   the present.
5. **Sensing** (with knowledge): every alive UAV senses who owns each slot within
   ``sensing_radius`` (horizontal) of it, and knows its own slot: facts stamped with the
   step's time (from the first step on; at reset the plan holds).
6. **Relayed knowledge** (with knowledge): each arrived message's table is merged slot by
   slot, the newer stamp winning (a tie keeps one's own: two facts with one stamp are the
   same sensed truth). With latency 0 the merge repeats over the step's delivered links
   until nothing changes, flooding the linked part of the swarm within the step (radio
   hops take milliseconds, a control step 100 ms); with latency d a fact sensed at step t0
   reaches a UAV h hops away at t0 + h d, never earlier.

At reset the ring is empty, nothing is heard unless it arrives in the reset step
(latency 0), and every UAV knows the mission plan: UAV k owns slot k, stamped 0.

A step's exchange starts from the state the previous step left (``held_*`` and the
``base_*`` tables, committed when the step number moves on) and reads the ring slot of the
arriving messages, which differs from the slot it writes: so recomputing a step (a
second ``refresh`` of the same step after a change of state) gives what one computation
of the changed step gives.
Scalar-style helpers (:func:`mix64`, :func:`unit_draw`, :func:`link_counter`) read the same
on numpy arrays and on the scalars the numba kernels compile them for.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
MIX1 = np.uint64(0xBF58476D1CE4E5B9)
MIX2 = np.uint64(0x94D049BB133111EB)
SHIFT11, SHIFT27, SHIFT30, SHIFT31 = (np.uint64(k) for k in (11, 27, 30, 31))
FOUR = np.uint64(4)
UNIT = 2.0 ** -53  # the spacing of the 53-bit draws in [0, 1)
JAM_COLUMNS = ("time", "duration", "x", "y", "radius", "vx", "vy")
"""Columns of a jamming table row (:func:`jam_table`)."""
_DUE = 1e-9  # s, the strike schedule's tolerance of "the step's time is >= the event's"


def mix64(x):
    """splitmix64's output function (Steele, Lea, Flood 2014) of a uint64 ``x``: a uint64
    whose bits all depend on every bit of ``x``. Scalar-style (uint64 arrays or scalars)."""
    z = x + GOLDEN
    z = (z ^ (z >> SHIFT30)) * MIX1
    z = (z ^ (z >> SHIFT27)) * MIX2
    return z ^ (z >> SHIFT31)


def link_counter(step, receiver, direction, num_uavs):
    """The draw counter (uint64) of the message that UAV ``receiver`` gets from its grid
    direction ``direction`` (0..3) at control step ``step``: one per directed link and step."""
    return (np.uint64(step) * np.uint64(num_uavs) + np.uint64(receiver)) * FOUR \
        + np.uint64(direction)


def unit_draw(key, counter):
    """A uniform draw in [0, 1) (float, 53 bits) from the swarm's ``key`` and a
    ``counter`` (both uint64): the same number in every backend."""
    return (mix64(key + mix64(counter)) >> SHIFT11) * UNIT


def jam_table(events_per_swarm, min_zones: int = 0) -> np.ndarray:
    """Jamming zones of each swarm as a table (B, Z, 7) float, columns
    :data:`JAM_COLUMNS`; ``events_per_swarm`` a sequence of ``JamEvent`` sequences. Rows
    past a swarm's own zones have duration 0 (never active)."""
    zones = max([min_zones, *(len(e) for e in events_per_swarm)])
    table = np.zeros((len(events_per_swarm), zones, len(JAM_COLUMNS)))
    for b, events in enumerate(events_per_swarm):
        for z, e in enumerate(events):
            table[b, z] = (e.time, e.duration, e.centre[0], e.centre[1], e.radius,
                           e.velocity[0], e.velocity[1])
    return table


def jammed(pos: np.ndarray, table: np.ndarray, time: np.ndarray) -> np.ndarray:
    """UAVs inside an active jamming zone, (K, N) bool: ``pos`` (K, N, 3) m, ``table``
    (K, Z, 7) (:func:`jam_table`), ``time`` (K,) s. A zone is active for
    ``time <= t < time + duration`` and covers a horizontal distance < ``radius`` from its
    centre ``(x, y) + (vx, vy) (t - time)``."""
    out = np.zeros(pos.shape[:2], dtype=bool)
    t = np.asarray(time, dtype=float)
    for z in range(table.shape[1]):
        row = table[:, z]
        start, duration = row[:, 0], row[:, 1]
        active = (t >= start - _DUE) & (t < start + duration - _DUE)
        elapsed = t - start
        cx = row[:, 2] + row[:, 5] * elapsed
        cy = row[:, 3] + row[:, 6] * elapsed
        dx = pos[..., 0] - cx[:, None]
        dy = pos[..., 1] - cy[:, None]
        radius = row[:, 4][:, None]
        out |= active[:, None] & (dx * dx + dy * dy < radius * radius)
    return out


class CommState(NamedTuple):
    """The message state of B swarms that persists between steps (reset with the swarm).

    R = latency + 1 steps of messages (the slot written this step, the latency before it);
    RK = R when knowledge tables travel with them (knowledge on and latency >= 1), else 0;
    K = S with knowledge, else 0. ``held_*`` and ``base_*`` are the state the last
    completed step left, ``next_*`` (and the geometry's ``known_*``) the current step's.
    """

    key: np.ndarray  # (B,) uint64, the swarm's loss key, drawn at reset
    plan_start: np.ndarray  # (B, 2) m, the formation origin at reset (the mission plan)
    jam: np.ndarray  # (B, Z, 7) jamming zones (jam_table)
    step: np.ndarray  # (B,) int: the step the next_* fields are for, -1 after a reset
    ring_from: np.ndarray  # (B, R, N, 4) int: sender of the message to (i, direction), -1
    ring_pos: np.ndarray  # (B, R, N, 3) each UAV's position when it sent
    ring_vel: np.ndarray  # (B, R, N, 3) ... and velocity
    ring_owner: np.ndarray  # (B, RK, N, K) int: each UAV's knowledge table when it sent
    ring_time: np.ndarray  # (B, RK, N, K) float: ... and its stamps
    held_uav: np.ndarray  # (B, N, 4) int: sender of the kept message per direction, -1
    held_sent: np.ndarray  # (B, N, 4) int: its send step
    held_arrived: np.ndarray  # (B, N, 4) int: its arrival step
    held_pos: np.ndarray  # (B, N, 4, 3) m: the sender's position when it sent
    held_vel: np.ndarray  # (B, N, 4, 3) m/s: ... and velocity
    next_uav: np.ndarray  # (B, N, 4) the same after the current step
    next_sent: np.ndarray
    next_arrived: np.ndarray
    next_pos: np.ndarray
    next_vel: np.ndarray
    base_owner: np.ndarray  # (B, N, K) int: the knowledge tables the last step left
    base_time: np.ndarray  # (B, N, K) float


HELD = ("uav", "sent", "arrived", "pos", "vel")  # held_* and next_* field suffixes


def allocate_comm(B: int, N: int, latency: int, knowledge: bool) -> CommState:
    """Empty message state for B swarms of N UAVs (see :class:`CommState`)."""
    R = latency + 1
    K = N if knowledge else 0
    RK = R if knowledge and latency else 0
    kept = {}
    for prefix in ("held", "next"):
        kept.update({f"{prefix}_uav": np.full((B, N, 4), -1, dtype=np.int64),
                     f"{prefix}_sent": np.zeros((B, N, 4), dtype=np.int64),
                     f"{prefix}_arrived": np.zeros((B, N, 4), dtype=np.int64),
                     f"{prefix}_pos": np.zeros((B, N, 4, 3)),
                     f"{prefix}_vel": np.zeros((B, N, 4, 3))})
    return CommState(
        key=np.zeros(B, dtype=np.uint64), plan_start=np.zeros((B, 2)),
        jam=np.zeros((B, 0, len(JAM_COLUMNS))), step=np.full(B, -1, dtype=np.int64),
        ring_from=np.full((B, R, N, 4), -1, dtype=np.int64), ring_pos=np.zeros((B, R, N, 3)),
        ring_vel=np.zeros((B, R, N, 3)), ring_owner=np.full((B, RK, N, K), -1, dtype=np.int64),
        ring_time=np.zeros((B, RK, N, K)), **kept,
        base_owner=np.full((B, N, K), -1, dtype=np.int64), base_time=np.zeros((B, N, K)))


def knowledge_bytes(B: int, N: int, latency: int) -> int:
    """Bytes of the knowledge tables of B swarms (own, the last step's, those in flight)."""
    return B * N * N * 16 * (2 + (latency + 1 if latency else 0))


def reset_comm(comm: CommState, g, indices: np.ndarray, origin: np.ndarray) -> None:
    """New episodes for the swarms ``indices``: nothing in flight or kept, every UAV
    knowing the mission plan (UAV k owns slot k, stamp 0); ``origin`` (k, 2) m the frame
    origin at reset (the plan's)."""
    comm.plan_start[indices] = origin
    comm.step[indices] = -1
    comm.ring_from[indices] = -1
    comm.ring_owner[indices] = -1
    comm.ring_time[indices] = 0.0
    for prefix in ("held", "next"):
        getattr(comm, f"{prefix}_uav")[indices] = -1
        for name in HELD[1:]:
            getattr(comm, f"{prefix}_{name}")[indices] = 0
    K = g.known_owner.shape[-1]
    g.known_owner[indices] = np.arange(K)
    g.known_time[indices] = 0.0


class CommSettings(NamedTuple):
    """The numbers of a config the exchange needs."""

    packet_loss: float
    latency: int
    hold: int
    sensing_radius: float  # m
    knowledge: bool
    control_dt: float  # s
    formation_velocity: np.ndarray  # (2,) m/s

    @classmethod
    def of(cls, config) -> CommSettings:
        """The settings of an :class:`~swarm_env.config.EnvConfig`."""
        c = config.comm
        return cls(float(c.packet_loss), int(c.latency), int(c.hold),
                   c.sensing_range(config.spacing), config.tracks_knowledge,
                   float(config.control_dt),
                   np.asarray(config.formation_velocity, dtype=float))


def exchange(comm: CommState, g, idx: np.ndarray, steps: np.ndarray, time: np.ndarray,
             neighbours: np.ndarray, settings: CommSettings) -> None:
    """One step of the communication model (module docstring) for the swarms ``idx``,
    whose geometry rows (positions, slots, owners, ``adjacency``) are this step's; writes
    the ``heard_*``, ``messages_*``, ``known_*`` and ``plan_origin`` rows of ``g``.
    ``steps`` (B,) control steps and ``time`` (B,) s of every swarm."""
    st = settings
    steps, time = steps[idx], time[idx]
    _commit(comm, g, idx, steps)
    pos, vel, alive = g.pos[idx], g.vel[idx], g.alive[idx]
    K, N = alive.shape
    rows = np.arange(K)[:, None, None]
    uav = np.arange(N)[None, :, None]
    nbr = neighbours[g.slot_of[idx]]  # (K, N, 4) neighbour slots
    owner = g.owner[idx]
    current = np.where((nbr >= 0) & alive[..., None],
                       owner[rows, np.maximum(nbr, 0)], -1)  # who owns them now
    linked = (current >= 0) & g.adjacency[idx][rows, uav, np.maximum(current, 0)]
    delivered = linked
    if st.packet_loss > 0:
        counter = link_counter(steps[:, None, None], uav, np.arange(4)[None, None, :], N)
        draw = unit_draw(comm.key[idx][:, None, None], counter)
        delivered = linked & (draw >= st.packet_loss)
    g.messages_sent[idx] = (current >= 0).sum(axis=(1, 2))
    g.messages_delivered[idx] = delivered.sum(axis=(1, 2))
    g.messages_dropped[idx] = (linked & ~delivered).sum(axis=(1, 2))
    g.messages_blocked[idx] = ((current >= 0) & ~linked).sum(axis=(1, 2))
    sends = np.where(delivered, current, -1)
    R = comm.ring_from.shape[1]
    ring, due = steps % R, (steps - st.latency) % R  # written now, arriving now
    comm.ring_from[idx, ring] = sends
    comm.ring_pos[idx, ring] = pos
    comm.ring_vel[idx, ring] = vel
    arrived = comm.ring_from[idx, due]
    _update_heard(comm, g, idx, current, arrived, comm.ring_pos[idx, due],
                  comm.ring_vel[idx, due], steps, st)
    if st.knowledge:
        g.known_owner[idx] = comm.base_owner[idx]
        g.known_time[idx] = comm.base_time[idx]
        sensing = idx[steps > 0]  # at reset: the mission plan
        _sense(g, sensing, time[steps > 0], st.sensing_radius)
        if st.latency == 0:
            _flood(g, idx, sends)
        else:
            _merge(g, idx, arrived, comm.ring_owner[idx, due], comm.ring_time[idx, due])
            comm.ring_owner[idx, ring] = g.known_owner[idx]
            comm.ring_time[idx, ring] = g.known_time[idx]
    g.plan_origin[idx] = comm.plan_start[idx] + st.formation_velocity * time[:, None]


def _commit(comm, g, idx, steps) -> None:
    """Swarms whose step moved on keep what the last step left: next_* -> held_*, their
    knowledge tables -> base_*."""
    moved = idx[steps != comm.step[idx]]
    if moved.size == 0:
        return
    for name in HELD:
        getattr(comm, f"held_{name}")[moved] = getattr(comm, f"next_{name}")[moved]
    comm.base_owner[moved] = g.known_owner[moved]
    comm.base_time[moved] = g.known_time[moved]
    comm.step[idx] = steps


def _update_heard(comm, g, idx, current, arrived, sent_pos, sent_vel, steps, st) -> None:
    """Per UAV and direction, the last message from the neighbour slot's owner (the last
    step's, or one that arrived now); write next_* and the heard fields (item 4)."""
    K = current.shape[0]
    rows = np.arange(K)[:, None, None]
    match = (arrived[..., None, :] == current[..., :, None]) & (current >= 0)[..., None]
    has = match.any(axis=-1)  # (K, N, 4): a message from the current owner arrived
    sender = np.maximum(current, 0)
    uav = np.where(has, current, np.where(comm.held_uav[idx] == current, current, -1))
    step = steps[:, None, None]
    sent = np.where(has, step - st.latency, comm.held_sent[idx])
    arrival = np.where(has, step, comm.held_arrived[idx])
    held_pos = np.where(has[..., None], sent_pos[rows, sender], comm.held_pos[idx])
    held_vel = np.where(has[..., None], sent_vel[rows, sender], comm.held_vel[idx])
    comm.next_uav[idx], comm.next_sent[idx], comm.next_arrived[idx] = uav, sent, arrival
    comm.next_pos[idx], comm.next_vel[idx] = held_pos, held_vel
    heard = (uav >= 0) & (step - arrival <= st.hold)
    age = np.where(heard, step - sent, 0)
    g.heard[idx] = heard
    g.heard_uav[idx] = np.where(heard, uav, -1)
    g.heard_age[idx] = age
    h = heard[..., None]
    g.heard_vel[idx] = np.where(h, held_vel, 0.0)
    g.heard_pos[idx] = np.where(h, held_pos + held_vel * (age * st.control_dt)[..., None],
                                0.0)


def _sense(g, idx, time, radius: float) -> None:
    """Every alive UAV senses the owner of each slot within ``radius`` m (horizontal) and
    knows its own slot; ``time`` (K,) s the stamp."""
    pos, world, alive = g.pos[idx], g.slot_world[idx], g.alive[idx]
    dx = pos[:, :, None, 0] - world[:, None, :, 0]
    dy = pos[:, :, None, 1] - world[:, None, :, 1]
    sensed = alive[..., None] & (dx * dx + dy * dy <= radius * radius)
    owner = np.where(sensed, g.owner[idx][:, None, :], g.known_owner[idx])
    stamp = np.where(sensed, time[:, None, None], g.known_time[idx])
    b, i = np.nonzero(alive)
    own = g.slot_of[idx][b, i]
    owner[b, i, own] = i
    stamp[b, i, own] = time[b]
    g.known_owner[idx], g.known_time[idx] = owner, stamp


def _merge(g, idx, senders, tables_owner, tables_time) -> None:
    """Merge the tables (K, N, S) of the ``senders`` (K, N, 4) (-1: none) into each alive
    receiver's own, slot by slot, the strictly newer stamp winning."""
    rows = np.arange(len(idx))[:, None]
    alive = g.alive[idx]
    owner, stamp = g.known_owner[idx], g.known_time[idx]
    for m in range(4):
        j = senders[..., m]
        ok = (alive & (j >= 0))[..., None]
        cand_t = tables_time[rows, np.maximum(j, 0)]
        newer = ok & (cand_t > stamp)
        stamp = np.where(newer, cand_t, stamp)
        owner = np.where(newer, tables_owner[rows, np.maximum(j, 0)], owner)
    g.known_owner[idx], g.known_time[idx] = owner, stamp


def _flood(g, idx, sends) -> None:
    """Latency 0: merge over this step's delivered links until nothing changes."""
    while True:
        before = g.known_time[idx]
        _merge(g, idx, sends, g.known_owner[idx], before)
        if np.array_equal(before, g.known_time[idx]):
            return


__all__ = ["JAM_COLUMNS", "CommSettings", "CommState", "allocate_comm", "exchange",
           "jam_table", "jammed", "knowledge_bytes", "link_counter", "mix64", "reset_comm",
           "unit_draw"]
