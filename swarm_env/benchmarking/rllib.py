"""Throughput of PPO training on Ray RLlib, layer by layer (the ``rllib`` extra).

Env-steps/s (one env step = one sample per live UAV) of the bare ParallelEnv
(:func:`parallel_env_rate`), RLlib's env runner sampling in this process, the per-agent
bookkeeping RLlib adds (:func:`env_runner_rate`), and full training iterations (sampling
+ PPO update) on an embedded local Ray, with the sampling part and the update's seconds
(:func:`training_rates`). Each is the best of a few repeats (:func:`.harness.best_rate`):
these shared machines slow down for minutes at a time, so compare entries of one run.
"""

from __future__ import annotations

import time

import numpy as np

from swarm_env.benchmarking.harness import best_rate
from swarm_env.envs.pettingzoo import parallel_env
from swarm_env.training.rllib.trainer import ray_session, single_numba_thread, stop_algorithm


def parallel_env_rate(env_kwargs: dict, steps: int, repeats: int) -> tuple[float, float]:
    """Bare ParallelEnv with zero actions (resetting when an episode ends):
    (env-steps/s, CPU ms/step)."""
    env = parallel_env(**env_kwargs)
    env.reset(seed=0)
    zero = np.zeros(3, np.float32)

    def run():
        for _ in range(steps):
            if not env.agents:
                env.reset()
            env.step({a: zero for a in env.agents})

    with single_numba_thread():
        for _ in range(20):  # warm-up: loads the compiled kernel
            env.step({a: zero for a in env.agents})
        return best_rate(run, steps, repeats)


def env_runner_rate(config, steps: int, repeats: int) -> tuple[float, float]:
    """RLlib's MultiAgentEnvRunner sampling in this process (policy forward included):
    (env-steps/s, CPU ms/step)."""
    from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner

    runner = MultiAgentEnvRunner(config=config)
    with single_numba_thread():
        runner.sample(num_timesteps=20)
        rate = best_rate(lambda: runner.sample(num_timesteps=steps), steps, repeats)
    runner.stop()
    return rate


def training_rates(config, iterations: int) -> dict[str, float]:
    """Best of ``iterations`` training iterations (after a warm-up): env-steps/s of the
    iteration and of its sampling part, and the update's seconds."""
    with ray_session(), single_numba_thread():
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
        stop_algorithm(algo)
    batch = config.train_batch_size_per_learner
    return {"iteration": batch / min(walls), "sampling": batch / min(samples),
            "update_s": min(update_s[1:])}
