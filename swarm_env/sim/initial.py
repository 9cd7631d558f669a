"""Initial conditions: ``formed``, the paper's eq. 31 scatter (``paper``) and seeded ``scatter``.

Eq. 31 as printed is a 6 x 6 matrix of (x, y, z) triples that the text extraction made
from two 18-entry lists set side by side. We read the left three columns row by row as
UAVs 1-18 and the right three columns row by row as UAVs 19-36 (docs/design.md, section 4):
UAV 1 starts at (6, 1, 34), UAV 26 at (7, 42, 7). Note that in the printed data UAVs 28 and
30 start 1.0 m apart and UAVs 31-36 start clustered near (40-55, 40-53), far from their
slots on the y = 50 row.
"""

from __future__ import annotations

import numpy as np

from swarm_env.config import EnvConfig

_EQ31_PRINTED = [
    [(6, 1, 34), (20, 0, 24), (10, 3, 28), (2, 30, 10), (10, 38, 1), (24, 30, 12)],
    [(30, 0, 43), (40, 7, 36), (50, 0, 25), (30, 34, 26), (40, 30, 15), (58, 31, 40)],
    [(0, 10, 23), (26, 10, 27), (20, 15, 21), (0, 43, 47), (7, 42, 7), (20, 44, 44)],
    [(30, 10, 42), (38, 10, 19), (50, 10, 41), (40, 40, 5), (41, 41, 29), (40, 40, 6)],
    [(0, 20, 35), (8, 20, 4), (22, 22, 48), (52, 40, 18), (50, 40, 8), (51, 40, 0)],
    [(30, 23, 22), (49, 20, 9), (45, 23, 33), (50, 50, 31), (50, 50, 39), (55, 53, 32)],
]


def paper_initial_positions() -> np.ndarray:
    """Eq. 31 initial positions of UAVs 1..36 (m), shape (36, 3), in our reading."""
    printed = np.asarray(_EQ31_PRINTED, dtype=float)  # (6 rows, 6 columns, 3)
    left = printed[:, :3].reshape(18, 3)
    right = printed[:, 3:].reshape(18, 3)
    return np.concatenate([left, right], axis=0)


def initial_states(config: EnvConfig, offsets: np.ndarray,
                   rng: np.random.Generator) -> np.ndarray:
    """12-states of all UAVs at reset, shape (N, 12), for ``config.initial``.

    ``formed``: on their slots at the nominal altitude, moving at the formation velocity,
    level. ``paper``: eq. 31 positions at rest. ``scatter``: each UAV uniformly within
    ``scatter_xy`` of its slot horizontally and in ``scatter_z`` vertically, at rest.
    """
    n = config.num_uavs
    state = np.zeros((n, 12))
    if config.initial == "formed":
        state[:, :2] = offsets
        state[:, 2] = config.altitude
        state[:, 3:5] = config.formation_velocity
    elif config.initial == "paper":
        state[:, :3] = paper_initial_positions()
    else:
        state[:, :2] = offsets + rng.uniform(-config.scatter_xy, config.scatter_xy, (n, 2))
        state[:, 2] = rng.uniform(config.scatter_z[0], config.scatter_z[1], n)
    return state
