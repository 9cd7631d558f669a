"""Throughput of PPO training on Ray RLlib (swarm_env.rllib), layer by layer (same run).

    python bench/bench_rllib.py                      # 6 x 6 swarm, env runners 0, 1, 2
    python bench/bench_rllib.py --runners 0 --quick  # a few seconds per entry

Reports env-steps/s (one env step = one sample per live UAV) of: the bare ParallelEnv,
RLlib's env runner sampling in this process (the per-agent bookkeeping RLlib adds), and
full training iterations (sampling + PPO update) with 0, 1, 2 ... remote env runners on an
embedded local Ray, plus the update's share. Also the process CPU time per env step,
which these shared, noisy machines disturb less than wall time.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import swarm_env
from swarm_env import rllib


def timed(fn) -> tuple[float, float]:
    """(wall seconds, this process's CPU seconds) of ``fn()``."""
    t0, c0 = time.perf_counter(), os.times()
    fn()
    c1 = os.times()
    return time.perf_counter() - t0, c1.user + c1.system - c0.user - c0.system


def bench_env(env_kwargs: dict, steps: int) -> tuple[float, float]:
    """Bare ParallelEnv: (env-steps/s, CPU ms per env step) with zero actions."""
    env = swarm_env.parallel_env(**{**env_kwargs, "max_cycles": 10**9})
    env.reset(seed=0)
    actions = {a: np.zeros(3, np.float32) for a in env.agents}

    def run():
        for _ in range(steps):
            env.step(actions)

    with rllib.single_numba_thread():
        wall, cpu = timed(run)
    return steps / wall, cpu / steps * 1e3


def bench_env_runner(config, steps: int) -> tuple[float, float]:
    """RLlib's MultiAgentEnvRunner sampling in this process (policy forward included)."""
    from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner

    runner = MultiAgentEnvRunner(config=config)
    with rllib.single_numba_thread():
        runner.sample(num_timesteps=20)
        wall, cpu = timed(lambda: runner.sample(num_timesteps=steps))
    runner.stop()
    return steps / wall, cpu / steps * 1e3


def bench_training(config, iterations: int) -> dict[str, float]:
    """Training iterations after one warm-up: env-steps/s and the learner's share of wall time."""
    with rllib.ray_session(), rllib.single_numba_thread():
        algo = config.build_algo()
        algo.train()
        walls, learn = [], []
        for _ in range(iterations):
            t0 = time.perf_counter()
            result = algo.train()
            walls.append(time.perf_counter() - t0)
            learn.append(result["timers"]["learner_update_timer"])
        sampled = config.train_batch_size_per_learner
        algo.stop()
    wall = float(np.median(walls))
    return {"env_steps_per_s": sampled / wall, "learner_s": float(np.median(learn)),
            "iteration_s": wall}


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
    steps = 100 if args.quick else 1000
    batch = 200 if args.quick else 2000
    n = args.rows * args.cols
    print(f"swarm {args.rows} x {args.cols} (N = {n}), PPO batch {batch} env steps "
          f"({batch * n} UAV samples), minibatch 1024, 5 epochs, MLP 256-256; "
          f"{os.cpu_count()} CPUs")
    print(f"{'entry':<44} {'env-steps/s':>12} {'CPU ms/step':>12} {'update s/iter':>14}")
    rate, cpu = bench_env(env_kwargs, steps)
    print(f"{'bare parallel_env (zero actions)':<44} {rate:>12.0f} {cpu:>12.2f}")
    config = rllib.build_ppo_config(env_kwargs, train_batch_size=batch,
                                    minibatch_size=min(1024, batch))
    rate, cpu = bench_env_runner(config, steps)
    print(f"{'RLlib env runner sampling, in process':<44} {rate:>12.0f} {cpu:>12.2f}")
    for runners in args.runners:
        config = rllib.build_ppo_config(env_kwargs, num_env_runners=runners,
                                        train_batch_size=batch,
                                        minibatch_size=min(1024, batch))
        r = bench_training(config, 1 if args.quick else 2)
        name = f"PPO training, {runners} remote env runner(s)"
        print(f"{name:<44} {r['env_steps_per_s']:>12.0f} {'':>12} {r['learner_s']:>14.1f}")


if __name__ == "__main__":
    main()
