"""Where does direct collocation of eq. 34 stop working? Solve time against swarm size.

    python bench/collocation_scaling.py                  # 3x3 .. 6x6 grids, both solvers
    python bench/collocation_scaling.py --sizes 6 --time-limit 300

For a g x g grid (10 m spacing, formation velocity (4, 4) m/s) with the UAV nearest the
centre struck, the whole-formation assignment gives the movers; the eq. 34 problem is then
solved in two forms:

- ``movers``: the movers are the variables, the UAVs that stay are obstacles (what
  ``CollocationPolicy`` does);
- ``all UAVs``: every alive UAV is a variable (the UAVs that stay have start = goal), the
  literal eq. 34 with N trajectories;

each with the default neighbourhood pruning of the safety pairs (12 m) and with every pair
constrained (``all pairs``, N (N - 1) / 2 per node), by ``trust-constr`` (sparse, exact
Hessians) and by ``SLSQP`` (dense). A row reports variables, constraints, wall time,
whether the solver converged and whether the plan passes the dense eq. 34 check. Once a
solver hits the time limit at one size, bigger sizes are skipped for it. BLAS runs
single-threaded (as in ``baselines/compare.py``) unless OPENBLAS_NUM_THREADS is set.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # see baselines/compare.py
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from swarm_env.cli import run_cli  # noqa: E402
from swarm_env.planning import (  # noqa: E402
    CollocationSettings,
    ReconfigurationProblem,
    formation_assignment,
    plan_collocation,
)
from swarm_env.sim.coverage import heading_of, target_mask, trailing_order  # noqa: E402
from swarm_env.sim.topology import slot_offsets  # noqa: E402

VF = np.array([4.0, 4.0])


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


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description="collocation solve time against swarm size")
    parser.add_argument("--sizes", type=int, nargs="+", default=[3, 4, 5, 6],
                        help="grid sizes g (N = g^2 UAVs; default 3 4 5 6)")
    parser.add_argument("--time-limit", type=float, default=120.0,
                        help="solver wall-time limit per run in s (default 120)")
    parser.add_argument("--solvers", nargs="+", default=["trust-constr", "SLSQP"],
                        choices=["trust-constr", "SLSQP"])
    args = parser.parse_args(argv)
    if any(g < 3 for g in args.sizes):  # a 2 x 2 grid struck at its centre has no movers
        parser.error("--sizes must be >= 3")
    if not args.time_limit > 0:
        parser.error("--time-limit must be > 0")
    rows, timed_out = [], set()
    header = (f"{'N':>3} {'form':<9}{'pairs':<10}{'solver':<13}{'vars':>6}{'cons':>7}"
              f"{'time (s)':>10}  {'converged':<10}{'feasible':<9}{'T (s)':>7}")
    print(header)
    print("-" * len(header))
    for size in sorted(args.sizes):
        for form, problem in grid_problems(size).items():
            for pairs, reach in (("near", 12.0), ("all", 1e9)):
                for solver in args.solvers:
                    key = (form, pairs, solver)
                    if key in timed_out:
                        continue
                    settings = dataclasses.replace(CollocationSettings(), method=solver,
                                                   time_limit=args.time_limit,
                                                   neighbourhood=reach, max_variables=10**6)
                    started = time.perf_counter()
                    result = plan_collocation(problem, settings)
                    elapsed = time.perf_counter() - started
                    info = result.info
                    row = {"uavs": size * size - 1, "form": form, "pairs": pairs,
                           "solver": solver, "variables": info["variables"],
                           "constraints": info["equality_constraints"]
                           + info["inequality_constraints"], "wall_time": elapsed,
                           "converged": info["success"], "feasible": result.feasible,
                           "duration": result.duration, "message": info["message"]}
                    rows.append(row)
                    print(f"{row['uavs']:>3} {form:<9}{pairs:<10}{solver:<13}"
                          f"{row['variables']:>6}{row['constraints']:>7}{elapsed:>10.2f}  "
                          f"{str(row['converged']):<10}{str(row['feasible']):<9}"
                          f"{row['duration']:>7.2f}", flush=True)
                    if elapsed >= args.time_limit:
                        timed_out.add(key)
    return rows


if __name__ == "__main__":
    sys.exit(run_cli(main))
