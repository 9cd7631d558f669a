"""TorchRL and BenchMARL for swarm-env in one namespace: the env, the policy adapter.

Needs the ``marl`` extra (``pip install -e ".[marl]"``; without it the import raises an
ImportError saying so); the core never imports TorchRL. The code lives in the layer it
belongs to (:mod:`swarm_env.envs.torchrl`, :mod:`swarm_env.policies.torchrl`); this module
gathers their public names. The BenchMARL tasks are :mod:`swarm_env.benchmarl`::

    from swarm_env.torchrl import SwarmTorchRLEnv, TorchRLPolicy
    env = SwarmTorchRLEnv(num_swarms=8, seed=0, max_cycles=300)
    rollout = env.rollout(10)
"""

from swarm_env.envs import torchrl as _env
from swarm_env.envs.torchrl import *  # noqa: F403
from swarm_env.policies import torchrl as _policy
from swarm_env.policies.torchrl import *  # noqa: F403

__all__ = sorted({*_env.__all__, *_policy.__all__})
