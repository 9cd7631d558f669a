"""Evaluate a saved learned policy against CCC, no-repair and random on held-out strikes.

    python agents/evaluate.py --model agents/models/ppo_repair.zip
    python agents/evaluate.py --model agents/models/<benchmarl model folder>
    python agents/evaluate.py --model runs/marl/runs/ippo_seed0         # newest checkpoint
    python agents/evaluate.py --model runs/rllib/checkpoints/iteration_000020
    python agents/evaluate.py --model runs/ppo/best_model.zip --scenarios single several \\
        --episodes 20 --json eval.json --plot eval.png
    python agents/evaluate.py --episodes 5          # the baselines alone
    python agents/evaluate.py --rows 8 --cols 8 --methods ccc scripted --episodes 5
    python agents/evaluate.py --methods ccc distributed-ccc local-scripted no-repair \
        --scenarios lossy delayed jammed partitioned --episodes 20 --json comm.json

``--model`` takes any saved policy and tells its format from the files
(``swarm_env.policies.models``): an SB3 ``.zip`` (``agents/train_ppo.py``; row ``sb3``), a
BenchMARL checkpoint ``checkpoint_<frames>.pt`` with ``config.pkl`` two folders up, or a
folder holding one: a model exported into ``agents/models/``
(``swarm_env.training.benchmarl.export``), an experiment folder or a run folder of
``agents/marl_benchmark.py``, whose newest checkpoint that loads is used (row
``benchmarl``), or an RLlib checkpoint folder (``agents/train_rllib.py``; row ``rllib``).
A path that is none of these is an error naming what each format looks like.

Every policy meets the same seeded strikes (``swarm_env.scenarios``, held-out seeds from
10000 by default). Prints, per scenario and policy, the mean and 95% interval of coverage,
hole-seconds (from the first strike on), reconfiguration time, minimum distance,
collisions and energy, and how many strikes each policy restored. ``--json`` writes the
report (keys as ``baselines/compare.py``'s), ``--plot`` a comparison figure, ``--video`` one
episode per method. ``--rows``/``--cols`` play every scenario on another formation grid
(victims drawn on that grid).

A model trained through the shift layer (``agents/train_ppo.py --action-layer shift``, e.g.
``agents/models/shift_repair.zip``) acts through it: ``SB3Policy`` reads the layer from the
JSON beside the model. ``--methods shift-scripted`` is the shift layer's rule policy,
``guidance`` its guidance without shifts.

The communication scenarios (``lossy``, ``delayed``, ``jammed``, ``partitioned``,
``local-<suite scenario>``: ``swarm_env.scenarios.COMM_SCENARIOS``) print hole-seconds,
restored fraction, collisions and connected fraction; ``distributed-ccc`` and
``local-scripted`` need local information, which those scenarios give.

All three formats hold pickles (SB3 zips, BenchMARL's config.pkl and checkpoints, RLlib's
checkpoints): loading one can run arbitrary code. Load only models you trust.
"""

from __future__ import annotations

import sys

from swarm_env.cli import (
    ArgumentParser,
    add_comparison_flags,
    add_grid_flags,
    check_comparison_flags,
    grid_overrides,
    positive_int,
    run_cli,
)
from swarm_env.cli import seed as seed_type
from swarm_env.evaluation.comparison import COMM_COLUMNS, EVALUATION_COLUMNS, run_and_report
from swarm_env.policies.models import model_format
from swarm_env.scenarios import COMM_SCENARIOS, EVAL_SEEDS, SCENARIOS

BASELINES = ("ccc", "distributed-ccc", "local-scripted", "no-repair", "random", "scripted",
             "shift-scripted", "guidance")
DEFAULT_BASELINES = ("ccc", "no-repair", "random")


def run(model: str | None = None, algo: str = "PPO", methods=DEFAULT_BASELINES,
        scenarios=("single", "several"), episodes: int = 20, seed: int = EVAL_SEEDS[0],
        quick: bool = False, json_path: str | None = None, plot_path: str | None = None,
        progress: bool = True, quiet: bool = False, video: str | None = None,
        env: dict | None = None) -> dict:
    """Evaluate ``model`` (if given: any format of ``swarm_env.policies.models``, its row
    named after the format) and ``methods``; print the table; return the report (``env``:
    env arguments of every scenario, such as the grid)."""
    comm = any(name in COMM_SCENARIOS for name in scenarios)
    return run_and_report(([model_format(model)] if model else []) + list(methods),
                          list(scenarios), episodes, seed, quick=quick, model=model, algo=algo,
                          columns=COMM_COLUMNS if comm else EVALUATION_COLUMNS,
                          title="evaluation", json_path=json_path, plot_path=plot_path,
                          video_path=video, progress=progress, quiet=quiet, env=env)


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    p = ArgumentParser(description=__doc__.splitlines()[0],
                       epilog="Models are pickles (SB3 zips, BenchMARL and RLlib checkpoints): "
                              "loading one can run arbitrary code; load only trusted models.")
    p.add_argument("--methods", nargs="+", choices=BASELINES, default=list(DEFAULT_BASELINES),
                   help="baselines next to the model (default: ccc no-repair random)")
    p.add_argument("--scenarios", nargs="+", choices=sorted([*SCENARIOS, *COMM_SCENARIOS]),
                   default=["single", "several"],
                   help="strike or communication scenarios (single several)")
    p.add_argument("--episodes", type=positive_int, default=20,
                   help="held-out seeds per scenario (default 20)")
    p.add_argument("--seed", type=seed_type, default=EVAL_SEEDS[0], help="first seed (10000)")
    p.add_argument("--quick", action="store_true", help="25 s episodes, for smoke tests")
    add_grid_flags(p)
    add_comparison_flags(p, plot_help="write a comparison PNG")
    return p


def main(argv=None) -> dict:
    """Evaluate (``--help``); returns the report."""
    p = build_parser()
    args = p.parse_args(argv)
    check_comparison_flags(p, args)
    return run(args.model, args.algo, args.methods, args.scenarios, args.episodes, args.seed,
               args.quick, args.json, args.plot, progress=not args.no_progress,
               video=args.video, env=grid_overrides(args))


if __name__ == "__main__":
    sys.exit(run_cli(main))
