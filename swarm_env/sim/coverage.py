"""Coverage geometry: formation frame, target shape, holes, footprint coverage, distances.

Conventions (docs/design.md, section 5):

- **Formation frame.** Slots move with the formation: slot ``s`` sits at
  ``origin + E_s`` horizontally and at the nominal altitude ``z0``. The ``origin`` is the
  mean of ``p_i - E_(slot_i)`` over *inliers*, the alive UAVs within half a spacing of
  where the previous origin, advanced at the commanded velocity, puts their slot (so a UAV
  flying off to repair does not drag the frame). When fewer than half the alive UAVs are
  inliers (e.g. a scattered start), all alive UAVs are used. Once half the UAVs *hold*
  their slots (within ``lock_radius`` of them and slower than ``hold_speed`` relative to
  the commanded velocity) the frame *locks* (:func:`follow_origin`): it then follows only
  the holding UAVs while any is left. So a reconfiguration that moves most UAVs at once (a
  whole-formation re-plan) can neither drag the frame nor, through UAVs that still own
  the slots they are leaving, pull it along (a departing UAV is fast before it is far).
- **Target shape** with ``n`` alive UAVs: all slots but the ``N - n`` trailing ones, in the
  fixed order of :func:`trailing_order` (depends only on the heading and ``n``).
- **Hole**: a target slot with no alive UAV within ``fill_radius`` horizontally and
  ``fill_altitude_tolerance`` vertically of it.
- **Coverage**: mean over target slots of the best overlap (fraction of the slot's
  footprint area) of any alive UAV's square footprint with the slot's footprint. A UAV's
  footprint side grows linearly with altitude (clipped to [0, 2] x nominal) when
  ``footprint_scales_with_altitude`` is set. A perfect formation has coverage 1.0.
"""

from __future__ import annotations

import numpy as np


def heading_of(velocity) -> np.ndarray:
    """Unit horizontal heading of a formation velocity; +x when the velocity is zero."""
    v = np.asarray(velocity, dtype=float)[:2]
    norm = np.hypot(v[0], v[1])
    return np.array([1.0, 0.0]) if norm < 1e-9 else v / norm


def trailing_order(offsets: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Slots sorted trailing edge first: by position along the heading, corners first.

    Ties along the heading (a whole trailing row) are broken by distance from the
    formation's centre line (farthest first, so the remaining shape stays compact and
    connected), then by side, then by slot number.
    """
    along = np.round(offsets @ heading, 6)
    perp = offsets @ np.array([-heading[1], heading[0]])
    centred = np.round(perp - perp.mean(), 6)
    return np.lexsort((np.arange(len(offsets)), np.sign(centred), -np.abs(centred), along))


def target_mask(num_alive: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """Target shape (..., S) bool from alive counts (...,) and each slot's trailing rank (S,)."""
    n_slots = rank.shape[0]
    return rank >= (n_slots - np.asarray(num_alive)[..., None])


def update_origin(prev_origin: np.ndarray, step: np.ndarray, positions: np.ndarray,
                  offsets_of_uav: np.ndarray, alive: np.ndarray, spacing: float) -> np.ndarray:
    """New formation origin (..., 2) of an unlocked frame (see :func:`follow_origin`)."""
    unlocked = np.zeros(np.shape(alive)[:-1], dtype=bool)
    return follow_origin(prev_origin, step, positions, offsets_of_uav, alive, spacing,
                         unlocked)[0]


FRAME_LOCK_RADII = 2.0  # fill radii: how close to its slot a UAV must be to hold it
FRAME_HOLD_SPEED = 0.5  # m/s: how slow, relative to the formation, a holding UAV is


def follow_origin(prev_origin: np.ndarray, step: np.ndarray, positions: np.ndarray,
                  offsets_of_uav: np.ndarray, alive: np.ndarray, spacing: float,
                  locked: np.ndarray, frame_velocities: np.ndarray | None = None,
                  lock_radius: float = 1.0,
                  hold_speed: float = FRAME_HOLD_SPEED) -> tuple[np.ndarray, np.ndarray]:
    """New formation origin (..., 2) m and lock flags (...,) from positions (..., N, 3).

    ``step`` (..., 2) is how far the commanded velocity moved the frame since
    ``prev_origin``; ``offsets_of_uav`` (..., N, 2) are the UAVs' slot offsets E;
    ``locked`` (...,) says the frame was locked at the previous step;
    ``frame_velocities`` (..., N, 2) m/s are the UAVs' velocities minus the commanded one
    (None: no UAV holds, the frame never locks). *Holding* UAVs are within ``lock_radius``
    (m) of their predicted slot and slower than ``hold_speed`` (m/s) in the frame. A locked
    frame follows the holding UAVs' mean while any is left; otherwise the inliers' mean
    (within half a spacing) when they are at least half the alive UAVs, else all alive
    UAVs' mean. The frame locks once half the alive UAVs hold. See the module docstring.
    """
    rel = positions[..., :2] - offsets_of_uav
    predicted = prev_origin + step
    dist2 = np.sum((rel - predicted[..., None, :]) ** 2, axis=-1)
    inlier = alive & (dist2 < (0.5 * spacing) ** 2)
    if frame_velocities is None:
        holding = np.zeros_like(inlier)
    else:
        slow = np.sum(np.asarray(frame_velocities)[..., :2] ** 2, axis=-1) < hold_speed ** 2
        holding = alive & (dist2 < lock_radius ** 2) & slow
    half = np.maximum(alive.sum(axis=-1), 1)
    n_holding = holding.sum(axis=-1)
    tracking = np.asarray(locked) & (n_holding > 0)
    enough = inlier.sum(axis=-1) * 2 >= half
    weights = np.where(tracking[..., None], holding,
                       np.where(enough[..., None], inlier, alive)).astype(float)
    total = weights.sum(axis=-1)
    mean = np.einsum("...n,...nk->...k", weights, rel) / np.maximum(total, 1.0)[..., None]
    return np.where((total > 0)[..., None], mean, predicted), tracking | (n_holding * 2 >= half)


def nearest_slot(rel_xy: np.ndarray, rows: int, cols: int, spacing: float):
    """Nearest grid slot and horizontal distance to it for frame positions (..., N, 2)."""
    col = np.clip(np.rint(rel_xy[..., 0] / spacing), 0, cols - 1).astype(np.int64)
    row = np.clip(np.rint(rel_xy[..., 1] / spacing), 0, rows - 1).astype(np.int64)
    d = np.hypot(rel_xy[..., 0] - spacing * col, rel_xy[..., 1] - spacing * row)
    return row * cols + col, d


def filled_slots(rel: np.ndarray, alive: np.ndarray, rows: int, cols: int, spacing: float,
                 altitude: float, fill_radius: float, altitude_tolerance: float):
    """Which slots have an alive UAV on them, (..., S) bool, plus each UAV's nearest slot.

    ``rel`` (..., N, 3) are positions relative to the formation origin (z absolute).
    Returns ``(filled, nearest, on_slot)`` where ``on_slot`` (..., N) says the UAV is
    within the fill tolerances of its ``nearest`` slot. Needs ``fill_radius < spacing / 2``
    so a UAV can fill at most one slot.
    """
    nearest, dist = nearest_slot(rel[..., :2], rows, cols, spacing)
    on_slot = alive & (dist <= fill_radius) & (np.abs(rel[..., 2] - altitude) <= altitude_tolerance)
    batch = rel.shape[:-2]
    filled = np.zeros((*batch, rows * cols), dtype=bool)
    flat = filled.reshape(-1, rows * cols)
    b = np.broadcast_to(np.arange(flat.shape[0]).reshape(*batch, 1), on_slot.shape)
    flat[b[on_slot], nearest[on_slot]] = True
    return filled, nearest, on_slot


def interval_overlap(half0, half, cap, distance):
    """Overlap length (m) of intervals of half-widths half0 and half whose centres are
    ``distance`` apart, capped at ``cap`` (the shorter interval's length).

    Scalar-style: runs on numpy arrays here and compiled on scalars in
    the numba backend (:mod:`swarm_env.sim.backends`).
    """
    return np.minimum(np.maximum(half0 + half - distance, 0.0), cap)


def claim_slots(slot_of, alive, nearest, on_slot) -> None:
    """Topology reconstruction of one swarm, in place on ``slot_of`` (N,) int.

    A UAV sitting on a slot (``on_slot`` (N,) bool, its ``nearest`` (N,) slot) that is
    vacant, or whose alive owner is away from it, takes the slot over; the previous owner
    (if alive) gets the claimant's old slot, so alive UAVs always own distinct slots.
    Scalar loops: called from Python by the numpy engine only for swarms with a claim
    (rare), and compiled by the numba backend (:mod:`swarm_env.sim.backends`).
    """
    n = slot_of.shape[0]
    for i in range(n):
        target = nearest[i]
        if not on_slot[i] or target == slot_of[i]:
            continue
        owner = -1
        for j in range(n):
            if alive[j] and slot_of[j] == target:
                owner = j
                break
        if owner >= 0:
            if on_slot[owner] and nearest[owner] == target:
                continue  # the owner is on its slot: no takeover
            slot_of[owner] = slot_of[i]
        slot_of[i] = target


def assign_surplus(pos, alive, slot_of, target, owner, slot_world, assigned) -> None:
    """Match the surplus UAVs of one swarm to its vacant target slots, in place on ``assigned``.

    Surplus UAVs are alive UAVs whose slot left the target shape; vacant slots are target
    slots no alive UAV owns (there are as many of each while every alive UAV owns a
    slot). Greedy matching, closest horizontal pair first (ties: lowest UAV, then slot),
    so each repair candidate knows which hole is its own. ``pos`` (N, 3), ``slot_world``
    (S, 3) world positions, ``alive`` (N,), ``slot_of`` (N,), ``target`` (S,), ``owner`` (S,)
    (-1 for none); ``assigned`` (N,) gets the slot or -1. Scalar loops, compiled by
    the numba backend (:mod:`swarm_env.sim.backends`); O(k^3) in the number of vacancies k.
    """
    n = slot_of.shape[0]
    n_slots = target.shape[0]
    for i in range(n):
        assigned[i] = -1
    taken = np.zeros(n_slots, dtype=np.bool_)
    while True:
        best = np.inf
        pick_i = -1
        pick_s = -1
        for i in range(n):
            if not alive[i] or target[slot_of[i]] or assigned[i] >= 0:
                continue
            for s in range(n_slots):
                if not target[s] or owner[s] >= 0 or taken[s]:
                    continue
                dx = slot_world[s, 0] - pos[i, 0]
                dy = slot_world[s, 1] - pos[i, 1]
                d2 = dx * dx + dy * dy
                if d2 < best:
                    best = d2
                    pick_i = i
                    pick_s = s
        if pick_i < 0:
            return
        assigned[pick_i] = pick_s
        taken[pick_s] = True


def footprint_coverage(rel: np.ndarray, alive: np.ndarray, offsets: np.ndarray,
                       target: np.ndarray, side: float, altitude: float,
                       scales_with_altitude: bool) -> tuple[np.ndarray, np.ndarray]:
    """Coverage fraction (...,) and best overlap per slot (..., S) (module docstring).

    ``rel`` (..., N, 3) frame positions, ``offsets`` (S, 2) slot offsets, ``target``
    (..., S) the target shape. Coverage is 1.0 when the target shape is empty.
    """
    half0 = 0.5 * side
    if scales_with_altitude:
        half = half0 * np.clip(rel[..., 2] / altitude, 0.0, 2.0)
    else:
        half = np.full(rel.shape[:-1], half0)
    half = np.where(alive, half, 0.0)[..., None, :]  # (..., 1, N): dead UAVs cover nothing
    cap = 2.0 * np.minimum(half, half0)
    dx = np.abs(offsets[:, 0, None] - rel[..., None, :, 0])  # (..., S, N)
    dy = np.abs(offsets[:, 1, None] - rel[..., None, :, 1])
    best = np.max(interval_overlap(half0, half, cap, dx) * interval_overlap(half0, half, cap, dy),
                  axis=-1) / (side * side)
    n_target = target.sum(axis=-1)
    covered = np.sum(np.where(target, best, 0.0), axis=-1)
    coverage = np.where(n_target > 0, covered / np.maximum(n_target, 1), 1.0)
    return coverage, best


def pair_distances(positions: np.ndarray, alive: np.ndarray) -> np.ndarray:
    """3-D distances between UAVs (..., N, N); inf where either is dead or on the diagonal."""
    diff = positions[..., :, None, :] - positions[..., None, :, :]
    dist = np.sqrt(np.einsum("...k,...k->...", diff, diff))
    both = alive[..., :, None] & alive[..., None, :]
    n = positions.shape[-2]
    return np.where(both & ~np.eye(n, dtype=bool), dist, np.inf)
