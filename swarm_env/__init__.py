"""swarm-env: a PettingZoo quadrotor-swarm environment under strikes, with the paper's
consensus + NFTSM continuous coverage control as the reference policy.

>>> import swarm_env
>>> env = swarm_env.parallel_env(strikes=[(5.0, ["uav_26"])])
>>> observations, infos = env.reset(seed=0)
"""

from swarm_env.config import EnvConfig, StrikeConfig, make_config
from swarm_env.envs.pettingzoo import env, parallel_env, raw_env
from swarm_env.sim.engine import SwarmEngine

__version__ = "0.1.0"

__all__ = ["EnvConfig", "ResidualVecEnv", "StrikeConfig", "SwarmEngine", "SwarmVecEnv",
           "SwarmVecMonitor", "env", "make_config", "parallel_env", "raw_env", "__version__"]


def __getattr__(name: str):
    """``SwarmVecEnv``/``SwarmVecMonitor``/``ResidualVecEnv`` on first use (they need
    stable-baselines3)."""
    if name in ("SwarmVecEnv", "SwarmVecMonitor", "ResidualVecEnv"):
        from swarm_env.envs import vec_env
        return getattr(vec_env, name)
    raise AttributeError(f"module 'swarm_env' has no attribute {name!r}")
