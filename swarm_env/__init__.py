"""swarm-env: a PettingZoo quadrotor-swarm environment under strikes, with the paper's
consensus + NFTSM continuous coverage control as the reference policy.

>>> import swarm_env
>>> env = swarm_env.parallel_env(strikes=[(5.0, ["uav_26"])])
>>> observations, infos = env.reset(seed=0)

Public names, where users import them (the one list; docs/design.md explains the layers):

- ``swarm_env.parallel_env``, ``swarm_env.env``, ``swarm_env.raw_env``,
  ``swarm_env.SwarmParallelEnv`` and the versioned module ``swarm_env.swarm_v0``: the
  PettingZoo faces (:mod:`swarm_env.envs.pettingzoo`);
- ``swarm_env.SwarmEngine`` (the batched engine), ``swarm_env.Geometry`` (its read-only
  per-step view), ``swarm_env.make_config``, ``EnvConfig``, ``StrikeConfig``;
- ``swarm_env.SwarmVecEnv``, ``SwarmVecMonitor``, ``LayerVecEnv`` (any action layer of
  :mod:`swarm_env.envs.layers` on it): the SB3 VecEnv face (loaded on first use, it needs
  stable-baselines3);
- ``swarm_env.policies`` (``CCCPolicy`` and the other policies), ``swarm_env.scenarios``,
  ``swarm_env.rllib`` (needs the ``rllib`` extra).
"""

from swarm_env._version import __version__
from swarm_env.config import EnvConfig, StrikeConfig, make_config
from swarm_env.envs.pettingzoo import SwarmParallelEnv, env, parallel_env, raw_env
from swarm_env.sim.engine import SwarmEngine
from swarm_env.sim.geometry import Geometry

__all__ = ["EnvConfig", "Geometry", "LayerVecEnv", "StrikeConfig", "SwarmEngine",
           "SwarmParallelEnv", "SwarmVecEnv", "SwarmVecMonitor", "env", "make_config",
           "parallel_env", "raw_env", "__version__"]

_VEC_ENV_NAMES = ("SwarmVecEnv", "SwarmVecMonitor")


def __getattr__(name: str):
    """``SwarmVecEnv``/``SwarmVecMonitor``/``LayerVecEnv`` on first use (they need
    stable-baselines3)."""
    if name in _VEC_ENV_NAMES:
        from swarm_env.envs import vec_env
        return getattr(vec_env, name)
    if name == "LayerVecEnv":
        from swarm_env.envs.layers.vec_env import LayerVecEnv
        return LayerVecEnv
    raise AttributeError(f"module 'swarm_env' has no attribute {name!r}")
