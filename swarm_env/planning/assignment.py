"""Whole-formation goal assignment: every UAV to a slot of the reconfigured formation.

The "move the whole formation" family the paper argues against (Section IV, Fig. 13): after
a strike, every alive UAV gets a slot of the new formation (the env's target shape) by
``scipy.optimize.linear_sum_assignment``, minimising the **longest** move (bottleneck) and,
among the assignments with that longest move, the **total squared** move. The squared
secondary is the CAPT rule (Turpin et al., 2014): with it, synchronised straight-line flights
cannot cross, because two crossing paths could swap goals and shorten the squared total
without lengthening the longest move.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from swarm_env.control.repair import bottleneck_assignment

BOTTLENECK_TOLERANCE = 1e-6  # m: moves this close to the longest count as equally long


def formation_assignment(positions: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """Slot index for every UAV, (n,) int: bottleneck distance first, then squared total.

    ``positions`` (n, d) and ``slots`` (n, d) in the same frame (m, d = 2 or 3), one slot
    per UAV. Raises ValueError for mismatched or non-finite input.
    """
    positions = np.asarray(positions, dtype=float)
    slots = np.asarray(slots, dtype=float)
    if positions.ndim != 2 or positions.shape != slots.shape:
        raise ValueError(f"positions {positions.shape} and slots {slots.shape} must both be "
                         "(n, d) with the same n and d")
    if not (np.isfinite(positions).all() and np.isfinite(slots).all()):
        raise ValueError("positions and slots must be finite")
    n = positions.shape[0]
    if n == 0:
        return np.zeros(0, dtype=int)
    diff = positions[:, None, :] - slots[None, :, :]
    squared = np.einsum("ijk,ijk->ij", diff, diff)
    distance = np.sqrt(squared)
    rows, cols = bottleneck_assignment(distance)
    longest = float(distance[rows, cols].max())
    allowed = distance <= longest + BOTTLENECK_TOLERANCE
    big = 1.0 + squared.sum()
    rows, cols = linear_sum_assignment(np.where(allowed, squared, big))
    goal = np.empty(n, dtype=int)
    goal[rows] = cols
    return goal


def assignment_cost(positions: np.ndarray, slots: np.ndarray,
                    goal: np.ndarray) -> tuple[float, float]:
    """(longest move, total squared move) (m, m^2) of the assignment UAV i -> slots[goal[i]]."""
    d2 = np.sum((np.asarray(positions, float) - np.asarray(slots, float)[goal]) ** 2, axis=-1)
    return float(np.sqrt(d2.max())) if d2.size else 0.0, float(d2.sum())
