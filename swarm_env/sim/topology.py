"""Grid slots, the 4-connected slot graph and graph functions (eq. 7-8).

Slots are numbered row by row from 0 (slot ``s`` is the paper's UAV ``s + 1`` position):
``x = spacing * (s % cols)``, ``y = spacing * (s // cols)``. Which UAVs are linked is the
rule of :mod:`swarm_env.sim.links` (the owners of neighbouring slots, within the
communication radius); here are the slot graph it starts from and the functions on any
link graph (Laplacian, reachability, connectivity, cut vertices). All functions take a
leading batch shape ``...``.
"""

from __future__ import annotations

import functools

import numpy as np

# Neighbour directions in observation order: +x, -x, +y, -y.
NEIGHBOUR_DIRECTIONS = ((1, 0), (-1, 0), (0, 1), (0, -1))


def slot_offsets(rows: int, cols: int, spacing: float) -> np.ndarray:
    """Horizontal slot positions E (m) relative to slot 0, shape (rows*cols, 2)."""
    s = np.arange(rows * cols)
    return np.stack([spacing * (s % cols), spacing * (s // cols)], axis=-1).astype(float)


@functools.cache
def grid_neighbours(rows: int, cols: int) -> np.ndarray:
    """Neighbour slot of every slot in directions +x, -x, +y, -y (-1 off the grid); (S, 4)."""
    s = np.arange(rows * cols)
    col, row = s % cols, s // cols
    out = np.full((rows * cols, 4), -1, dtype=np.int64)
    for k, (dc, dr) in enumerate(NEIGHBOUR_DIRECTIONS):
        c, r = col + dc, row + dr
        ok = (c >= 0) & (c < cols) & (r >= 0) & (r < rows)
        out[ok, k] = (r * cols + c)[ok]
    out.setflags(write=False)
    return out


@functools.cache
def slot_adjacency(rows: int, cols: int) -> np.ndarray:
    """4-connected adjacency of the full grid of slots, (S, S) bool (eq. 7)."""
    nbr = grid_neighbours(rows, cols)
    adj = np.zeros((rows * cols, rows * cols), dtype=bool)
    src = np.repeat(np.arange(rows * cols), 4)
    dst = nbr.reshape(-1)
    ok = dst >= 0
    adj[src[ok], dst[ok]] = True
    adj.setflags(write=False)
    return adj


def laplacian(adjacency: np.ndarray) -> np.ndarray:
    """Graph Laplacian L = D - O (eq. 8) of a (..., N, N) adjacency, as float."""
    a = np.asarray(adjacency, dtype=float)
    lap = -a
    idx = np.arange(a.shape[-1])
    lap[..., idx, idx] += a.sum(axis=-1)
    return lap


def reachable(adjacency: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Nodes reachable from the ``start`` node sets (..., N) bool over (..., N, N) links."""
    a = np.asarray(adjacency, dtype=np.float32)
    reach = np.asarray(start, dtype=bool).copy()
    for _ in range(a.shape[-1]):
        grown = reach | (np.einsum("...i,...ij->...j", reach.astype(np.float32), a) > 0)
        if np.array_equal(grown, reach):
            break
        reach = grown
    return reach


def is_connected(adjacency: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Whether the subgraph on ``nodes`` (..., N) bool is connected, (...,) bool.

    An empty or single-node set counts as connected. Links touching nodes outside the set
    are ignored.
    """
    nodes = np.asarray(nodes, dtype=bool)
    a = adjacency & nodes[..., :, None] & nodes[..., None, :]
    first = np.argmax(nodes, axis=-1)
    start = np.zeros_like(nodes)
    np.put_along_axis(start, first[..., None], True, axis=-1)
    start &= nodes
    reach = reachable(a, start)
    return np.all(reach | ~nodes, axis=-1)


def components(adjacency: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Number of connected components of the subgraph on ``nodes`` (..., N) bool, (...,)
    int (0 for an empty set); links touching nodes outside the set are ignored."""
    nodes = np.asarray(nodes, dtype=bool)
    n = nodes.shape[-1]
    a = adjacency & nodes[..., :, None] & nodes[..., None, :]
    label = np.where(nodes, np.arange(n), n)
    for _ in range(n):  # every node takes the smallest label it is linked to
        grown = np.minimum(label, np.where(a, label[..., None, :], n).min(axis=-1))
        if np.array_equal(grown, label):
            break
        label = grown
    return np.sum(nodes & (label == np.arange(n)), axis=-1)


def cut_vertices(adjacency: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Nodes whose removal disconnects the other ``nodes``, (..., N) bool.

    Tests every node by removing it; cost O(N^3) per graph, so callers cache the result
    and recompute only when the topology changes.
    """
    nodes = np.asarray(nodes, dtype=bool)
    n = nodes.shape[-1]
    without = nodes[..., None, :] & ~np.eye(n, dtype=bool)  # (..., N_removed, N)
    adj = np.broadcast_to(adjacency[..., None, :, :], (*adjacency.shape[:-2], n, n, n))
    return nodes & ~is_connected(adj, without)
