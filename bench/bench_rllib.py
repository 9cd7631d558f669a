"""Throughput of PPO training on Ray RLlib (swarm_env.rllib), layer by layer (same run).

    python bench/bench_rllib.py                      # 6 x 6 swarm, env runners 0, 1, 2
    python bench/bench_rllib.py --runners 0 --quick  # a few seconds per entry

Reports env-steps/s (one env step = one sample per live UAV) of: the bare ParallelEnv,
RLlib's env runner sampling in this process (the per-agent bookkeeping RLlib adds), and
full training iterations (sampling + PPO update) with 0, 1, 2 ... remote env runners on an
embedded local Ray, with the sampling part and the update's seconds. Each is the best of a
few repeats: these shared machines slow down for minutes at a time, so compare entries
of one run.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

import swarm_env
from swarm_env import rllib
from swarm_env.cli import run_cli


def best_rate(fn, steps: int, repeats: int) -> tuple[float, float]:
    """Best of ``repeats`` runs of ``fn()`` (``steps`` env steps): (env-steps/s, CPU ms/step)."""
    best_wall, best_cpu = float("inf"), float("inf")
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), os.times()
        fn()
        c1 = os.times()
        best_wall = min(best_wall, time.perf_counter() - t0)
        best_cpu = min(best_cpu, c1.user + c1.system - c0.user - c0.system)
    return steps / best_wall, best_cpu / steps * 1e3


def bench_env(env_kwargs: dict, steps: int, repeats: int) -> tuple[float, float]:
    """Bare ParallelEnv with zero actions (resetting when an episode ends)."""
    env = swarm_env.parallel_env(**env_kwargs)
    env.reset(seed=0)
    zero = np.zeros(3, np.float32)

    def run():
        for _ in range(steps):
            if not env.agents:
                env.reset()
            env.step({a: zero for a in env.agents})

    with rllib.single_numba_thread():
        for _ in range(20):  # warm-up: loads the compiled kernel
            env.step({a: zero for a in env.agents})
        return best_rate(run, steps, repeats)


def bench_env_runner(config, steps: int, repeats: int) -> tuple[float, float]:
    """RLlib's MultiAgentEnvRunner sampling in this process (policy forward included)."""
    from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner

    runner = MultiAgentEnvRunner(config=config)
    with rllib.single_numba_thread():
        runner.sample(num_timesteps=20)
        rate = best_rate(lambda: runner.sample(num_timesteps=steps), steps, repeats)
    runner.stop()
    return rate


def bench_training(config, iterations: int) -> dict[str, float]:
    """Best of ``iterations`` training iterations (after a warm-up): rates and update time."""
    with rllib.ray_session(), rllib.single_numba_thread():
        algo = config.build_algo()
        update_s = []
        update = algo.learner_group.update

        def timed_update(*args, **kwargs):  # RLlib's own timers are smoothed (EMA)
            t0 = time.perf_counter()
            out = update(*args, **kwargs)
            update_s.append(time.perf_counter() - t0)
            return out

        algo.learner_group.update = timed_update
        algo.train()
        walls, samples = [], []
        for _ in range(iterations):
            t0 = time.perf_counter()
            algo.train()
            walls.append(time.perf_counter() - t0)
            samples.append(walls[-1] - update_s[-1])
        rllib.stop_algorithm(algo)
    batch = config.train_batch_size_per_learner
    return {"iteration": batch / min(walls), "sampling": batch / min(samples),
            "update_s": min(update_s[1:])}


def main(argv=None) -> None:
    """Run the benchmark and print a table."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rows", type=int, default=6)
    p.add_argument("--cols", type=int, default=6)
    p.add_argument("--runners", type=int, nargs="+", default=[0, 1, 2],
                   help="numbers of remote env runners to train with")
    p.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    args = p.parse_args(argv)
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
    rate, cpu = bench_env(env_kwargs, steps, repeats)
    print(f"{'bare parallel_env, zero actions':<46} {rate:>11.0f} {cpu:>11.2f}")
    config = rllib.build_ppo_config(env_kwargs, train_batch_size=batch,
                                    minibatch_size=min(1024, batch))
    rate, cpu = bench_env_runner(config, steps, repeats)
    print(f"{'RLlib env runner sampling, in process':<46} {rate:>11.0f} {cpu:>11.2f}")
    for runners in args.runners:
        config = rllib.build_ppo_config(env_kwargs, num_env_runners=runners,
                                        train_batch_size=batch,
                                        minibatch_size=min(1024, batch))
        r = bench_training(config, repeats)
        print(f"{f'PPO iteration, {runners} remote env runner(s)':<46} "
              f"{r['iteration']:>11.0f} {'':>11} {r['update_s']:>9.1f}")
        print(f"{'  of which sampling':<46} {r['sampling']:>11.0f}")


if __name__ == "__main__":
    sys.exit(run_cli(main))
