"""Grid topology (eq. 7-8): links, Laplacian, connectivity, cut vertices."""

import numpy as np
import pytest

from swarm_env.sim import links, topology


def full_grid(rows=6, cols=6):
    n = rows * cols
    return links.uav_links(np.arange(n), np.ones(n, bool), rows, cols)


def test_6x6_grid_has_60_links_and_degrees_2_3_4():
    adj = full_grid()
    assert adj.sum() // 2 == 60
    assert (adj == adj.T).all() and not adj.diagonal().any()
    degree = adj.sum(axis=1).reshape(6, 6)
    assert degree[0, 0] == 2 and degree[0, 3] == 3 and degree[3, 3] == 4
    # UAV 26 (slot (col 1, row 4)) links to UAVs 20, 25, 27 and 32
    assert set(np.flatnonzero(adj[25]) + 1) == {20, 25, 27, 32}


def test_laplacian_rows_sum_to_zero_and_spectrum_is_psd():
    lap = topology.laplacian(full_grid())
    np.testing.assert_allclose(lap.sum(axis=1), 0.0)
    eig = np.linalg.eigvalsh(lap)
    assert eig[0] == pytest.approx(0.0, abs=1e-9)
    assert eig[1] > 1e-3  # connected: one zero eigenvalue (algebraic connectivity > 0)


def test_connectivity_after_removals():
    n = 36
    alive = np.ones(n, bool)
    assert topology.is_connected(full_grid(), alive)
    alive[25] = False  # one interior UAV lost: still connected
    adj = links.uav_links(np.arange(n), alive, 6, 6)
    assert topology.is_connected(adj, alive)
    column = np.ones(n, bool)
    column[np.arange(6) * 6 + 2] = False  # a whole column gone: split in two
    adj = links.uav_links(np.arange(n), column, 6, 6)
    assert not topology.is_connected(adj, column)
    corner = np.ones(n, bool)
    corner[[1, 6]] = False  # both neighbours of UAV 1 gone: UAV 1 isolated
    adj = links.uav_links(np.arange(n), corner, 6, 6)
    assert not topology.is_connected(adj, corner)


def test_batched_connectivity_and_laplacian():
    n = 36
    alive = np.ones((3, n), bool)
    alive[1, np.arange(6) * 6 + 2] = False
    slots = np.tile(np.arange(n), (3, 1))
    adj = links.uav_links(slots, alive, 6, 6)
    np.testing.assert_array_equal(topology.is_connected(adj, alive), [True, False, True])
    np.testing.assert_allclose(topology.laplacian(adj).sum(axis=-1), 0.0)


def test_cut_vertices_of_a_path_and_a_grid():
    alive = np.zeros(36, bool)
    alive[:6] = True  # the first row is a path of 6 UAVs
    adj = links.uav_links(np.arange(36), alive, 6, 6)
    np.testing.assert_array_equal(np.flatnonzero(topology.cut_vertices(adj, alive)),
                                  [1, 2, 3, 4])
    full = np.ones(36, bool)
    assert not topology.cut_vertices(full_grid(), full).any()


def test_comm_radius_limits_links():
    pos = np.zeros((36, 3))
    pos[:, 0] = 10.0 * (np.arange(36) % 6)
    pos[:, 1] = 10.0 * (np.arange(36) // 6)
    pos[0, :2] = (-5.0, -5.0)  # UAV 1 drifted 11.2 m from UAV 2 and UAV 7
    adj = links.uav_links(np.arange(36), np.ones(36, bool), 6, 6, pos, comm_radius=11.0)
    assert not adj[0].any()
    assert adj.sum() // 2 == 58
