"""Per-agent observations and the global state, batch-first, with their documented layouts.

Every agent gets the same fixed-size vector (parameter sharing). Positions are divided by
the grid spacing, velocities and angular rates by ``VELOCITY_SCALE``; the whole vector is
clipped to ``[-obs_clip, obs_clip]``. The layout tables ``OBSERVATION_LAYOUT``,
``STATE_UAV_LAYOUT`` and ``STATE_GLOBAL_LAYOUT`` (name, size, meaning) are the one source of
the index slices used here, of :func:`decode_state` and of the compiled observation kernel.
"""

from __future__ import annotations

import numpy as np

from swarm_env.sim.geometry import Geometry
from swarm_env.sim.topology import NEIGHBOUR_DIRECTIONS

VELOCITY_SCALE = 10.0  # m/s and rad/s
ORIGIN_SCALE = 100.0  # m, formation origin in the global state

_NEIGHBOUR_NAMES = ("+x", "-x", "+y", "-y")

OBSERVATION_LAYOUT: tuple[tuple[str, int, str], ...] = (
    ("slot_error", 3, "own position minus own slot (formation frame, z0 altitude) / spacing"),
    ("velocity_error", 3, "own velocity minus formation velocity / 10 m/s"),
    ("attitude", 3, "roll, pitch, yaw (rad)"),
    ("angular_rate", 3, "roll, pitch, yaw rates / 10 rad/s"),
    *[(f"neighbour_{name}", 7,
       f"grid neighbour in {name}: present flag, relative position / spacing (3), relative "
       "velocity / 10 m/s (3); zeros when absent") for name in _NEIGHBOUR_NAMES],
    ("nearest_hole", 4, "hole present flag, vector from own position to the nearest hole / "
                        "spacing (3); zeros when there is no hole"),
    ("assigned_hole", 4, "for a surplus UAV: flag, vector from own position to the vacant "
                         "target slot matched to it (greedy, closest pair first) / spacing "
                         "(3); zeros otherwise"),
    ("hole_fraction", 1, "holes / target slots"),
    ("in_target", 1, "1 if own slot is in the target shape, 0 if surplus (a repair candidate)"),
    ("trailing_rank", 1, "own slot's rank along the heading, 0 = trailing corner, 1 = leading"),
    ("cut_vertex", 1, "1 if this UAV leaving would disconnect the communication graph"),
    ("formation_velocity", 2, "commanded formation velocity / 10 m/s"),
    ("alive_fraction", 1, "alive UAVs / N"),
)

STATE_UAV_LAYOUT: tuple[tuple[str, int, str], ...] = (
    ("alive", 1, "1 alive, 0 struck"),
    ("position", 3, "x, y relative to the formation origin and z - z0, / spacing"),
    ("velocity", 3, "world velocity / 10 m/s"),
    ("attitude", 3, "roll, pitch, yaw (rad)"),
    ("angular_rate", 3, "Euler angle rates / 10 rad/s"),
    ("slot_offset", 2, "owned slot's offset E / spacing (last owned slot when dead)"),
)

STATE_GLOBAL_LAYOUT: tuple[tuple[str, int, str], ...] = (
    ("time", 1, "episode time / (max_cycles * control_dt)"),
    ("origin", 2, "formation origin in the world / 100 m"),
    ("formation_velocity", 2, "commanded formation velocity / 10 m/s"),
    ("coverage", 1, "coverage fraction of the target shape"),
    ("connected", 1, "1 if the communication graph is connected"),
    ("alive_fraction", 1, "alive UAVs / N"),
)


def layout_slices(layout) -> dict[str, slice]:
    """Name -> slice into the vector for a layout table."""
    out, start = {}, 0
    for name, size, _ in layout:
        out[name] = slice(start, start + size)
        start += size
    return out


def layout_size(layout) -> int:
    """Length of the vector described by a layout table."""
    return sum(size for _, size, _ in layout)


OBS_SLICES = layout_slices(OBSERVATION_LAYOUT)
OBS_DIM = layout_size(OBSERVATION_LAYOUT)
STATE_UAV_SLICES = layout_slices(STATE_UAV_LAYOUT)
STATE_UAV_DIM = layout_size(STATE_UAV_LAYOUT)
STATE_GLOBAL_SLICES = layout_slices(STATE_GLOBAL_LAYOUT)


def state_dim(num_uavs: int, num_slots: int) -> int:
    """Length of the global state: per-UAV blocks, target and hole masks, global block."""
    return num_uavs * STATE_UAV_DIM + 2 * num_slots + layout_size(STATE_GLOBAL_LAYOUT)


def build_observations(g: Geometry, rank_fraction: np.ndarray, neighbours: np.ndarray,
                       formation_velocity: np.ndarray, spacing: float,
                       obs_clip: float) -> np.ndarray:
    """Observations (B, N, OBS_DIM) float32 from a geometry snapshot (layout: module doc).

    ``rank_fraction`` (S,) each slot's trailing rank in [0, 1], ``neighbours`` (S, 4) grid
    neighbour slots (-1: none), ``formation_velocity`` (2,) m/s, ``spacing`` m.
    """
    pos, vel, alive = g.pos, g.vel, g.alive
    B, N = alive.shape
    obs = np.zeros((B, N, OBS_DIM))
    slot = g.slot_of
    own_slot_world = np.take_along_axis(g.slot_world, slot[..., None], axis=1)
    fv = np.zeros(3)
    fv[:2] = formation_velocity
    obs[..., OBS_SLICES["slot_error"]] = (pos - own_slot_world) / spacing
    obs[..., OBS_SLICES["velocity_error"]] = (vel - fv) / VELOCITY_SCALE
    obs[..., OBS_SLICES["attitude"]] = g.att
    obs[..., OBS_SLICES["angular_rate"]] = g.rate / VELOCITY_SCALE

    b_idx = np.arange(B)[:, None]
    for k in range(len(NEIGHBOUR_DIRECTIONS)):
        nbr_slot = neighbours[slot, k]  # (B, N)
        j = np.where(nbr_slot >= 0, g.owner[b_idx, np.maximum(nbr_slot, 0)], -1)
        jj = np.maximum(j, 0)
        present = (j >= 0) & g.adjacency[b_idx, np.arange(N)[None, :], jj]
        block = obs[..., OBS_SLICES[f"neighbour_{_NEIGHBOUR_NAMES[k]}"]]
        block[..., 0] = present
        block[..., 1:4] = np.where(present[..., None], (pos[b_idx, jj] - pos) / spacing, 0.0)
        block[..., 4:7] = np.where(present[..., None],
                                   (vel[b_idx, jj] - vel) / VELOCITY_SCALE, 0.0)

    holes = g.holes
    to_hole = g.slot_world[:, None, :, :] - pos[:, :, None, :]  # (B, N, S, 3)
    d2 = np.where(holes[:, None, :], np.einsum("bnsk,bnsk->bns", to_hole, to_hole), np.inf)
    nearest = np.argmin(d2, axis=-1)
    any_hole = holes.any(axis=-1)[:, None]
    hole_vec = np.take_along_axis(to_hole, nearest[..., None, None], axis=2)[:, :, 0]
    block = obs[..., OBS_SLICES["nearest_hole"]]
    block[..., 0] = any_hole
    block[..., 1:4] = np.where(any_hole[..., None], hole_vec / spacing, 0.0)
    assigned = g.assigned
    has = assigned >= 0
    to_assigned = np.take_along_axis(g.slot_world, np.maximum(assigned, 0)[..., None],
                                     axis=1) - pos
    block = obs[..., OBS_SLICES["assigned_hole"]]
    block[..., 0] = has
    block[..., 1:4] = np.where(has[..., None], to_assigned / spacing, 0.0)
    n_target = np.maximum(g.target.sum(axis=-1), 1)
    obs[..., OBS_SLICES["hole_fraction"]] = (holes.sum(axis=-1) / n_target)[:, None, None]
    obs[..., OBS_SLICES["in_target"]] = np.take_along_axis(g.target, slot, axis=1)[..., None]
    obs[..., OBS_SLICES["trailing_rank"]] = rank_fraction[slot][..., None]
    obs[..., OBS_SLICES["cut_vertex"]] = g.cut[..., None]
    obs[..., OBS_SLICES["formation_velocity"]] = formation_velocity / VELOCITY_SCALE
    obs[..., OBS_SLICES["alive_fraction"]] = (alive.sum(axis=-1) / N)[:, None, None]
    return np.clip(obs, -obs_clip, obs_clip).astype(np.float32)


def build_state(g: Geometry, formation_velocity: np.ndarray, offsets: np.ndarray,
                spacing: float, altitude: float, horizon: float) -> np.ndarray:
    """Global state (B, state_dim) float32 for centralised critics and planners.

    Layout: N blocks of ``STATE_UAV_LAYOUT``, then the target mask (S), the hole mask (S),
    then ``STATE_GLOBAL_LAYOUT``. Unlike observations it is not clipped. ``horizon`` (s)
    is the episode length that normalises the time entry.
    """
    alive = g.alive
    B, N = alive.shape
    per = np.zeros((B, N, STATE_UAV_DIM))
    rel = g.pos.copy()
    rel[..., :2] -= g.origin[:, None, :]
    rel[..., 2] -= altitude
    per[..., STATE_UAV_SLICES["alive"]] = alive[..., None]
    per[..., STATE_UAV_SLICES["position"]] = rel / spacing
    per[..., STATE_UAV_SLICES["velocity"]] = g.vel / VELOCITY_SCALE
    per[..., STATE_UAV_SLICES["attitude"]] = g.att
    per[..., STATE_UAV_SLICES["angular_rate"]] = g.rate / VELOCITY_SCALE
    per[..., STATE_UAV_SLICES["slot_offset"]] = offsets[g.slot_of] / spacing
    glob = np.zeros((B, layout_size(STATE_GLOBAL_LAYOUT)))
    glob[:, STATE_GLOBAL_SLICES["time"]] = (g.time / horizon)[:, None]
    glob[:, STATE_GLOBAL_SLICES["origin"]] = g.origin / ORIGIN_SCALE
    glob[:, STATE_GLOBAL_SLICES["formation_velocity"]] = formation_velocity / VELOCITY_SCALE
    glob[:, STATE_GLOBAL_SLICES["coverage"]] = g.coverage[:, None]
    glob[:, STATE_GLOBAL_SLICES["connected"]] = g.connected[:, None]
    glob[:, STATE_GLOBAL_SLICES["alive_fraction"]] = (alive.sum(axis=-1) / N)[:, None]
    return np.concatenate(
        [per.reshape(B, -1), g.target, g.holes, glob], axis=-1).astype(np.float32)


STATE_MASKS: tuple[tuple[str, str], ...] = (
    ("target", "1 if the slot is in the target shape (S entries)"),
    ("holes", "1 if the slot is a hole (S entries)"),
)
DECODED_STATE: tuple[tuple[str, str, str], ...] = (
    ("alive", "(..., N) bool", "UAV alive"),
    ("position", "(..., N, 3) m", "world positions"),
    ("velocity", "(..., N, 3) m/s", "world velocities"),
    ("attitude", "(..., N, 3) rad", "roll, pitch, yaw"),
    ("angular_rate", "(..., N, 3) rad/s", "Euler angle rates"),
    ("slot_offset", "(..., N, 2) m", "owned slot's offset E from slot 0 (last one when dead)"),
    ("slot", "(..., N) int", "owned slot, 0-based (from slot_offset)"),
    ("target", "(..., S) bool", "target shape"),
    ("holes", "(..., S) bool", "holes"),
    ("time", "(...)", "episode time / (max_cycles * control_dt)"),
    ("origin", "(..., 2) m", "formation frame origin in the world"),
    ("formation_velocity", "(..., 2) m/s", "commanded formation velocity"),
    ("coverage", "(...)", "coverage fraction of the target shape"),
    ("connected", "(...) bool", "communication graph connected"),
    ("alive_fraction", "(...)", "alive UAVs / N"),
)
"""What :func:`decode_state` returns: (key, shape and unit, meaning); the keys are the
layout tables' names, plus ``slot`` (the slot index behind ``slot_offset``)."""


def decode_state(state: np.ndarray, rows: int, cols: int, spacing: float,
                 altitude: float) -> dict[str, np.ndarray]:
    """Split a global state (..., state_dim) back into SI arrays (keys: ``DECODED_STATE``)."""
    num_uavs = num_slots = rows * cols
    state = np.asarray(state, dtype=float)
    expected = state_dim(num_uavs, num_slots)
    if state.shape[-1] != expected:
        raise ValueError(f"state has length {state.shape[-1]}, expected {expected}")
    batch = state.shape[:-1]
    per = state[..., :num_uavs * STATE_UAV_DIM].reshape(*batch, num_uavs, STATE_UAV_DIM)
    rest = state[..., num_uavs * STATE_UAV_DIM:]
    glob = rest[..., 2 * num_slots:]

    def scalar(name):
        return glob[..., STATE_GLOBAL_SLICES[name]][..., 0]

    origin = glob[..., STATE_GLOBAL_SLICES["origin"]] * ORIGIN_SCALE
    position = per[..., STATE_UAV_SLICES["position"]] * spacing
    position[..., :2] += origin[..., None, :]
    position[..., 2] += altitude
    offsets = per[..., STATE_UAV_SLICES["slot_offset"]] * spacing
    grid = np.rint(offsets / spacing).astype(np.int64)
    return {
        "alive": per[..., 0] > 0.5,
        "position": position,
        "velocity": per[..., STATE_UAV_SLICES["velocity"]] * VELOCITY_SCALE,
        "attitude": per[..., STATE_UAV_SLICES["attitude"]],
        "angular_rate": per[..., STATE_UAV_SLICES["angular_rate"]] * VELOCITY_SCALE,
        "slot_offset": offsets,
        "slot": grid[..., 1] * cols + grid[..., 0],
        "target": rest[..., :num_slots] > 0.5,
        "holes": rest[..., num_slots:2 * num_slots] > 0.5,
        "time": scalar("time"),
        "origin": origin,
        "formation_velocity": glob[..., STATE_GLOBAL_SLICES["formation_velocity"]]
        * VELOCITY_SCALE,
        "coverage": scalar("coverage"),
        "connected": scalar("connected") > 0.5,
        "alive_fraction": scalar("alive_fraction"),
    }
