"""List a policy's collision events on held-out strikes, with what each UAV was doing.

    python agents/collisions.py --model agents/models/mappo_repair_suite
    python agents/collisions.py --method ccc --scenarios cluster overload --episodes 5
    python agents/collisions.py --model runs/marl/runs/ippo_seed0 --json collisions.json

A collision event is the env's (``collision_events``, the evaluation tables' collisions):
the onset of a pair of alive UAVs closer than ``safe_distance`` (1 m). For each one this
prints the scenario, seed and time, the pair's distance, altitudes and speeds, and each
UAV's activity at that step (``swarm_env.evaluation.collisions.ACTIVITIES``: ``repairing``,
``surplus``, ``off-slot``, ``formation``), then the events per kind (``formation +
repairing``: a repair flight grazing a formation UAV, say) and the env's own count beside
the logged one. ``--model`` takes any saved policy (an SB3 zip, a BenchMARL checkpoint or
model folder, an RLlib checkpoint: pickles, trusted only); without it ``--method`` names a
baseline. The scenarios and held-out seeds are ``agents/evaluate.py``'s.
"""

from __future__ import annotations

import sys

from swarm_env.cli import (
    ArgumentParser,
    add_grid_flags,
    add_input,
    add_output,
    check_outputs,
    grid_overrides,
    positive_int,
    run_cli,
)
from swarm_env.cli import seed as seed_type
from swarm_env.evaluation.report import write_json
from swarm_env.policies.models import load_model, model_format
from swarm_env.policies.registry import POLICIES, make_policy
from swarm_env.policies.sb3 import ALGORITHMS as SB3_ALGORITHMS
from swarm_env.scenarios import COMM_SCENARIOS, EVAL_SEEDS, SCENARIOS, SUITE

SAVED = ("sb3", "benchmarl", "rllib")
"""Methods that need ``--model`` (their format is read from it)."""


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    p = ArgumentParser(description=__doc__.splitlines()[0])
    add_input(p, "--model", metavar="PATH",
              help="a saved model (SB3 .zip, BenchMARL checkpoint or folder, RLlib "
                   "checkpoint); pickles: trusted only")
    p.add_argument("--method", choices=[m for m in POLICIES if m not in SAVED],
                   default=None, help="a baseline, when no --model is given (default ccc)")
    p.add_argument("--algo", default="PPO", choices=SB3_ALGORITHMS,
                   help="SB3 algorithm of an SB3 --model (default PPO)")
    p.add_argument("--scenarios", nargs="+", choices=sorted([*SCENARIOS, *COMM_SCENARIOS]),
                   default=list(SUITE), help="scenarios (default: the suite's six)")
    p.add_argument("--episodes", type=positive_int, default=20,
                   help="held-out seeds per scenario (default 20)")
    p.add_argument("--seed", type=seed_type, default=EVAL_SEEDS[0], help="first seed (10000)")
    add_grid_flags(p)
    add_output(p, "--json", metavar="PATH", help="write the events as JSON")
    return p


def main(argv=None) -> dict:
    """Print the collision events (``--help``); returns them."""
    from swarm_env.evaluation.collisions import collision_events, format_events

    p = build_parser()
    args = p.parse_args(argv)
    if args.model is not None and args.method is not None:
        p.error("--model and --method: give one (the model is the method)")
    check_outputs(p, args)
    if args.model is not None:
        try:
            policy = load_model(args.model, args.algo, model_format(args.model))
        except ValueError as exc:
            p.error(f"--model {args.model}: {exc}")

        def make(config, seed):  # one load for every episode (it is reset per episode)
            return policy
    else:
        def make(config, seed):
            return make_policy(args.method or "ccc", config, seed)
    seeds = range(args.seed, args.seed + args.episodes)
    report = collision_events(make, args.scenarios, seeds, **grid_overrides(args))
    print(format_events(report), end="")
    if args.json:
        write_json(args.json, report)
    return report


if __name__ == "__main__":
    sys.exit(run_cli(main))
