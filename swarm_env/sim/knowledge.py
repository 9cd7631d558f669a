"""What a UAV believes about the formation, from its relayed knowledge table alone.

The communication model (:mod:`swarm_env.sim.comm`) gives every UAV i a table over the
slots s: ``known_owner[..., i, s]`` (the UAV it believes owns s, -1: unowned) and
``known_time[..., i, s]`` (s, when that was sensed; 0: the mission plan). These helpers
derive from such tables, batch-first over any leading shape ``...`` and the believing UAV
axis N, the quantities a decentralised policy reasons with. They read nothing but the
table, the grid's static layout and the mission plan, so whatever they return a UAV could
compute on board:

- :func:`current_owners`: the table with every stale entry of a UAV listed on several
  slots dropped (a UAV holds one slot: its newest-stamped slot is the one it holds);
- :func:`believed_dead`: slots believed unowned, the believed number of UAVs lost;
- :func:`believed_target`: the believed target shape, the grid minus that many trailing
  slots (the heading is a mission parameter: ``Grid.rank``);
- :func:`believed_holes`: target slots believed unowned;
- :func:`believed_surplus`: slots outside the believed target believed owned (their owners
  are the repair candidates);
- :func:`local_matching`: the surplus-to-hole matching on those beliefs, greedy, closest
  pair first, distances between the slots in the plan (every UAV with the same beliefs
  computes the same matching: the agreement a distributed policy needs);
- :func:`own_hole`: the hole that matching gives the believing UAV's own slot.

With perfect knowledge (every table the truth) and the UAVs on their slots,
:func:`local_matching` pairs the same slots as the sim's global ``assigned`` up to ties.
Shapes: S slots, ``rank`` (S,) each slot's trailing rank (0 = the trailing corner),
``offsets`` (S, 2) m the plan's slot offsets.
"""

from __future__ import annotations

import numpy as np


def current_owners(known_owner: np.ndarray, known_time: np.ndarray) -> np.ndarray:
    """The knowledge tables (..., N, S) int with each UAV kept only on the slots where its
    stamp is its newest in that table, -1 on its older slots.

    A UAV holds one slot, so ``w`` listed on slot s at stamp t and on s' at a later stamp
    means w left s after t. Nobody may have sensed s since: the slot of an isolated UAV
    whose grid neighbours were struck lies outside everyone's sensing range once it
    leaves, and the table would count it owned for ever (one believed UAV lost too few,
    the believed target one slot too large). ``known_time`` (..., N, S) s the stamps.
    """
    owner = np.asarray(known_owner)
    stamp = np.asarray(known_time)
    n = owner.shape[-2]
    listed = owner[..., :, :, None] == np.arange(n)  # (..., N, S, N UAVs listed)
    newest = np.where(listed, stamp[..., None], -np.inf).max(axis=-2)  # (..., N, N)
    own_newest = np.take_along_axis(newest, np.maximum(owner, 0), axis=-1)
    return np.where((owner >= 0) & (stamp < own_newest), -1, owner)


def believed_dead(known_owner: np.ndarray) -> np.ndarray:
    """Slots each UAV believes unowned, (..., N) int: the UAVs it believes lost."""
    return np.sum(np.asarray(known_owner) < 0, axis=-1)


def believed_target(known_owner: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """The target shape each UAV believes in, (..., N, S) bool: the grid minus its
    :func:`believed_dead` trailing slots (``coverage.target_mask`` on the beliefs)."""
    return rank >= believed_dead(known_owner)[..., None]


def believed_holes(known_owner: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """Slots of the believed target believed unowned, (..., N, S) bool."""
    return believed_target(known_owner, rank) & (np.asarray(known_owner) < 0)


def believed_surplus(known_owner: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """Slots outside the believed target believed owned, (..., N, S) bool (their believed
    owners, ``known_owner``, are the believed repair candidates)."""
    return ~believed_target(known_owner, rank) & (np.asarray(known_owner) >= 0)


def slot_distances(offsets: np.ndarray) -> np.ndarray:
    """Squared horizontal distances (S, S) m^2 between the plan's slots, ``dx dx + dy dy``."""
    dx = offsets[None, :, 0] - offsets[:, None, 0]
    dy = offsets[None, :, 1] - offsets[:, None, 1]
    return dx * dx + dy * dy


def local_matching(known_owner: np.ndarray, rank: np.ndarray,
                   offsets: np.ndarray) -> np.ndarray:
    """The hole each believed surplus slot is matched to in each UAV's beliefs, (..., N, S)
    int (-1: none, and for every slot that is not believed surplus).

    Greedy, closest pair first by the plan distance between the surplus slot and the hole
    (:func:`slot_distances`; ties: the lower surplus slot, then the lower hole), until no
    believed surplus slot or hole is left: the sim's ``assign_surplus`` rule on the
    beliefs, with the surplus UAVs on their slots.
    """
    owner = np.asarray(known_owner)
    shape = owner.shape
    flat = owner.reshape(-1, shape[-1])
    holes = believed_holes(flat, rank)
    surplus = believed_surplus(flat, rank)
    out = np.full(flat.shape, -1, dtype=np.int64)
    rows = np.flatnonzero(holes.any(axis=-1) & surplus.any(axis=-1))
    if rows.size:
        S = shape[-1]
        cost = np.where(surplus[rows, :, None] & holes[rows, None, :],
                        slot_distances(offsets), np.inf)  # (R, S surplus, S holes)
        matched = np.full((rows.size, S), -1, dtype=np.int64)
        every = np.arange(rows.size)
        for _ in range(int(min(surplus[rows].sum(-1).max(), holes[rows].sum(-1).max()))):
            pick = np.argmin(cost.reshape(rows.size, S * S), axis=-1)
            s, h = np.divmod(pick, S)
            ok = np.isfinite(cost[every, s, h])
            matched[every[ok], s[ok]] = h[ok]
            cost[every[ok], s[ok], :] = np.inf
            cost[every[ok], :, h[ok]] = np.inf
        out[rows] = matched
    return out.reshape(shape)


def own_hole(known_owner: np.ndarray, slot_of: np.ndarray, rank: np.ndarray,
             offsets: np.ndarray) -> np.ndarray:
    """The hole :func:`local_matching` gives each UAV's own slot ``slot_of`` (..., N) in its
    own beliefs, (..., N) int (-1: none: not believed surplus, or no hole left for it)."""
    matched = local_matching(known_owner, rank, offsets)
    return np.take_along_axis(matched, np.asarray(slot_of)[..., None], axis=-1)[..., 0]


__all__ = ["believed_dead", "believed_holes", "believed_surplus", "believed_target",
           "current_owners", "local_matching", "own_hole", "slot_distances"]
