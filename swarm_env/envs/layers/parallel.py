"""``LayerParallelEnv``: a swarm_env PettingZoo ParallelEnv acting through any action layer.

The wrapper's agents act with the layer's *learned* actions (``action_space``: the layer's
Box); each step it maps them to env actions from the env's current geometry, steps the env,
subtracts the layer's ``penalty`` from the rewards and appends the layer's features to the
observations (``observation_space``: the env's Box with the features' bounds). Everything
else is the wrapped env's: agents, terminations, infos, ``state()``, ``geometry``. Unlike
the SB3 face it reports passive UAVs like any other (PettingZoo users see every live agent).
"""

from __future__ import annotations

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from swarm_env.envs.layers.base import ActionLayer, LayerSettings
from swarm_env.envs.layers.registry import make_layer
from swarm_env.envs.pettingzoo import agent_indices, parallel_env


class LayerParallelEnv(BaseParallelWrapper):
    """A swarm_env ParallelEnv whose actions go through an action layer (module docstring).

    ``layer``: an :class:`~swarm_env.envs.layers.base.ActionLayer` built for the env's
    config, a layer's settings, or a registered layer name (its default settings).
    """

    def __init__(self, env, layer: ActionLayer | LayerSettings | str = "residual"):
        super().__init__(env)
        self.layer = make_layer(env.unwrapped.config, layer)
        first = env.possible_agents[0]
        self._observation_space = self.layer.observation_space(env.observation_space(first))
        self._cand = None  # the layer's candidates of the geometry last observed

    def action_space(self, agent):
        """The learned action space, the same object for every agent."""
        self.env.action_space(agent)  # validates the agent name
        return self.layer.action_space

    def observation_space(self, agent):
        """The env's observation space with the layer's features, the same for every agent."""
        self.env.observation_space(agent)
        return self._observation_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Reset the wrapped env; observations with the layer's features."""
        observations, infos = self.env.reset(seed=seed, options=options)
        return self._observe(observations), infos

    def step(self, actions: dict):
        """Turn learned actions into env actions through the layer, step, charge the
        layer's penalty; a bad action raises ValueError naming the agent, nothing changed."""
        base = self.env.unwrapped
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict agent -> action, got "
                            f"{type(actions).__name__}")
        learned = base.action_batch(actions, self.layer.action_dim)  # (1, N, k), checked
        geo = base.geometry.batched()
        penalty = self.layer.penalty(geo, learned)[0]
        env_actions = self.layer(geo, learned, self._cand)[0]
        live = list(base.agents)
        observations, rewards, terminations, truncations, infos = self.env.step(
            dict(zip(live, env_actions[agent_indices(base, live)])))
        rows = agent_indices(base, list(rewards))
        rewards = {a: float(r - penalty[k]) for (a, r), k in zip(rewards.items(), rows)}
        return self._observe(observations), rewards, terminations, truncations, infos

    def _observe(self, observations: dict) -> dict:
        """The observations with the layer's features appended; keeps the geometry's
        candidates for the next step (the geometry does not change in between)."""
        base = self.env.unwrapped
        geo = base.geometry.batched()
        self._cand = self.layer.candidates(geo)
        if not self.layer.num_features or not observations:
            return observations
        rows = agent_indices(base, list(observations))
        obs = np.stack(list(observations.values()))
        full = np.zeros((1, len(base.possible_agents), obs.shape[-1]), np.float32)
        full[0, rows] = obs
        out = self.layer.observe(geo, full, self._cand)[0]
        return {a: out[k] for a, k in zip(observations, rows)}


def layer_parallel_env(layer: ActionLayer | LayerSettings | str = "residual", **kwargs
                       ) -> LayerParallelEnv:
    """``swarm_env.parallel_env(**kwargs)`` acting through ``layer`` (a name, settings or
    layer; :class:`LayerParallelEnv`)."""
    return LayerParallelEnv(parallel_env(**kwargs), layer)


__all__ = ["LayerParallelEnv", "layer_parallel_env"]
