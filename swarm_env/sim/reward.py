"""Per-agent reward: a weighted sum of named terms (see the README's reward table)."""

from __future__ import annotations

import dataclasses

import numpy as np

from swarm_env.config import RewardWeights
from swarm_env.sim.geometry import Geometry

REWARD_TERMS = tuple(f.name for f in dataclasses.fields(RewardWeights))
REWARD_DESCRIPTIONS = {
    "coverage": "+ coverage fraction of the target shape (shared by the swarm)",
    "holes": "- holes / target slots (shared)",
    "formation": "- own distance to own slot / spacing, capped at 1, for UAVs whose slot is "
                 "in the target shape (surplus UAVs are free to repair)",
    "collision": "- number of other UAVs closer than `safe_distance`",
    "connectivity": "- 1 when the communication graph is split (shared)",
    "effort": "- squared norm of the normalised action",
    "repair": "+ a surplus UAV's progress towards its assigned hole this step, "
              "Phi(d_before) - Phi(d_after) with Phi(d) = d / spacing + 0.5 log(1 + d / "
              "fill_radius) (potential-based shaping); 0 for everyone else",
    "unfilled": "- 1 per step while the alive UAV fills no target slot of its own: surplus (its "
                "slot left the target shape) or away from its target slot (a hole). Summed "
                "over the swarm it is minus the number of holes: each UAV's own share of "
                "the hole-seconds",
    "rematch": "+ Phi(d) to the hole the repair term measured minus Phi(d) to the hole "
               "matched after the step (0 when unmatched), for a UAV that was matched: the "
               "potential the repair term leaves when a UAV's matched hole changes or its "
               "repair ends, so that repair + rematch is a difference of one potential of the "
               "state and the shaping sums to Phi at the start of a repair whatever the "
               "flight (policy-invariant shaping); 0 for everyone else",
}
"""What each reward term pays (the docs' reward table is generated from it)."""
if tuple(REWARD_DESCRIPTIONS) != REWARD_TERMS:
    raise RuntimeError("REWARD_DESCRIPTIONS must describe every reward term, in order")


def assigned_distance(g: Geometry, assigned: np.ndarray) -> np.ndarray:
    """Distance (m) of each UAV to the slot ``assigned`` (B, N) gives it; 0 where it is -1."""
    dist = np.zeros(assigned.shape)
    b, i = np.nonzero(assigned >= 0)  # few UAVs, and none at all between strikes
    if b.size:
        gap = g.slot_world[b, assigned[b, i]] - g.pos[b, i]
        dist[b, i] = np.sqrt(np.einsum("kd,kd->k", gap, gap))
    return dist


def repair_potential(d: np.ndarray, spacing: float, fill_radius: float) -> np.ndarray:
    """Phi(d) = d / spacing + 0.5 log(1 + d / fill_radius) of a distance d (m) to the hole.

    The linear part pays the cruise evenly; the log part makes the last metres pay too, so
    a repair UAV learns to dock on the slot instead of stopping a few metres short.
    """
    return d / spacing + 0.5 * np.log1p(d / fill_radius)


def repair_progress(before: np.ndarray, assigned: np.ndarray, g_after: Geometry,
                    spacing: float, fill_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Potential-based repair shaping (B, N): Phi(d_before) - Phi(d_after), and the
    potential it leaves, Phi(d_after) - Phi(d_now); both 0 when unassigned.

    ``Phi`` is :func:`repair_potential` of the distance to the assigned hole. ``before`` is
    :func:`assigned_distance` at the start of the step for the assignment ``assigned`` of
    that moment; ``d_after`` is the distance after the step to the same slot (which moved
    with the formation), ``d_now`` to the slot ``g_after.assigned`` matches the UAV to after
    the step (no potential when unmatched, e.g. it took its slot). The progress alone sums
    to ``Phi(start) - Phi(end)`` over a repair without a change of match; with the potential
    left (the ``rematch`` term) the two are the difference of one potential of the state,
    summing to ``Phi(start)`` for every flight, so they change how fast a learner learns,
    not which policy is best.
    """
    gain, left = np.zeros(assigned.shape), np.zeros(assigned.shape)
    has = assigned >= 0
    if has.any():
        phi_after = repair_potential(assigned_distance(g_after, assigned)[has], spacing,
                                     fill_radius)
        gain[has] = repair_potential(before[has], spacing, fill_radius) - phi_after
        now = g_after.assigned
        phi_now = repair_potential(assigned_distance(g_after, now), spacing, fill_radius)
        left[has] = phi_after - np.where(now >= 0, phi_now, 0.0)[has]
    return gain, left


def reward_terms(g: Geometry, actions: np.ndarray, weights: RewardWeights, spacing: float,
                 receives: np.ndarray, progress: np.ndarray,
                 left: np.ndarray) -> dict[str, np.ndarray]:
    """Weighted reward terms, each (B, N), from the engine's geometry snapshot ``g``.

    ``coverage``: + coverage fraction (shared by the swarm); ``holes``: - holes / target
    slots (shared); ``formation``: - distance to own slot / spacing, capped at 1, for UAVs
    whose slot is in the target shape (surplus UAVs are free to repair); ``collision``:
    - number of other UAVs closer than ``safe_distance``; ``connectivity``: - 1 when the
    graph is split (shared); ``effort``: - squared norm of the normalised action;
    ``repair``: ``progress`` (B, N), a surplus UAV's progress towards its assigned hole during
    the step (:func:`repair_progress`; 0 for everyone else); ``unfilled``: - 1 for a UAV
    alive after the step whose slot is outside the target shape or a hole (summed over the
    swarm: - holes); ``rematch``: ``left`` (B, N), the potential the repair term leaves
    (:func:`repair_progress`).
    ``receives`` (B, N) marks the agents rewarded this step (alive at its start); the
    others get 0.
    """
    shape = receives.shape
    n_target = np.maximum(g.target.sum(axis=-1), 1)
    in_target = np.take_along_axis(g.target, g.slot_of, axis=1)
    raw = {
        "coverage": np.broadcast_to(g.coverage[:, None], shape),
        "holes": -np.broadcast_to((g.holes.sum(axis=-1) / n_target)[:, None], shape),
        "formation": -np.where(in_target, np.minimum(g.slot_distance / spacing, 1.0), 0.0),
        "collision": -g.near_count.astype(float),
        "connectivity": -np.broadcast_to((~g.connected).astype(float)[:, None], shape),
        "effort": -np.sum(actions * actions, axis=-1),
        "repair": progress,
        "unfilled": -(g.alive & (~in_target | np.take_along_axis(g.holes, g.slot_of, axis=1))
                      ).astype(float),
        "rematch": left,
    }
    return {name: getattr(weights, name) * np.where(receives, raw[name], 0.0)
            for name in REWARD_TERMS}
