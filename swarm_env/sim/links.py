"""The communication links between UAVs: the one rule, and the views every consumer takes.

A link is a fact of the simulation, not something each reader rebuilds. The backends
compute the links of every swarm at every reset and step with :func:`uav_links` (the numba
and torch backends mirror it, guarded by ``tests/test_kernels.py`` and
``tests/test_torch_backend.py``), and the :class:`~swarm_env.sim.geometry.Geometry` carries
them as ``adjacency`` (B, N, N) bool, symmetric. Everything downstream reads them from
there: connectivity and cut vertices, the observations' neighbour blocks, the consensus
laws of the action layers (:mod:`swarm_env.envs.layers.formation`, for the residual and
shift layers),
and CCC and the Fig. 13 planners (:mod:`swarm_env.policies.tracking`). So a link the sim
does not have is absent for every one of them (``tests/test_links.py``).

The rule (eq. 7): two UAVs are linked when

1. **they are meant to talk** (:func:`grid_pairs`): both alive, owning 4-connected grid
   neighbour slots (left/right/front/back);
2. **the channel carries** (:func:`channel`): within ``comm_radius`` (3-D distance) when one
   is set, and neither end inside an active jamming zone (``StrikeConfig.jamming``,
   :func:`swarm_env.sim.comm.jammed`).

These are the *physical* links, ``adjacency``: connectivity, cut vertices, partitions and
the observations' neighbour blocks read them. What a UAV actually *receives* over them
(packet loss, latency, the hold of the last message: :mod:`swarm_env.sim.comm`) is the
*heard graph*, the geometry's ``heard_uav`` per grid direction: every consensus law reads
that (:func:`heard_links`, with the estimates' :func:`staleness`). With the default
perfect links the two are the same graph and the estimates are the true states.

What a consumer needs beyond the sim's links is a *view* of them, defined here too:

- :func:`member_links`: the links among a subset of the UAVs (the layers and CCC take the
  UAVs that fly a repair out of the consensus graph);
- :func:`planned_links`: the links a formation would have once some UAVs hold other slots
  (CCC's no-intercept fallback moves a UAV's formation offset to the hole and gives it the
  hole's neighbours in the consensus before it arrives). Pairs whose slots do not change
  keep the sim's links; only pairs with a re-slotted UAV follow the rule on the planned
  slots.

- :func:`heard_links`: the directed graph of the messages each UAV uses (row i: the UAVs
  i heard), among a subset of the UAVs;
- :func:`staleness`: how far the heard estimates are from the true states, the term that
  turns a Laplacian on the true states into the consensus on the estimates.

A memoryless channel rule (range, a jamming zone at the current time) is a mask AND-ed
in :func:`channel` (and its mirrors in the numba and torch backends); what has memory
(messages in flight, the last message kept) is :mod:`swarm_env.sim.comm`'s state.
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


def channel(positions: np.ndarray | None, comm_radius: float | None,
            jammed: np.ndarray | None = None) -> np.ndarray | bool:
    """Pairs whose radio link carries, (..., N, N) bool, or True when nothing limits it:
    3-D distance (``positions`` (..., N, 3), m) within ``comm_radius`` (m; None: unlimited)
    and neither end ``jammed`` (..., N) bool (inside an active jamming zone; None: none)."""
    carries: np.ndarray | bool = True
    if comm_radius is not None:
        if positions is None:
            raise ValueError("the links need positions when comm_radius is set")
        diff = positions[..., :, None, :] - positions[..., None, :, :]
        carries = np.einsum("...k,...k->...", diff, diff) <= comm_radius * comm_radius
    if jammed is not None:
        free = ~np.asarray(jammed, dtype=bool)
        both = free[..., :, None] & free[..., None, :]
        carries = both if carries is True else carries & both
    return carries


def uav_links(slot_of: np.ndarray, alive: np.ndarray, rows: int, cols: int,
              positions: np.ndarray | None = None, comm_radius: float | None = None,
              jammed: np.ndarray | None = None) -> np.ndarray:
    """The communication links O_n between UAVs, (..., N, N) bool (eq. 7): the rule of the
    module docstring, :func:`grid_pairs` where the :func:`channel` carries."""
    links = grid_pairs(slot_of, alive, rows, cols)
    carries = channel(positions, comm_radius, jammed)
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


def heard_links(heard_uav: np.ndarray, members: np.ndarray) -> np.ndarray:
    """The heard graph (..., N, N) bool, directed: row i has the UAVs whose message i uses
    (``heard_uav`` (..., N, 4), -1 for none: the geometry's), among ``members`` (..., N)."""
    n = heard_uav.shape[-2]
    heard = heard_uav[..., :, :, None] == np.arange(n)  # (..., N, 4, N)
    return member_links(heard.any(axis=-2), members)


def staleness(links: np.ndarray, heard_uav: np.ndarray, heard_pos: np.ndarray,
              heard_vel: np.ndarray, heard_age: np.ndarray, pos: np.ndarray,
              vel: np.ndarray, reference_velocity: np.ndarray, control_dt: float
              ) -> tuple[np.ndarray, np.ndarray] | None:
    """The estimate errors the consensus adds to its Laplacian terms, or None when every
    estimate it uses is exact.

    For each UAV i, the sums over its heard directions k whose pair (i, heard_uav) is in
    ``links`` (..., N, N) of ``x_j - x_hat_k`` and ``v_j - v_hat_k`` (..., N, 3): then
    ``L x + dx`` is eq. 13's ``sum_k (x_i - x_hat_k)``. ``heard_*`` (..., N, 4[, 3]) are the
    geometry's, ``pos``, ``vel`` (..., N, 3) the true states (m, m/s). The law's estimate
    ``x_hat`` is the sent position predicted over the message's age (``heard_age`` steps
    of ``control_dt`` s) with the ``reference_velocity`` (2,) m/s (the formation's),
    not the sender's own as the geometry's ``heard_pos`` is: the delay-robust form of
    :mod:`swarm_env.control.consensus`. None (exactly 0) when no such estimate is older
    than the step (``heard_age`` 0).
    """
    j = np.maximum(heard_uav, 0)
    used = (heard_uav >= 0) & np.take_along_axis(links, j, axis=-1)  # (..., N, 4)
    if not np.any(used & (heard_age > 0)):
        return None
    ref = np.zeros(3)
    ref[:2] = np.asarray(reference_velocity, dtype=float)[:2]
    # the sim dead-reckons with the sender's velocity; the law predicts with the reference
    # (stable for any delay: swarm_env.control.consensus)
    est = heard_pos + (ref - heard_vel) * (heard_age * control_dt)[..., None]
    dx = np.zeros(pos.shape)
    dv = np.zeros(vel.shape)
    for k in range(heard_uav.shape[-1]):
        jk = j[..., k, None]
        true_x = np.take_along_axis(pos, jk, axis=-2)
        true_v = np.take_along_axis(vel, jk, axis=-2)
        on = used[..., k, None]
        dx += np.where(on, true_x - est[..., k, :], 0.0)
        dv += np.where(on, true_v - heard_vel[..., k, :], 0.0)
    return dx, dv


__all__ = ["channel", "grid_pairs", "heard_links", "member_links", "planned_links",
           "staleness", "uav_links"]
