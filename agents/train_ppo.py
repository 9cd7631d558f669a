"""Train a parameter-shared PPO repair policy on SwarmVecEnv (one policy, every UAV).

    python agents/train_ppo.py --output runs/ppo                      # the default recipe
    python agents/train_ppo.py --timesteps 20000 --num-swarms 2 --output /tmp/smoke
    python agents/train_ppo.py --rows 8 --cols 8 --action-layer shift --output runs/ppo8
    python agents/train_ppo.py --resume runs/ppo/model.zip --timesteps 8000000 --output runs/ppo2
    tensorboard --logdir runs/ppo/tb

Writes ``model.zip`` with ``model.json`` (the exact config), ``best_model.zip`` (best
validation hole-seconds), ``checkpoints/``, ``eval_history.json``, ``training_curve.json`` and
TensorBoard logs (SB3's plus ``env/*`` and ``eval/*``) to ``--output``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from swarm_env.cli import (
    ArgumentParser,
    add_input,
    add_output,
    check_outputs,
    non_negative_int,
    number_type,
    positive_float,
    positive_int,
    run_cli,
)
from swarm_env.cli import seed as seed_type
from swarm_env.config import RANGES
from swarm_env.envs.layers.registry import layer_names
from swarm_env.scenarios import SCENARIOS
from swarm_env.sim.reward import REWARD_TERMS
from swarm_env.training.distribution import CURRICULA, DEFAULT_CURRICULUM, PhaseConfig
from swarm_env.training.sb3.config import TrainConfig


def _name_value(names: tuple[str, ...]):
    """An argparse type for ``NAME=VALUE`` with NAME in ``names`` and a number VALUE."""
    def parse(text: str) -> tuple[str, float]:
        name, sep, value = text.partition("=")
        if not sep or name not in names:
            raise argparse.ArgumentTypeError(
                f"expected NAME=VALUE with NAME in {', '.join(names)}, got {text!r}")
        try:
            return name, float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{value!r} is not a number") from None
    return parse


STRIKE_RATE = RANGES["StrikeConfig.rate"]


def layer_setting(text: str) -> tuple[str, object]:
    """An argparse type for ``NAME=VALUE``: a field of the action layer's settings (checked
    once the layer is known) and a JSON value (a number, true, null, ...) or a word."""
    name, sep, value = text.partition("=")
    if not sep or not name.isidentifier():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name, json.loads(value)
    except ValueError:
        return name, value


def build_config(args: argparse.Namespace) -> TrainConfig:
    """A TrainConfig from the parsed command line."""
    d = TrainConfig()
    if args.no_curriculum:
        curriculum = (PhaseConfig(1.0, uavs_per_strike=args.uavs_per_strike,
                                  strike_rate=args.strike_rate),)
    elif args.curriculum == "suite":
        curriculum = tuple(dataclasses.replace(p, strike_rate=args.strike_rate)
                           for p in CURRICULA["suite"])
    else:
        curriculum = (dataclasses.replace(DEFAULT_CURRICULUM[0], strike_rate=args.strike_rate),
                      dataclasses.replace(DEFAULT_CURRICULUM[1], strike_rate=args.strike_rate,
                                          uavs_per_strike=args.uavs_per_strike))
    settings = dict(args.layer_setting or [])
    if args.residual_scale is not None:
        settings["residual_scale"] = args.residual_scale
    config = TrainConfig(
        total_timesteps=args.timesteps, num_swarms=args.num_swarms, seed=args.seed,
        action_layer=args.action_layer, layer_settings=settings, rows=args.rows,
        cols=args.cols, max_cycles=args.max_cycles, curriculum=curriculum,
        reward_weights={**d.reward_weights, **dict(args.reward_weight or [])}, n_steps=args.n_steps,
        learning_rate=args.learning_rate, eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes, checkpoint_freq=args.checkpoint_freq,
        eval_scenarios=tuple(args.eval_scenarios),
        n_epochs=d.n_epochs).validate()
    batch_size = args.batch_size or max(config.rollout_size // 8, 1)  # an eighth of a rollout
    return dataclasses.replace(config, batch_size=batch_size).validate()


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    d = TrainConfig()
    p = ArgumentParser(description=__doc__.splitlines()[0])
    add_output(p, "--output", required=True, directory=True,
               help="folder for the model, logs and config")
    p.add_argument("--timesteps", type=positive_int, default=d.total_timesteps,
                   help=f"total agent-steps (default {d.total_timesteps:,})")
    p.add_argument("--num-swarms", type=positive_int, default=d.num_swarms,
                   help=f"swarms in the vector env, rows x cols slots each "
                        f"(default {d.num_swarms})")
    p.add_argument("--rows", type=positive_int, default=d.rows,
                   help=f"formation grid rows (default {d.rows})")
    p.add_argument("--cols", type=positive_int, default=d.cols,
                   help=f"formation grid columns (default {d.cols})")
    p.add_argument("--action-layer", choices=layer_names(), default=d.action_layer,
                   help="residual: consensus + learned residual, surplus UAVs detached; "
                        "residual-detach: a 4th action component detaches; shift: guided "
                        "surplus UAVs + learned residual, formation UAVs may step into an "
                        "adjacent hole; raw: the env's action (swarm_env.envs.layers; "
                        "default residual)")
    p.add_argument("--residual-scale", type=number_type(float, 0.0, high=1.0), default=None,
                   help="residual range of attached UAVs of the residual layers, fraction "
                        "of the limits (default 0: they fly the consensus law alone)")
    p.add_argument("--layer-setting", "--shift-setting", type=layer_setting,
                   action="append", metavar="NAME=VALUE",
                   help="set a field of the action layer's settings (e.g. "
                        "separation_radius=3 for shift); repeatable; model.json keeps them all")
    p.add_argument("--uavs-per-strike", type=positive_int, default=4,
                   help="UAVs per strike in the second curriculum phase (default 4)")
    p.add_argument("--strike-rate", type=number_type(float, STRIKE_RATE.low,
                                                     high=STRIKE_RATE.high), default=0.5,
                   help="strikes per second after t = 2 s, one strike per episode (0.5)")
    p.add_argument("--no-curriculum", action="store_true",
                   help="train on --uavs-per-strike holes from the start")
    p.add_argument("--curriculum", choices=sorted(CURRICULA), default="default",
                   help="default: 2 then --uavs-per-strike UAVs per strike; suite: the "
                        "suite's patterns in turn (2, cluster of 4, leading 2, 8, 3)")
    p.add_argument("--eval-scenarios", nargs="+", choices=sorted(SCENARIOS),
                   default=list(d.eval_scenarios),
                   help="validation scenarios for model selection (default single several)")
    p.add_argument("--max-cycles", type=positive_int, default=d.max_cycles,
                   help=f"episode length in control steps (default {d.max_cycles})")
    p.add_argument("--reward-weight", type=_name_value(REWARD_TERMS), action="append",
                   metavar="NAME=VALUE",
                   help=f"override a reward weight ({', '.join(REWARD_TERMS)}); repeatable")
    p.add_argument("--seed", type=seed_type, default=d.seed, help="seed of the whole run (0)")
    add_input(p, "--resume", metavar="MODEL",
              help="continue from a saved model .zip, at the curriculum phase its "
                        "timesteps reached")
    p.add_argument("--n-steps", type=positive_int, default=d.n_steps,
                   help=f"PPO rollout length per slot (default {d.n_steps})")
    p.add_argument("--batch-size", type=positive_int, default=None,
                   help="PPO minibatch (default: an eighth of a rollout)")
    p.add_argument("--learning-rate", type=positive_float, default=d.learning_rate)
    p.add_argument("--eval-freq", type=non_negative_int, default=d.eval_freq,
                   help="timesteps between validation evaluations, 0 for none")
    p.add_argument("--eval-episodes", type=positive_int, default=d.eval_episodes,
                   help="validation seeds per scenario in each evaluation")
    p.add_argument("--checkpoint-freq", type=non_negative_int, default=d.checkpoint_freq,
                   help="timesteps between checkpoints, 0 for none")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2))
    return p


def main(argv=None):
    """Train (``--help``); returns the path of the final model."""
    p = build_parser()
    args = p.parse_args(argv)
    try:
        config = build_config(args)
    except ValueError as exc:
        p.error(str(exc))
    check_outputs(p, args)
    from swarm_env.training.sb3.trainer import ResumeError, train
    try:
        path = train(config, args.output, resume=args.resume, progress=not args.no_progress,
                     verbose=args.verbose)
    except ResumeError as exc:  # a missing or unreadable --resume model: nothing written
        p.error(f"--resume: {exc}")
    print(f"saved {path}", file=sys.stderr)
    return path


if __name__ == "__main__":
    sys.exit(run_cli(main))
