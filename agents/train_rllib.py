"""Train one PPO policy shared by all UAVs with Ray RLlib, or evaluate a checkpoint.

    python agents/train_rllib.py --iterations 20 --output runs/rllib      # embedded local Ray
    python agents/train_rllib.py --address auto --num-env-runners 8 ...   # join a Ray cluster
    python agents/train_rllib.py --evaluate runs/rllib/checkpoints/iteration_000020 \\
        --episodes 20                                                     # held-out seeds

Training writes ``OUTPUT/config.json``, ``OUTPUT/progress.jsonl`` (RLlib's metrics and the
env's ``swarm/*`` episode metrics per iteration), TensorBoard files in
``OUTPUT/tensorboard`` and checkpoints in ``OUTPUT/checkpoints``. Evaluation loads only the
policy (no Ray started) and prints the env's episode metrics, mean and 95% interval, on
seeds ``S .. S+K-1``; the env arguments default to those the checkpoint was trained with.
The logic lives in :mod:`swarm_env.rllib`; this file only parses arguments.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
from pathlib import Path

from swarm_env.cli import (
    ArgumentParser,
    add_input,
    add_output,
    check_outputs,
    non_negative_float,
    non_negative_int,
    number_type,
    positive_float,
    positive_int,
    run_cli,
)
from swarm_env.cli import seed as seed_type
from swarm_env.config import TARGETING_MODES
from swarm_env.scenarios import EVAL_SEEDS

TRAINING_ENV_DEFAULTS = {
    "max_cycles": 300,
    "strikes": {"rate": 0.05, "uavs_per_strike": 1, "start_time": 5.0},
}
"""Env arguments for training when no flag overrides them: 30 s episodes, ~1.25 strikes."""

DEFAULT_EVAL_SEED = EVAL_SEEDS[0]
"""First evaluation seed, the project's held-out seeds (training seeds its env runners
from --seed, default 0, upwards)."""

TRAINING_GROUP = "training"
EVALUATION_ONLY = ("episodes", "json")

STRIKE_FLAGS = {"strike_rate": "rate", "uavs_per_strike": "uavs_per_strike",
                "strike_start": "start_time", "strike_targeting": "targeting"}
ENV_FLAGS = {"rows": "rows", "cols": "cols", "max_cycles": "max_cycles",
             "action_mode": "action_mode"}


def json_object(text):
    """argparse type: a JSON object (dict) of env keyword arguments."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not valid JSON: {exc}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r}")
    return value


def build_parser() -> ArgumentParser:
    """The command-line interface (see the module docstring)."""
    p = ArgumentParser(description=__doc__.split("\n\n")[0],
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    add_input(p, "--evaluate", metavar="CHECKPOINT", type=Path,
              help="evaluate this checkpoint instead of training")
    p.add_argument("--episodes", type=positive_int, default=10,
                   help="evaluation episodes (seeds SEED .. SEED+EPISODES-1)")
    add_output(p, "--json", type=Path, metavar="FILE",
               help="evaluation: also write per-episode metrics and the summary here")
    p.add_argument("--seed", type=seed_type,
                   help=f"training seed (default 0) or first evaluation seed "
                        f"(default {DEFAULT_EVAL_SEED})")

    t = p.add_argument_group(TRAINING_GROUP)
    t.add_argument("--iterations", type=positive_int,
                   help="training iterations (default 20 when --timesteps is not given)")
    t.add_argument("--timesteps", type=positive_int,
                   help="stop once this many env steps were sampled")
    add_output(t, "--output", type=Path, default=Path("runs/rllib"), directory=True,
               help="output folder")
    t.add_argument("--checkpoint-every", type=positive_int, default=10, metavar="N",
                   help="checkpoint every N iterations (and at the end)")
    t.add_argument("--address", help="join this Ray cluster (e.g. 'auto' or HOST:6379) "
                                     "instead of starting an embedded local Ray")
    t.add_argument("--num-cpus", type=positive_int,
                   help="logical CPUs of the embedded local Ray (default: this machine's "
                        "cores, or what the env runners and learners need if that is more)")
    t.add_argument("--num-env-runners", type=non_negative_int, default=1,
                   help="rollout actor processes (0: sample in this process, which measured "
                        "3-5x slower on 2 cores)")
    t.add_argument("--num-envs-per-env-runner", type=positive_int, default=1,
                   help="envs stepped by each env runner")
    t.add_argument("--num-learners", type=non_negative_int, default=0,
                   help="learner actors (0: update in this process)")
    t.add_argument("--train-batch-size", type=positive_int, default=2000,
                   help="env steps per training iteration (one sample per live UAV each)")
    t.add_argument("--minibatch-size", type=positive_int, default=1024,
                   help="per-UAV samples per SGD minibatch (<= --train-batch-size)")
    t.add_argument("--num-epochs", type=positive_int, default=5, help="SGD passes per batch")
    t.add_argument("--lr", type=positive_float, default=3e-4, help="learning rate")
    t.add_argument("--gamma", type=number_type(float, 0.0, strict=True, high=1.0),
                   default=0.99, help="discount factor, in (0, 1]")
    t.add_argument("--hidden", type=positive_int, nargs="+", default=[256, 256],
                   help="hidden layer sizes of the policy and value networks")

    e = p.add_argument_group("environment (training defaults: "
                             f"{json.dumps(TRAINING_ENV_DEFAULTS)}; evaluation defaults: "
                             "the checkpoint's)")
    e.add_argument("--rows", type=positive_int, help="grid rows (env default 6)")
    e.add_argument("--cols", type=positive_int, help="grid columns (env default 6)")
    e.add_argument("--max-cycles", type=positive_int, help="episode length in control steps")
    e.add_argument("--action-mode", choices=("acceleration", "thrust_torque"))
    e.add_argument("--strike-rate", type=non_negative_float, help="strikes per second")
    e.add_argument("--uavs-per-strike", type=positive_int)
    e.add_argument("--strike-start", type=non_negative_float, help="first strike time (s)")
    e.add_argument("--strike-targeting", choices=TARGETING_MODES)
    e.add_argument("--env-kwargs", type=json_object, metavar="JSON",
                   help="more parallel_env keyword arguments, e.g. "
                        "'{\"reward_weights\": {\"holes\": 2.0}}'")
    return p


def env_kwargs_from_args(args: argparse.Namespace, base: dict) -> dict:
    """``base`` env kwargs updated by --env-kwargs, then by the env flags that were given."""
    kwargs = copy.deepcopy(base)
    kwargs.update(args.env_kwargs or {})
    for flag, key in ENV_FLAGS.items():
        if getattr(args, flag) is not None:
            kwargs[key] = getattr(args, flag)
    given = {key: getattr(args, flag) for flag, key in STRIKE_FLAGS.items()
             if getattr(args, flag) is not None}
    if given:
        strikes = kwargs.get("strikes") or {}
        if not isinstance(strikes, dict):  # a schedule list: keep it next to the process
            strikes = {"schedule": strikes}
        kwargs["strikes"] = {**strikes, **given}
    return kwargs


def _finite_or_null(value):
    """``value`` with NaN/inf floats as None and numpy scalars as Python numbers (strict JSON)."""
    if isinstance(value, dict):
        return {k: _finite_or_null(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_null(v) for v in value]
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def evaluate(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """--evaluate: the checkpoint's episode metrics on held-out seeds."""
    check_outputs(parser, args, ["json"])
    from swarm_env import rllib

    try:
        policy = rllib.load_policy(args.evaluate)
    except (FileNotFoundError, ValueError) as exc:
        parser.error(str(exc))
    env_kwargs = env_kwargs_from_args(args, policy.env_kwargs or {})
    seed = DEFAULT_EVAL_SEED if args.seed is None else args.seed
    seeds = list(range(seed, seed + args.episodes))
    try:
        episodes = rllib.evaluate_policy(policy, env_kwargs, seeds)
    except (TypeError, ValueError) as exc:
        parser.error(f"cannot evaluate with env arguments {json.dumps(env_kwargs)}: {exc}")
    summary = rllib.summarize_episodes(episodes, rllib.EPISODE_METRICS)
    print(f"RLlib policy {args.evaluate}\nenv {json.dumps(env_kwargs)}\n"
          f"{len(seeds)} episodes, seeds {seeds[0]}..{seeds[-1]}\n")
    print(rllib.format_summary(summary))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        report = {"checkpoint": str(args.evaluate), "env_kwargs": env_kwargs, "seeds": seeds,
                  "summary": summary, "episodes": episodes}
        args.json.write_text(json.dumps(_finite_or_null(report), indent=2) + "\n")
    return 0


def train(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Default mode: PPO training with checkpoints and metrics under --output."""
    import swarm_env
    from swarm_env import rllib

    env_kwargs = env_kwargs_from_args(args, TRAINING_ENV_DEFAULTS)
    iterations = args.iterations if args.iterations or args.timesteps else 20
    seed = 0 if args.seed is None else args.seed
    try:
        swarm_env.parallel_env(**env_kwargs)
    except (TypeError, ValueError) as exc:
        parser.error(f"bad env arguments {json.dumps(env_kwargs)}: {exc}")
    try:
        config = rllib.build_ppo_config(
            env_kwargs, seed=seed, num_env_runners=args.num_env_runners,
            num_envs_per_env_runner=args.num_envs_per_env_runner,
            num_learners=args.num_learners, train_batch_size=args.train_batch_size,
            minibatch_size=args.minibatch_size, num_epochs=args.num_epochs, lr=args.lr,
            gamma=args.gamma, hidden=args.hidden)
    except ValueError as exc:
        parser.error(str(exc))
    check_outputs(parser, args, ["output"])
    args.output.mkdir(parents=True, exist_ok=True)
    saved = {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()}
    saved.update(env_kwargs_resolved=env_kwargs, seed=seed, iterations=iterations)
    (args.output / "config.json").write_text(json.dumps(saved, indent=2) + "\n")
    print("note: Ray prints lines of its own while it starts (an error-level "
          "'core_worker.cc ... constructor arguments' line, RLlib deprecation warnings): "
          "harmless, see docs/troubleshooting.md", file=sys.stderr, flush=True)
    run = rllib.train(config, args.output, iterations=iterations, timesteps=args.timesteps,
                      checkpoint_every=args.checkpoint_every, address=args.address,
                      num_cpus=args.num_cpus)
    print(f"final checkpoint: {run.checkpoint}\nevaluate it with:\n  python {sys.argv[0]} "
          f"--evaluate {run.checkpoint} --episodes 10 --seed {DEFAULT_EVAL_SEED}")
    return 0


def check_mode_flags(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    """argparse error for training flags given with --evaluate, or evaluation flags without."""
    def given(dest):
        return getattr(args, dest) != parser.get_default(dest)

    def flag(dest):
        return "--" + dest.replace("_", "-")

    if args.evaluate is not None:
        (group,) = [g for g in parser._action_groups if g.title == TRAINING_GROUP]
        stray = [flag(a.dest) for a in group._group_actions if given(a.dest)]
        if stray:
            parser.error(f"{', '.join(stray)}: training option(s), not used with --evaluate")
    else:
        stray = [flag(dest) for dest in EVALUATION_ONLY if given(dest)]
        if stray:
            parser.error(f"{', '.join(stray)}: only used with --evaluate CHECKPOINT")


def main(argv=None) -> int:
    """Parse arguments and train or evaluate; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    check_mode_flags(args, parser)
    if args.evaluate is not None:
        return evaluate(args, parser)
    return train(args, parser)


if __name__ == "__main__":
    sys.exit(run_cli(main))
