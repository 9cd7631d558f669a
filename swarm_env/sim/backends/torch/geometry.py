"""Geometry of the torch backend: the numpy reference's array functions, on tensors.

Each function mirrors the reference function it names (:mod:`swarm_env.sim.coverage`,
:mod:`swarm_env.sim.links`, :mod:`swarm_env.sim.topology`) over a leading swarm axis, with
the same formulas in the same order, so float64 results agree with numpy to rounding. What
differs is only what keeps a GPU busy and synchronisation-free: no boolean-mask indexing
(masks and ``torch.where`` instead), scatters into a spare column instead of indexing by
the alive UAVs, per-component differences instead of (B, N, N, 3) arrays. Three steps
depend on the data, each preceded by one small device-to-host read, and run only for the
swarms that need them: slot takeovers (:func:`claim_slots`, a loop over the UAVs
vectorised over the claiming swarms), connectivity and cut vertices (:func:`connectivity`,
when the links changed) and the surplus matching (:func:`assign_surplus`, while repairs
are due).
"""

from __future__ import annotations

import math

import torch

from swarm_env.sim.backends.torch.ops import interval_overlap

Tensor = torch.Tensor


def gather_rows(x: Tensor, index: Tensor) -> Tensor:
    """``x[b, index[b, i]]`` for x (K, S, ...) and index (K, N): (K, N, ...)."""
    extra = x.shape[2:]
    idx = index.reshape(*index.shape, *([1] * len(extra))).expand(*index.shape, *extra)
    return torch.gather(x, 1, idx)


def follow_origin(prev_origin, step, positions, offsets_of_uav, alive, spacing, locked,
                  frame_velocities, lock_radius, hold_speed):
    """``coverage.follow_origin``: new origin (K, 2) and lock flags (K,)."""
    rel = positions[..., :2] - offsets_of_uav
    predicted = prev_origin + step
    dist2 = ((rel - predicted[..., None, :]) ** 2).sum(-1)
    inlier = alive & (dist2 < (0.5 * spacing) ** 2)
    slow = (frame_velocities[..., :2] ** 2).sum(-1) < hold_speed ** 2
    holding = alive & (dist2 < lock_radius ** 2) & slow
    half = alive.sum(-1).clamp_min(1)
    n_holding = holding.sum(-1)
    tracking = locked & (n_holding > 0)
    enough = inlier.sum(-1) * 2 >= half
    weights = torch.where(tracking[..., None], holding,
                          torch.where(enough[..., None], inlier, alive)).to(rel.dtype)
    total = weights.sum(-1)
    mean = (weights[..., None] * rel).sum(-2) / total.clamp_min(1.0)[..., None]
    return (torch.where((total > 0)[..., None], mean, predicted),
            tracking | (n_holding * 2 >= half))


def filled_slots(rel, alive, rows, cols, spacing, altitude, fill_radius, tolerance):
    """``coverage.filled_slots`` (with ``nearest_slot``): filled (K, S), nearest, on_slot."""
    col = torch.clamp(torch.round(rel[..., 0] / spacing), 0, cols - 1)
    row = torch.clamp(torch.round(rel[..., 1] / spacing), 0, rows - 1)
    dist = torch.hypot(rel[..., 0] - spacing * col, rel[..., 1] - spacing * row)
    nearest = row.long() * cols + col.long()
    on_slot = alive & (dist <= fill_radius) & ((rel[..., 2] - altitude).abs() <= tolerance)
    S = rows * cols
    filled = torch.zeros(nearest.shape[0], S + 1, dtype=torch.bool, device=rel.device)
    filled.scatter_(1, torch.where(on_slot, nearest, S), True)  # column S: nobody's
    return filled[:, :S], nearest, on_slot


def claim_slots(slot_of, alive, nearest, on_slot) -> None:
    """``coverage.claim_slots`` of K swarms at once, in place on ``slot_of`` (K, N).

    The reference walks the UAVs in order (a takeover changes the owners the next UAV
    sees), so this loops over the UAVs that sit on a slot, each step vectorised over
    the swarms. Called only for swarms with a claim (rare).
    """
    K, N = slot_of.shape
    rows = torch.arange(K, device=slot_of.device)
    for i in torch.nonzero(on_slot.any(0)).flatten().tolist():
        target = nearest[:, i]
        act = on_slot[:, i] & (target != slot_of[:, i])
        match = alive & (slot_of == target[:, None])
        has_owner = match.any(1)
        owner = match.to(torch.int8).argmax(1)  # the first alive owner of the target
        owner_on = on_slot[rows, owner] & (nearest[rows, owner] == target)
        act = act & ~(has_owner & owner_on)  # an owner on its slot keeps it
        swap = act & has_owner
        mine = slot_of[:, i].clone()
        slot_of[rows, owner] = torch.where(swap, mine, slot_of[rows, owner])
        slot_of[:, i] = torch.where(act, target, mine)


def target_mask(num_alive: Tensor, rank: Tensor) -> Tensor:
    """``coverage.target_mask``: (K, S) bool."""
    return rank >= (rank.shape[0] - num_alive)[:, None]


def footprint_coverage(rel, alive, offsets, target, side, altitude, scales_with_altitude):
    """``coverage.footprint_coverage``: coverage (K,) and best overlap (K, S)."""
    half0 = 0.5 * side
    if scales_with_altitude:
        half = half0 * torch.clamp(rel[..., 2] / altitude, 0.0, 2.0)
    else:
        half = torch.full_like(rel[..., 2], half0)
    half = torch.where(alive, half, 0.0)[..., None, :]  # (K, 1, N)
    cap = 2.0 * torch.clamp_max(half, half0)
    dx = (offsets[:, 0, None] - rel[..., None, :, 0]).abs()  # (K, S, N)
    dy = (offsets[:, 1, None] - rel[..., None, :, 1]).abs()
    best = (interval_overlap(half0, half, cap, dx) * interval_overlap(half0, half, cap, dy)
            ).amax(-1) / (side * side)
    n_target = target.sum(-1)
    covered = torch.where(target, best, 0.0).sum(-1)
    coverage = torch.where(n_target > 0, covered / n_target.clamp_min(1).to(best.dtype), 1.0)
    return coverage, best


def pair_distances(pos, alive):
    """``coverage.pair_distances`` (K, N, N) and the squared distances (every pair)."""
    dx, dy, dz = (pos[..., :, None, k] - pos[..., None, :, k] for k in range(3))
    d2 = dx * dx + dy * dy + dz * dz
    N = pos.shape[-2]
    eye = torch.eye(N, dtype=torch.bool, device=pos.device)
    both = alive[..., :, None] & alive[..., None, :] & ~eye
    return torch.where(both, torch.sqrt(d2), math.inf), d2


def jammed(pos, table, time):
    """``comm.jammed``: (K, N) bool, UAVs inside an active jamming zone of ``table``
    (K, Z, 7) at ``time`` (K,) s; None when no swarm has a zone."""
    if table.shape[1] == 0:
        return None
    t = time.to(table.dtype)[:, None]
    start, duration = table[..., 0], table[..., 1]
    active = (t >= start - 1e-9) & (t < start + duration - 1e-9)  # (K, Z)
    elapsed = t - start
    cx = table[..., 2] + table[..., 5] * elapsed
    cy = table[..., 3] + table[..., 6] * elapsed
    dx = pos[:, :, None, 0] - cx[:, None, :]  # (K, N, Z)
    dy = pos[:, :, None, 1] - cy[:, None, :]
    radius = table[..., 4][:, None, :]
    return (active[:, None, :] & (dx * dx + dy * dy < radius * radius)).any(-1)


def uav_links(slot_of, alive, slot_adjacency, d2=None, comm_radius=None, jam=None):
    """``links.uav_links``: (K, N, N) bool; ``d2`` squared pair distances, ``jam`` (K, N)
    the jammed UAVs (None: none)."""
    valid = alive & (slot_of >= 0)
    s = torch.where(valid, slot_of, 0)
    adj = slot_adjacency[s[..., :, None], s[..., None, :]]
    adj = adj & valid[..., :, None] & valid[..., None, :]
    if comm_radius is not None:
        adj = adj & (d2 <= comm_radius * comm_radius)
    if jam is not None:
        adj = adj & ~jam[..., :, None] & ~jam[..., None, :]
    return adj


def components(adjacency: Tensor, nodes: Tensor) -> Tensor:
    """``topology.components``: connected components (K,) of the ``nodes`` (K, N)."""
    K, N = nodes.shape
    a = adjacency & nodes[:, :, None] & nodes[:, None, :]
    index = torch.arange(N, device=nodes.device)
    label = torch.where(nodes, index, N)
    for _ in range(N):
        grown = torch.minimum(label, torch.where(a, label[:, None, :], N).amin(-1))
        if torch.equal(grown, label):
            break
        label = grown
    return (nodes & (label == index)).sum(-1)


def perfect_heard(pos, vel, alive, slot_of, owner, adjacency, neighbours):
    """``comm.exchange`` on perfect links (no loss, latency or hold): the heard fields and
    the message counts, in ``Geometry`` names."""
    K, N = alive.shape
    nbr = neighbours[slot_of]  # (K, N, 4)
    current = torch.where((nbr >= 0) & alive[..., None],
                          torch.gather(owner, 1, nbr.clamp_min(0).reshape(K, -1)).reshape(
                              K, N, 4), -1)
    linked = (current >= 0) & torch.gather(adjacency, 2, current.clamp_min(0))
    j = current.clamp_min(0).reshape(K, N * 4)
    on = linked[..., None]
    sent = (current >= 0).sum((1, 2))
    delivered = linked.sum((1, 2))
    return {"heard": linked, "heard_uav": torch.where(linked, current, -1),
            "heard_pos": torch.where(on, gather_rows(pos, j).reshape(K, N, 4, 3), 0.0),
            "heard_vel": torch.where(on, gather_rows(vel, j).reshape(K, N, 4, 3), 0.0),
            "heard_age": torch.zeros_like(current), "messages_sent": sent,
            "messages_delivered": delivered, "messages_dropped": torch.zeros_like(sent),
            "messages_blocked": sent - delivered}


def connectivity(adjacency: Tensor, nodes: Tensor) -> tuple[Tensor, Tensor]:
    """``topology.is_connected`` and ``topology.cut_vertices`` of K graphs at once.

    N + 1 node sets per graph (each node removed in turn, then none) grow from their
    first node by (K, N + 1, N) x (K, N, N) products until nothing changes, as
    ``topology.reachable`` does; returns connected (K,) and cut vertices (K, N).
    """
    K, N = nodes.shape
    eye = torch.eye(N, dtype=torch.bool, device=nodes.device)
    sets = torch.cat([nodes[:, None, :] & ~eye, nodes[:, None, :]], dim=1)  # (K, N + 1, N)
    first = sets.to(torch.int8).argmax(-1, keepdim=True)
    reach = torch.zeros_like(sets).scatter_(-1, first, True) & sets
    links = adjacency.to(torch.float32)
    for _ in range(N):
        grown = reach | ((torch.matmul(reach.to(torch.float32), links) > 0) & sets)
        if torch.equal(grown, reach):
            break
        reach = grown
    whole = (reach | ~sets).all(-1)  # (K, N + 1): each set connected
    return whole[:, N], nodes & ~whole[:, :N]


def assign_surplus(pos, alive, slot_of, target, owner, slot_world) -> Tensor:
    """``coverage.assign_surplus`` of K swarms: assigned (K, N), -1 for none.

    Greedy, closest horizontal pair first; ties go to the lowest UAV, then slot, as in the
    reference (``argmin`` returns the first minimum of the row-major (UAV, slot) table).
    One round per match: as many rounds as the largest swarm has matches.
    """
    K, N = slot_of.shape
    S = target.shape[1]
    surplus = alive & ~torch.gather(target, 1, slot_of)
    vacant = target & (owner < 0)
    dx = slot_world[:, None, :, 0] - pos[:, :, None, 0]  # (K, N, S)
    dy = slot_world[:, None, :, 1] - pos[:, :, None, 1]
    d2 = torch.where(surplus[:, :, None] & vacant[:, None, :], dx * dx + dy * dy, math.inf)
    assigned = torch.full((K, N), -1, dtype=torch.long, device=pos.device)
    rounds = int(torch.minimum(surplus.sum(1), vacant.sum(1)).max()) if K else 0
    uav = torch.arange(N, device=pos.device)
    slot = torch.arange(S, device=pos.device)
    for _ in range(rounds):
        flat = d2.reshape(K, N * S)
        pick = flat.argmin(1)
        ok = torch.isfinite(torch.gather(flat, 1, pick[:, None])[:, 0])
        i, s = pick // S, pick % S
        mine = (uav == i[:, None]) & ok[:, None]  # (K, N)
        assigned = torch.where(mine, s[:, None], assigned)
        taken = (slot == s[:, None]) & ok[:, None]  # (K, S)
        d2 = d2.masked_fill(mine[:, :, None] | taken[:, None, :], math.inf)
    return assigned


__all__ = ["assign_surplus", "claim_slots", "components", "connectivity", "filled_slots",
           "follow_origin", "footprint_coverage", "gather_rows", "jammed", "pair_distances",
           "perfect_heard", "target_mask", "uav_links"]
