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
Hessians) and by ``SLSQP`` (dense) (:mod:`swarm_env.benchmarking.collocation`). A row
reports variables, constraints, wall time, whether the solver converged and whether the
plan passes the dense eq. 34 check. Once a solver hits the time limit at one size, bigger
sizes are skipped for it. BLAS runs single-threaded (as in ``baselines/compare.py``) unless
OPENBLAS_NUM_THREADS is set.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # see baselines/compare.py
os.environ.setdefault("OMP_NUM_THREADS", "1")

from swarm_env.benchmarking.collocation import scaling_rows  # noqa: E402
from swarm_env.cli import ArgumentParser, number_type, positive_float, run_cli  # noqa: E402


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    parser = ArgumentParser(description="collocation solve time against swarm size")
    # a 2 x 2 grid struck at its centre has no movers
    parser.add_argument("--sizes", type=number_type(int, 3), nargs="+", default=[3, 4, 5, 6],
                        help="grid sizes g >= 3 (N = g^2 UAVs; default 3 4 5 6)")
    parser.add_argument("--time-limit", type=positive_float, default=120.0,
                        help="solver wall-time limit per run in s (default 120)")
    parser.add_argument("--solvers", nargs="+", default=["trust-constr", "SLSQP"],
                        choices=["trust-constr", "SLSQP"])
    return parser


def main(argv=None) -> list[dict]:
    """Run the sweep and print one line per solve; returns the rows."""
    args = build_parser().parse_args(argv)
    header = (f"{'N':>3} {'form':<9}{'pairs':<10}{'solver':<13}{'vars':>6}{'cons':>7}"
              f"{'time (s)':>10}  {'converged':<10}{'feasible':<9}{'T (s)':>7}")
    print(header)
    print("-" * len(header))
    rows = []
    for row in scaling_rows(args.sizes, args.solvers, args.time_limit):
        rows.append(row)
        print(f"{row['uavs']:>3} {row['form']:<9}{row['pairs']:<10}{row['solver']:<13}"
              f"{row['variables']:>6}{row['constraints']:>7}{row['wall_time']:>10.2f}  "
              f"{str(row['converged']):<10}{str(row['feasible']):<9}"
              f"{row['duration']:>7.2f}", flush=True)
    return rows


if __name__ == "__main__":
    sys.exit(run_cli(main))
