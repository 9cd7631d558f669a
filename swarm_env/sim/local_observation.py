"""The local observation (``observation="local"``): only what reached the UAV.

A UAV's local observation holds its own state, the messages its grid neighbours' links
delivered (the geometry's ``heard_*``: :mod:`swarm_env.sim.comm`) and what its relayed
knowledge table lets it believe (:mod:`swarm_env.sim.knowledge`). Its frame is the
*mission plan*: the formation origin at reset advanced at the commanded velocity
(``Geometry.plan_origin``), not the sim's frame, which follows the UAVs; so no sim-wide
aggregate enters (no global matching, hole count, alive count or cut vertex computed from
the truth). Positions are divided by the spacing, velocities by ``VELOCITY_SCALE``, ages
are in seconds; clipped to ``[-obs_clip, obs_clip]`` like the global observation.
``LOCAL_OBSERVATION_LAYOUT`` is the one source of the layout (docs, the numba kernel).
"""

from __future__ import annotations

import numpy as np

from swarm_env.sim.geometry import Geometry
from swarm_env.sim.knowledge import believed_holes, believed_target, own_hole
from swarm_env.sim.observation import VELOCITY_SCALE, layout_size, layout_slices

_NEIGHBOUR_NAMES = ("+x", "-x", "+y", "-y")

LOCAL_OBSERVATION_LAYOUT: tuple[tuple[str, int, str], ...] = (
    ("slot_error", 3, "own position minus own slot in the mission plan (the origin at reset "
                      "advanced at the commanded velocity; z0 altitude) / spacing"),
    ("velocity_error", 3, "own velocity minus formation velocity / 10 m/s"),
    ("attitude", 3, "roll, pitch, yaw (rad)"),
    ("angular_rate", 3, "roll, pitch, yaw rates / 10 rad/s"),
    *[(f"heard_{name}", 8,
       f"message from the grid neighbour in {name}: heard flag, its position dead-reckoned "
       "to now relative to own / spacing (3), its velocity relative to own / 10 m/s (3), "
       "its age (s); zeros when not heard") for name in _NEIGHBOUR_NAMES],
    ("believed_hole_fraction", 1, "believed holes / believed target slots (own knowledge "
                                  "table)"),
    ("believed_surplus", 1, "1 if own slot is outside the believed target shape (a repair "
                            "candidate)"),
    ("trailing_rank", 1, "own slot's rank along the heading, 0 = trailing corner, 1 = leading"),
    ("nearest_believed_hole", 4, "flag, vector from own position to the nearest believed "
                                 "hole in the plan / spacing (3); zeros when none"),
    ("matched_hole", 4, "flag, vector from own position to the hole the matching on own "
                        "beliefs gives own slot (knowledge.own_hole) in the plan / spacing "
                        "(3); zeros when none"),
    ("formation_velocity", 2, "commanded formation velocity / 10 m/s"),
)
LOCAL_OBS_SLICES = layout_slices(LOCAL_OBSERVATION_LAYOUT)
LOCAL_OBS_DIM = layout_size(LOCAL_OBSERVATION_LAYOUT)
HEARD_DIRECTIONS = _NEIGHBOUR_NAMES
"""The grid directions of the heard blocks, in order."""
HEARD = slice(LOCAL_OBS_SLICES["heard_+x"].start, LOCAL_OBS_SLICES["heard_-y"].stop)
"""The four heard-neighbour blocks of the local observation (contiguous, +x -x +y -y)."""
MESSAGE_DIM = (HEARD.stop - HEARD.start) // len(_NEIGHBOUR_NAMES)
"""Entries of one heard block: flag, position (3), velocity (3), age."""


def split_heard(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A local observation (..., D) (any appended features included) as the UAV's own
    entries (..., D - 32) and its four heard-neighbour messages (..., 4, 8): the set a
    graph network aggregates over the heard links."""
    obs = np.asarray(obs)
    own = np.concatenate([obs[..., :HEARD.start], obs[..., HEARD.stop:]], axis=-1)
    heard = obs[..., HEARD].reshape(obs.shape[:-1] + (len(_NEIGHBOUR_NAMES), MESSAGE_DIM))
    return own, heard


def plan_slots(g: Geometry, offsets: np.ndarray, altitude: float) -> np.ndarray:
    """Slot positions in the mission plan, (B, S, 3) m: ``plan_origin + E``, z0."""
    B = g.plan_origin.shape[0]
    out = np.empty((B, offsets.shape[0], 3))
    out[..., :2] = g.plan_origin[:, None, :] + offsets
    out[..., 2] = altitude
    return out


def build_local_observations(g: Geometry, rank: np.ndarray, rank_fraction: np.ndarray,
                             offsets: np.ndarray, formation_velocity: np.ndarray,
                             spacing: float, altitude: float, control_dt: float,
                             obs_clip: float) -> np.ndarray:
    """Local observations (B, N, LOCAL_OBS_DIM) float32 (layout: module docstring).

    ``rank`` (S,) trailing ranks, ``rank_fraction`` (S,) rank / (S - 1), ``offsets`` (S, 2)
    m plan slot offsets, ``formation_velocity`` (2,) m/s, ``spacing``, ``altitude`` m,
    ``control_dt`` s (ages of the heard messages are in seconds).
    """
    pos, vel = g.pos, g.vel
    B, N = g.alive.shape
    obs = np.zeros((B, N, LOCAL_OBS_DIM))
    slot = g.slot_of
    plan = plan_slots(g, offsets, altitude)
    own = np.take_along_axis(plan, slot[..., None], axis=1)
    fv = np.zeros(3)
    fv[:2] = formation_velocity
    obs[..., LOCAL_OBS_SLICES["slot_error"]] = (pos - own) / spacing
    obs[..., LOCAL_OBS_SLICES["velocity_error"]] = (vel - fv) / VELOCITY_SCALE
    obs[..., LOCAL_OBS_SLICES["attitude"]] = g.att
    obs[..., LOCAL_OBS_SLICES["angular_rate"]] = g.rate / VELOCITY_SCALE
    for k, name in enumerate(_NEIGHBOUR_NAMES):
        heard = g.heard[..., k]
        h = heard[..., None]
        block = obs[..., LOCAL_OBS_SLICES[f"heard_{name}"]]
        block[..., 0] = heard
        block[..., 1:4] = np.where(h, (g.heard_pos[..., k, :] - pos) / spacing, 0.0)
        block[..., 4:7] = np.where(h, (g.heard_vel[..., k, :] - vel) / VELOCITY_SCALE, 0.0)
        block[..., 7] = np.where(heard, g.heard_age[..., k] * control_dt, 0.0)
    target = believed_target(g.known_owner, rank)
    holes = believed_holes(g.known_owner, rank)
    obs[..., LOCAL_OBS_SLICES["believed_hole_fraction"]] = (
        holes.sum(axis=-1) / np.maximum(target.sum(axis=-1), 1))[..., None]
    in_target = np.take_along_axis(target, slot[..., None], axis=-1)[..., 0]
    obs[..., LOCAL_OBS_SLICES["believed_surplus"]] = (~in_target)[..., None]
    obs[..., LOCAL_OBS_SLICES["trailing_rank"]] = rank_fraction[slot][..., None]
    to_slot = plan[:, None, :, :] - pos[:, :, None, :]  # (B, N, S, 3)
    d2 = (to_slot[..., 0] * to_slot[..., 0] + to_slot[..., 1] * to_slot[..., 1]
          + to_slot[..., 2] * to_slot[..., 2])
    nearest = np.argmin(np.where(holes, d2, np.inf), axis=-1)
    any_hole = holes.any(axis=-1)[..., None]
    block = obs[..., LOCAL_OBS_SLICES["nearest_believed_hole"]]
    block[..., 0] = any_hole[..., 0]
    gap = np.take_along_axis(to_slot, nearest[..., None, None], axis=2)[:, :, 0]
    block[..., 1:4] = np.where(any_hole, gap / spacing, 0.0)
    matched = own_hole(g.known_owner, slot, rank, offsets)
    has = (matched >= 0)[..., None]
    gap = np.take_along_axis(to_slot, np.maximum(matched, 0)[..., None, None], axis=2)[:, :, 0]
    block = obs[..., LOCAL_OBS_SLICES["matched_hole"]]
    block[..., 0] = has[..., 0]
    block[..., 1:4] = np.where(has, gap / spacing, 0.0)
    obs[..., LOCAL_OBS_SLICES["formation_velocity"]] = formation_velocity / VELOCITY_SCALE
    return np.clip(obs, -obs_clip, obs_clip).astype(np.float32)


__all__ = ["HEARD", "HEARD_DIRECTIONS", "LOCAL_OBSERVATION_LAYOUT", "LOCAL_OBS_DIM",
           "LOCAL_OBS_SLICES", "MESSAGE_DIM", "build_local_observations", "plan_slots",
           "split_heard"]
