"""The swarm environment, version 0, as PettingZoo users look for it.

>>> from swarm_env import swarm_v0
>>> env = swarm_v0.parallel_env(strikes=[(5.0, ["uav_26"])])   # ParallelEnv
>>> aec = swarm_v0.env()                                       # AEC, order enforcing
>>> raw = swarm_v0.raw_env()                                   # AEC, unwrapped

The version in the name moves when a change would alter the episodes a seed gives for the
same arguments (dynamics, observations, rewards, strikes), as in PettingZoo.
"""

from swarm_env.envs.pettingzoo import SwarmAECEnv, SwarmParallelEnv, env, parallel_env, raw_env

__all__ = ["SwarmAECEnv", "SwarmParallelEnv", "env", "parallel_env", "raw_env"]
