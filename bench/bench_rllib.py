"""Throughput of PPO training on Ray RLlib (swarm_env.rllib), layer by layer (same run).

    python bench/bench_rllib.py                      # 6 x 6 swarm, env runners 0, 1, 2
    python bench/bench_rllib.py --runners 0 --quick  # a few seconds per entry

Reports env-steps/s (one env step = one sample per live UAV) of: the bare ParallelEnv,
RLlib's env runner sampling in this process (the per-agent bookkeeping RLlib adds), and
full training iterations (sampling + PPO update) with 0, 1, 2 ... remote env runners on an
embedded local Ray, with the sampling part and the update's seconds
(:mod:`swarm_env.benchmarking.rllib`). Each is the best of a few repeats: these shared
machines slow down for minutes at a time, so compare entries of one run.
"""

from __future__ import annotations

import os
import sys

from swarm_env.cli import ArgumentParser, non_negative_int, positive_int, run_cli


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    p = ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rows", type=positive_int, default=6)
    p.add_argument("--cols", type=positive_int, default=6)
    p.add_argument("--runners", type=non_negative_int, nargs="+", default=[0, 1, 2],
                   help="numbers of remote env runners to train with")
    p.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    return p


def main(argv=None) -> None:
    """Run the benchmark and print a table."""
    args = build_parser().parse_args(argv)
    from swarm_env.benchmarking import rllib as bench
    from swarm_env.training.rllib.trainer import build_ppo_config

    env_kwargs = {"rows": args.rows, "cols": args.cols, "max_cycles": 300,
                  "strikes": {"rate": 0.05, "start_time": 5.0}}
    steps = 100 if args.quick else 500
    repeats = 1 if args.quick else 3
    batch = 200 if args.quick else 2000
    n = args.rows * args.cols
    print(f"swarm {args.rows} x {args.cols} (N = {n}), PPO batch {batch} env steps "
          f"({batch * n} UAV samples), minibatch {min(1024, batch)}, 5 epochs, MLP 256-256; "
          f"{os.cpu_count()} CPUs; best of {repeats}")
    print(f"{'entry':<46} {'env-steps/s':>11} {'CPU ms/step':>11} {'update s':>9}")
    rate, cpu = bench.parallel_env_rate(env_kwargs, steps, repeats)
    print(f"{'bare parallel_env, zero actions':<46} {rate:>11.0f} {cpu:>11.2f}")
    config = build_ppo_config(env_kwargs, train_batch_size=batch,
                              minibatch_size=min(1024, batch))
    rate, cpu = bench.env_runner_rate(config, steps, repeats)
    print(f"{'RLlib env runner sampling, in process':<46} {rate:>11.0f} {cpu:>11.2f}")
    for runners in args.runners:
        config = build_ppo_config(env_kwargs, num_env_runners=runners,
                                  train_batch_size=batch, minibatch_size=min(1024, batch))
        r = bench.training_rates(config, repeats)
        print(f"{f'PPO iteration, {runners} remote env runner(s)':<46} "
              f"{r['iteration']:>11.0f} {'':>11} {r['update_s']:>9.1f}")
        print(f"{'  of which sampling':<46} {r['sampling']:>11.0f}")


if __name__ == "__main__":
    sys.exit(run_cli(main))
