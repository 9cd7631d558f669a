"""The communication links between UAVs: the one rule, and the views every consumer takes.

A link is a fact of the simulation, not something each reader rebuilds. The backends
compute the links of every swarm at every reset and step with :func:`uav_links` (the numba
and torch backends mirror it, guarded by ``tests/test_kernels.py`` and
``tests/test_torch_backend.py``), and the :class:`~swarm_env.sim.geometry.Geometry` carries
them as ``adjacency`` (B, N, N) bool, symmetric. Everything downstream reads them from
there: connectivity and cut vertices, the observations' neighbour blocks, the consensus
laws of the action layers (:mod:`swarm_env.envs.residual`, :mod:`swarm_env.envs.shift`),
and CCC and the Fig. 13 planners (:mod:`swarm_env.policies.tracking`). So a link the sim
does not have is absent for every one of them (``tests/test_links.py``).

The rule (eq. 7): two UAVs are linked when

1. **they are meant to talk** (:func:`grid_pairs`): both alive, owning 4-connected grid
   neighbour slots (left/right/front/back);
2. **the channel carries** (:func:`channel`): within ``comm_radius`` (3-D distance) when one
   is set.

What a consumer needs beyond the sim's links is a *view* of them, defined here too:

- :func:`member_links`: the links among a subset of the UAVs (the layers and CCC take the
  UAVs that fly a repair out of the consensus graph);
- :func:`planned_links`: the links a formation would have once some UAVs hold other slots
  (CCC's no-intercept fallback moves a UAV's formation offset to the hole and gives it the
  hole's neighbours in the consensus before it arrives). Pairs whose slots do not change
  keep the sim's links; only pairs with a re-slotted UAV follow the rule on the planned
  slots.

Extending the link model (packet loss, latency, jamming zones) means extending
:func:`channel` (and its mirrors in the numba and torch backends): every consumer then
sees the degraded links without a change of its own. What is memoryless (a jamming zone
at the current time, a loss drawn per step from the swarm's generator) is one more mask
AND-ed in there; what has memory (latency: the messages still in flight) is per-link state
the backend keeps beside its ``Caches`` and resets with the swarm.
"""

from __future__ import annotations

import numpy as np

from swarm_env.sim.topology import slot_adjacency


def grid_pairs(slot_of: np.ndarray, alive: np.ndarray, rows: int, cols: int) -> np.ndarray:
    """UAV pairs meant to talk, (..., N, N) bool: both alive and on 4-connected grid
    neighbour slots (eq. 7). ``slot_of`` (..., N) owned slots (-1: none), ``alive`` (..., N)."""
    slot_of = np.asarray(slot_of)
    valid = alive & (slot_of >= 0)
    s = np.where(valid, slot_of, 0)
    pairs = slot_adjacency(rows, cols)[s[..., :, None], s[..., None, :]]
    pairs &= valid[..., :, None] & valid[..., None, :]
    return pairs


def channel(positions: np.ndarray | None, comm_radius: float | None) -> np.ndarray | bool:
    """Pairs whose radio link carries, (..., N, N) bool, or True when nothing limits it:
    3-D distance (``positions`` (..., N, 3), m) within ``comm_radius`` (m; None: unlimited)."""
    if comm_radius is None:
        return True
    if positions is None:
        raise ValueError("the links need positions when comm_radius is set")
    diff = positions[..., :, None, :] - positions[..., None, :, :]
    return np.einsum("...k,...k->...", diff, diff) <= comm_radius * comm_radius


def uav_links(slot_of: np.ndarray, alive: np.ndarray, rows: int, cols: int,
              positions: np.ndarray | None = None,
              comm_radius: float | None = None) -> np.ndarray:
    """The communication links O_n between UAVs, (..., N, N) bool (eq. 7): the rule of the
    module docstring, :func:`grid_pairs` where the :func:`channel` carries."""
    links = grid_pairs(slot_of, alive, rows, cols)
    carries = channel(positions, comm_radius)
    if carries is not True:
        links &= carries
    return links


def member_links(links: np.ndarray, members: np.ndarray) -> np.ndarray:
    """The links (..., N, N) among the UAVs ``members`` (..., N) bool alone: a link survives
    when both its ends are members."""
    members = np.asarray(members, dtype=bool)
    return links & members[..., :, None] & members[..., None, :]


def planned_links(links: np.ndarray, slot_of: np.ndarray, planned_slot_of: np.ndarray,
                  members: np.ndarray, rows: int, cols: int,
                  positions: np.ndarray | None = None,
                  comm_radius: float | None = None) -> np.ndarray:
    """Links (..., N, N) among ``members`` once each UAV holds ``planned_slot_of`` (..., N)
    instead of ``slot_of``: the sim's ``links`` between UAVs that keep their slot, the rule
    (:func:`uav_links`) on the planned slots for every pair with a re-slotted UAV."""
    kept = member_links(links, members)
    moved = np.asarray(planned_slot_of) != np.asarray(slot_of)
    if not moved.any():
        return kept
    planned = uav_links(planned_slot_of, members, rows, cols, positions, comm_radius)
    either = moved[..., :, None] | moved[..., None, :]
    return np.where(either, planned, kept)


__all__ = ["channel", "grid_pairs", "member_links", "planned_links", "uav_links"]
