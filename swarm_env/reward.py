"""Per-agent reward: a weighted sum of named terms (see the README's reward table)."""

from __future__ import annotations

import dataclasses

import numpy as np

from swarm_env.config import RewardWeights

REWARD_TERMS = tuple(f.name for f in dataclasses.fields(RewardWeights))
REPAIR_CAP = 10.0  # spacings: the repair term's cap


def _assigned_distance(g: dict) -> np.ndarray:
    """Distance (m) of each UAV to its assigned vacant slot (B, N); 0 where none."""
    target = np.take_along_axis(g["slot_world"], np.maximum(g["assigned"], 0)[..., None],
                                axis=1)
    return np.where(g["assigned"] >= 0, np.linalg.norm(target - g["pos"], axis=-1), 0.0)


def reward_terms(g: dict, actions: np.ndarray, weights: RewardWeights, spacing: float,
                 receives: np.ndarray) -> dict[str, np.ndarray]:
    """Weighted reward terms, each (B, N), from the engine's geometry snapshot ``g``.

    ``coverage``: + coverage fraction (shared by the swarm); ``holes``: - holes / target
    slots (shared); ``formation``: - distance to own slot / spacing, capped at 1, for UAVs
    whose slot is in the target shape (surplus UAVs are free to repair); ``collision``:
    - number of other UAVs closer than ``safe_distance``; ``connectivity``: - 1 when the
    graph is split (shared); ``effort``: - squared norm of the normalised action;
    ``repair``: - a surplus UAV's distance to the vacant slot assigned to it / spacing, capped
    at 10 (a dense signal for repair candidates; 0 for everyone else).
    ``receives`` (B, N) marks the agents rewarded this step (alive at its start); the
    others get 0.
    """
    shape = receives.shape
    n_target = np.maximum(g["target"].sum(axis=-1), 1)
    in_target = np.take_along_axis(g["target"], g["slot_of"], axis=1)
    raw = {
        "coverage": np.broadcast_to(g["coverage"][:, None], shape),
        "holes": -np.broadcast_to((g["holes"].sum(axis=-1) / n_target)[:, None], shape),
        "formation": -np.where(in_target, np.minimum(g["slot_distance"] / spacing, 1.0), 0.0),
        "collision": -g["near_count"].astype(float),
        "connectivity": -np.broadcast_to((~g["connected"]).astype(float)[:, None], shape),
        "effort": -np.sum(actions * actions, axis=-1),
        "repair": -np.where(g["assigned"] >= 0, np.minimum(_assigned_distance(g) / spacing,
                                                           REPAIR_CAP), 0.0),
    }
    return {name: getattr(weights, name) * np.where(receives, raw[name], 0.0)
            for name in REWARD_TERMS}
