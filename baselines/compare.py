"""The paper's Fig. 13 comparison on swarm-env: CCC against whole-formation re-planning.

    python baselines/compare.py                                  # Fig. 13 scenarios, 1 seed
    python baselines/compare.py --episodes 10 --json out/fig13.json --plot out/fig13.png
    python baselines/compare.py --scenarios single several --methods ccc pso rrt
    python baselines/compare.py --model runs/ppo.zip --algo PPO  # adds a trained SB3 model
    python baselines/compare.py --quick                          # seconds, for tests
    python baselines/compare.py --rows 8 --cols 8 --methods ccc whole-formation --quick

Runs every method (``--methods``, default all: ccc, whole-formation, pso, rrt, collocation,
no-repair) on every scenario (``--scenarios``, default the paper's single / several /
overload) for ``--episodes`` seeds starting at ``--seed`` (held-out seeds by default), and
prints reconfiguration time, hole-seconds, path length, energy, minimum distance and
planning wall time per method and scenario as mean [95% interval], and how many strikes
each method restored. ``--quick`` runs 25 s episodes and a 20 x 20 PSO (not the paper's
numbers). SB3 model files are pickles: load only models you trust.

JSON report keys: ``settings`` (methods, scenarios, seeds, quick, model, PSO and RRT
settings), ``episodes`` (one row per method, scenario and seed with every metric and the
plans made), ``summary`` (method -> scenario -> metric -> mean / low / high / n).
"""

from __future__ import annotations

import os
import sys

# Planning wall times are part of the report. The planners' matrices are small, and
# multi-threaded OpenBLAS on a busy machine made one SLSQP solve 60x slower (26 s instead
# of 0.46 s on 2 shared cores), so BLAS runs single-threaded unless the caller says otherwise.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from swarm_env.cli import (  # noqa: E402
    ArgumentParser,
    add_comparison_flags,
    add_grid_flags,
    check_comparison_flags,
    grid_overrides,
    positive_int,
    run_cli,
)
from swarm_env.cli import seed as seed_type  # noqa: E402
from swarm_env.evaluation.comparison import (  # noqa: E402
    FIG13_SCENARIOS,
    METHODS,
    run_and_report,
)
from swarm_env.scenarios import EVAL_SEEDS, SCENARIOS  # noqa: E402


def run(methods=METHODS, scenarios=FIG13_SCENARIOS, episodes: int = 1,
        seed: int = EVAL_SEEDS[0], quick: bool = False, model: str | None = None,
        algo: str = "PPO", json_path: str | None = None, plot_path: str | None = None,
        progress: bool = True, quiet: bool = False, video: str | None = None,
        env: dict | None = None) -> dict:
    """Run the comparison, print the table, write JSON / plot / videos; return the report
    (``env``: env arguments of every scenario, such as the grid)."""
    return run_and_report(methods, list(scenarios), episodes, seed, quick=quick, model=model,
                          algo=algo, title="reconfiguration comparison", json_path=json_path,
                          plot_path=plot_path, video_path=video, progress=progress,
                          quiet=quiet, env=env)


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    parser = ArgumentParser(description="Fig. 13: CCC against whole-formation "
                                                 "reconfiguration planners on swarm-env")
    parser.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS,
                        metavar="METHOD", help=f"methods to run (default all: "
                                               f"{' '.join(METHODS)})")
    parser.add_argument("--scenarios", nargs="+", default=list(FIG13_SCENARIOS),
                        choices=sorted(SCENARIOS), metavar="SCENARIO",
                        help=f"scenarios (default {' '.join(FIG13_SCENARIOS)}; choose from "
                             f"{' '.join(sorted(SCENARIOS))})")
    parser.add_argument("--episodes", type=positive_int, default=1,
                        help="seeds per scenario: --seed, --seed + 1, ... (default 1)")
    parser.add_argument("--seed", type=seed_type, default=EVAL_SEEDS[0],
                        help=f"first seed (default {EVAL_SEEDS[0]}, the first held-out seed)")
    parser.add_argument("--quick", action="store_true",
                        help="25 s episodes and a 20 x 20 PSO: a smoke test, not the paper")
    add_grid_flags(parser)
    add_comparison_flags(parser, plot_help="write a Fig. 13 style PNG")
    return parser


def main(argv=None) -> dict:
    """Run the comparison (``--help``); returns the report."""
    parser = build_parser()
    args = parser.parse_args(argv)
    check_comparison_flags(parser, args)
    return run(args.methods, args.scenarios, args.episodes, args.seed, args.quick,
               args.model, args.algo, args.json, args.plot, progress=not args.no_progress,
               video=args.video, env=grid_overrides(args))


if __name__ == "__main__":
    sys.exit(run_cli(main))
