"""The PettingZoo-wrapper route as a BenchMARL task: ``parallel_env`` through TorchRL's
``PettingZooWrapper`` (the peer the native env is measured against; needs the ``marl``
extra). The wrapper cannot take the env's nested ``infos`` (dicts of dicts), so
:class:`NoInfo` drops them."""

from __future__ import annotations

import copy
from collections.abc import Callable

from benchmarl.environments.common import TaskClass
from pettingzoo.utils.wrappers import BaseParallelWrapper
from torchrl.data import Composite
from torchrl.envs import PettingZooWrapper

from swarm_env.envs.pettingzoo import parallel_env


class NoInfo(BaseParallelWrapper):
    """A swarm parallel env with empty per-agent infos."""

    def reset(self, seed=None, options=None):
        """Reset the env; empty infos."""
        obs, _ = self.env.reset(seed=seed, options=options)
        return obs, {agent: {} for agent in obs}

    def step(self, actions):
        """Step the env; empty infos."""
        obs, rew, term, trunc, _ = self.env.step(actions)
        return obs, rew, term, trunc, {agent: {} for agent in obs}

    def state(self):
        """The env's global state."""
        return self.env.state()


def wrapped_env(seed=None, device="cpu", **env_kwargs) -> PettingZooWrapper:
    """``PettingZooWrapper(NoInfo(parallel_env(**env_kwargs)))``: group ``uav``, masks for
    dead UAVs, the global state."""
    return PettingZooWrapper(NoInfo(parallel_env(**env_kwargs)), use_mask=True,
                             return_state=True, categorical_actions=True, seed=seed,
                             device=device)


class WrappedSwarmClass(TaskClass):
    """BenchMARL task of the wrapper route; ``config``: ``parallel_env`` arguments."""

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed, device) -> Callable:
        """A maker of one wrapped swarm (BenchMARL batches it with a SerialEnv)."""
        config = copy.deepcopy(self.config)
        return lambda: wrapped_env(seed=seed, device=device, **config)

    def supports_continuous_actions(self) -> bool:
        """The swarm's actions are continuous."""
        return True

    def supports_discrete_actions(self) -> bool:
        """No discrete actions."""
        return False

    def has_render(self, env) -> bool:
        """No rendering during BenchMARL's evaluation."""
        return False

    def max_steps(self, env) -> int:
        """The env's time limit in steps."""
        return int(self.config.get("max_cycles", 600))

    def group_map(self, env):
        """One group ``uav`` of every agent."""
        return env.group_map

    def state_spec(self, env):
        """The global state for centralised critics."""
        return Composite({"state": env.observation_spec["state"].clone()})

    def action_mask_spec(self, env):
        """No action masks."""
        return None

    def observation_spec(self, env):
        """Per-agent observations only."""
        spec = env.observation_spec.clone()
        for group in self.group_map(env):
            for key in list(spec[group].keys()):
                if key != "observation":
                    del spec[group][key]
        del spec["state"]
        return spec

    def info_spec(self, env):
        """No infos."""
        return None

    def action_spec(self, env):
        """The wrapper's action spec."""
        return env.full_action_spec

    @staticmethod
    def env_name() -> str:
        """BenchMARL's environment name of the route."""
        return "swarm_pettingzoo"


__all__ = ["NoInfo", "WrappedSwarmClass", "wrapped_env"]
