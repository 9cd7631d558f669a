"""Where does direct collocation of eq. 34 stop working? Solve time against swarm size.

For a g x g grid (10 m spacing, formation velocity (4, 4) m/s) with the UAV nearest the
centre struck, the whole-formation assignment gives the movers; the eq. 34 problem is then
solved in two forms (:func:`grid_problems`):

- ``movers``: the movers are the variables, the UAVs that stay are obstacles (what
  ``CollocationPolicy`` does);
- ``all UAVs``: every alive UAV is a variable (the UAVs that stay have start = goal), the
  literal eq. 34 with N trajectories;

each with the default neighbourhood pruning of the safety pairs (12 m) and with every pair
constrained (``all pairs``, N (N - 1) / 2 per node), by each solver (:func:`scaling_rows`).
A row reports variables, constraints, wall time, whether the solver converged and whether
the plan passes the dense eq. 34 check. Once a solver hits the time limit at one size,
bigger sizes are skipped for it.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator

import numpy as np

from swarm_env.planning import (
    CollocationSettings,
    ReconfigurationProblem,
    formation_assignment,
    plan_collocation,
)
from swarm_env.sim.coverage import heading_of, target_mask, trailing_order
from swarm_env.sim.topology import slot_offsets

VF = np.array([4.0, 4.0])
PAIRS = (("near", 12.0), ("all", 1e9))
"""Safety-pair pruning: neighbourhood radius (m) per label."""


def grid_problems(size: int) -> dict[str, ReconfigurationProblem]:
    """The 'movers' and 'all UAVs' eq. 34 problems of a size x size grid with one hole."""
    offsets = np.zeros((size * size, 3))
    offsets[:, :2] = slot_offsets(size, size, 10.0)
    centre = int(np.argmin(np.linalg.norm(offsets[:, :2] - offsets[:, :2].mean(0), axis=1)))
    alive = np.array([k for k in range(size * size) if k != centre])
    order = trailing_order(offsets[:, :2], heading_of(VF))
    rank = np.empty(size * size, int)
    rank[order] = np.arange(size * size)
    slots = np.flatnonzero(target_mask(np.array(alive.size), rank))
    goal = slots[formation_assignment(offsets[alive, :2], offsets[slots, :2])]
    moves = goal != alive
    movers = ReconfigurationProblem(offsets[alive[moves]], offsets[goal[moves]],
                                    offsets[alive[~moves]], VF)
    everyone = ReconfigurationProblem(offsets[alive], offsets[goal], np.zeros((0, 3)), VF)
    return {"movers": movers, "all UAVs": everyone}


def scaling_rows(sizes: list[int], solvers: list[str], time_limit: float) -> Iterator[dict]:
    """One row per grid size, problem form, pair pruning and solver (module doc), in
    increasing size; a form, pruning and solver that hit ``time_limit`` (s) is skipped
    at the bigger sizes."""
    timed_out = set()
    for size in sorted(sizes):
        for form, problem in grid_problems(size).items():
            for pairs, reach in PAIRS:
                for solver in solvers:
                    key = (form, pairs, solver)
                    if key in timed_out:
                        continue
                    settings = dataclasses.replace(CollocationSettings(), method=solver,
                                                   time_limit=time_limit,
                                                   neighbourhood=reach, max_variables=10**6)
                    started = time.perf_counter()
                    result = plan_collocation(problem, settings)
                    elapsed = time.perf_counter() - started
                    info = result.info
                    yield {"uavs": size * size - 1, "form": form, "pairs": pairs,
                           "solver": solver, "variables": info["variables"],
                           "constraints": info["equality_constraints"]
                           + info["inequality_constraints"], "wall_time": elapsed,
                           "converged": info["success"], "feasible": result.feasible,
                           "duration": result.duration, "message": info["message"]}
                    if elapsed >= time_limit:
                        timed_out.add(key)
