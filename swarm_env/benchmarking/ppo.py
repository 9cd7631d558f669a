"""PPO wall-clock on ``SwarmVecEnv`` against the SuperSuit route, same env and PPO settings.

The SuperSuit route is the standard one from a PettingZoo env to an SB3 VecEnv:
``black_death_v3`` + ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1`` (SuperSuit,
the ``bench`` extra) with ``VecMonitor``. :func:`measure` times both routes (PPO
timesteps/s, and random-action VecEnv steps/s) in one process; :func:`report` is the PPO
section of ``bench/RESULTS.md``.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from swarm_env.benchmarking.harness import N, fmt, interleaved, require_peer
from swarm_env.envs.pettingzoo import parallel_env

ENV_KWARGS = {"max_cycles": 100, "strikes": {"rate": 0.1}}
"""The env settings of both PPO routes."""


class EndEpisodeForBlackDeath(BaseParallelWrapper):
    """ParallelEnv shim: flag every agent terminated *and* truncated when the episode ends.

    SuperSuit 3.11's ``black_death_v3`` ends an episode only when every agent of the step
    is ``terminations & truncations``; a time limit (truncation only) or the last UAV's
    death (termination only) never satisfy that, so without this shim the vector env never
    resets and steps a finished episode. The cost: SB3 then sees time-outs as terminal.
    """

    def step(self, actions):
        """Step the env; on its last step, flag all agents terminated and truncated."""
        obs, rew, term, trunc, info = self.env.step(actions)
        if not self.env.agents:
            term = dict.fromkeys(term, True)
            trunc = dict.fromkeys(trunc, True)
        return obs, rew, term, trunc, info


def supersuit_vec_env(num_swarms: int, **kwargs):
    """The standard SuperSuit route to an SB3 VecEnv of num_swarms x N slots."""
    from stable_baselines3.common.vec_env import VecMonitor

    ss = require_peer("supersuit")

    env = ss.black_death_v3(EndEpisodeForBlackDeath(parallel_env(**kwargs)))
    venv = ss.pettingzoo_env_to_vec_env_v1(env)
    venv = ss.concat_vec_envs_v1(venv, num_swarms, num_cpus=0, base_class="stable_baselines3")
    # VecMonitor is needed, not optional: parallel_env's infos carry its own "episode"
    # metrics (no "r"), which SB3's logger would otherwise read and fail on.
    return VecMonitor(venv)


def venv_rate(venv, seconds_per_step: float) -> float:
    """Slot-steps (agent-steps) per second of a VecEnv stepping in ``seconds_per_step``."""
    return venv.num_envs / seconds_per_step


def bench_ppo(num_swarms: int, n_steps: int, rollouts: int, repeats: int,
              env_kwargs: dict) -> dict:
    """PPO wall-clock timesteps/s (and random-action VecEnv steps/s) of both routes."""
    import torch
    from stable_baselines3 import PPO

    from swarm_env.envs.vec_env import SwarmVecEnv
    routes = {"SwarmVecEnv": lambda: SwarmVecEnv(num_swarms=num_swarms, seed=0, **env_kwargs),
              "SuperSuit": lambda: supersuit_vec_env(num_swarms, **env_kwargs)}
    models, envs = {}, {}
    for name, make in routes.items():
        envs[name] = make()
        torch.manual_seed(0)  # SuperSuit's ConcatVecEnv has no seed(): PPO(seed=...) raises
        models[name] = PPO("MlpPolicy", envs[name], n_steps=n_steps,
                           batch_size=num_swarms * N * n_steps // 4, n_epochs=4,
                           policy_kwargs={"net_arch": [64, 64]}, device="cpu", verbose=0)
        models[name].learn(num_swarms * N * n_steps)  # warm-up: JIT cache, torch kernels
    timesteps = rollouts * num_swarms * N * n_steps
    wall: dict[str, list[float]] = {name: [] for name in routes}
    for _ in range(repeats):
        for name, model in models.items():
            t0 = time.perf_counter()
            model.learn(timesteps, reset_num_timesteps=False)
            wall[name].append(time.perf_counter() - t0)
    steppers = {}
    for name, venv in envs.items():
        venv.reset()
        pool = np.random.default_rng(0).uniform(-1, 1, (4, venv.num_envs, 3)).astype(np.float32)

        def step(venv=venv, pool=pool, count=[0]):  # noqa: B006 - a per-entry counter
            venv.step(pool[count[0] % len(pool)])
            count[0] += 1

        steppers[name] = step
    env_time = interleaved(steppers, repeats=3, seconds=0.3)
    return {name: {"ppo_timesteps_per_s": timesteps / statistics.median(wall[name]),
                   "vec_env_steps_per_s": venv_rate(envs[name], env_time[name])}
            for name in routes}


def measure(num_swarms: int, quick: bool, own_threads: bool) -> dict:
    """Both PPO routes on ``num_swarms`` swarms (one swarm and 8-step rollouts if
    ``quick``), torch on one thread unless ``own_threads`` (SB3's advice for small MLP
    policies on CPU; with two threads on a busy 2-core machine every small op stalls);
    torch's thread count is restored afterwards and recorded as ``torch_threads``."""
    import torch
    torch_threads = torch.get_num_threads()
    if not own_threads:
        torch.set_num_threads(1)
    ppo_threads = torch.get_num_threads()
    try:
        if quick:
            ppo = bench_ppo(1, n_steps=8, rollouts=1, repeats=1, env_kwargs=ENV_KWARGS)
        else:
            ppo = bench_ppo(num_swarms, n_steps=64, rollouts=2, repeats=2,
                            env_kwargs=ENV_KWARGS)
    finally:
        torch.set_num_threads(torch_threads)
    ppo["torch_threads"] = ppo_threads
    return ppo


def report(ppo: dict, num_swarms: int) -> list[str]:
    """Markdown lines of the PPO section (``num_swarms``: of the runs)."""
    ours, theirs = ppo["SwarmVecEnv"], ppo["SuperSuit"]
    return ["", f"## PPO wall-clock ({num_swarms} swarms x 36 "
            "slots, same env settings and hyperparameters)", "",
            "| route | PPO timesteps/s | VecEnv agent-steps/s (random actions) |",
            "|---|---:|---:|",
            f"| `SwarmVecEnv` | {fmt(ours['ppo_timesteps_per_s'])} | "
            f"{fmt(ours['vec_env_steps_per_s'])} |",
            f"| SuperSuit `black_death_v3` + `pettingzoo_env_to_vec_env_v1` + "
            f"`concat_vec_envs_v1` + `VecMonitor` | {fmt(theirs['ppo_timesteps_per_s'])} | "
            f"{fmt(theirs['vec_env_steps_per_s'])} |",
            "",
            f"- PPO on SwarmVecEnv / SuperSuit = "
            f"{ours['ppo_timesteps_per_s'] / theirs['ppo_timesteps_per_s']:.2f}x "
            "(goal >= 2x); the env alone: "
            f"{ours['vec_env_steps_per_s'] / theirs['vec_env_steps_per_s']:.1f}x",
            "- env settings `max_cycles=100, strikes={'rate': 0.1}`; PPO `MlpPolicy` "
            "[64, 64], n_steps 64 (8 in --quick), batch = rollout / 4, 4 epochs, CPU, "
            f"torch {ppo['torch_threads']} thread(s); SuperSuit serial (`num_cpus=0`)"]
