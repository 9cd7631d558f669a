"""How a policy that learned through an action layer acts on the plain env.

A model trained through a layer (:mod:`swarm_env.envs.layers`) outputs *learned* actions
and may read the layer's observation features. :class:`PolicyLayer` applies the same layer
on a plain ``parallel_env``: :meth:`~PolicyLayer.observe` gives the live agents'
observations with the features, :meth:`~PolicyLayer.actions` maps their learned actions to
env actions, both from the env's read-only geometry (the policy protocol of
:mod:`swarm_env.policies.base`). The layer is built for the env's config at first use and
again whenever another env shows up.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from swarm_env.envs.layers.base import ActionLayer, LayerSettings
from swarm_env.envs.layers.registry import make_layer
from swarm_env.envs.pettingzoo import agent_indices
from swarm_env.policies.base import stack_observations


class PolicyLayer:
    """A layer's settings, and the layer built for the env a policy plays (module doc)."""

    def __init__(self, settings: LayerSettings):
        if not isinstance(settings, LayerSettings):
            raise ValueError(f"expected an action layer's settings, got {settings!r}")
        self.settings = settings
        self._layer: ActionLayer | None = None

    def layer(self, env) -> ActionLayer:
        """The layer for ``env``'s config (built once per config)."""
        config = env.unwrapped.config
        if self._layer is None or self._layer.config is not config:
            self._layer = make_layer(config, self.settings)
        return self._layer

    def observe(self, env, observations: Mapping[str, np.ndarray], agents: Sequence[str]
                ) -> tuple[np.ndarray, np.ndarray, Any]:
        """Observations (1, N, D + K) float32 of every UAV slot with the layer's features
        (zeros but the features for agents not in ``agents``), the rows of ``agents`` and
        the layer's candidates of the env's geometry (for :meth:`actions`)."""
        layer = self.layer(env)
        geo = env.unwrapped.geometry.batched()
        cand = layer.candidates(geo)
        rows = agent_indices(env, agents)
        obs = stack_observations(observations, agents)
        full = np.zeros((1, len(env.unwrapped.possible_agents), obs.shape[-1]), np.float32)
        full[0, rows] = obs
        return layer.observe(geo, full, cand), rows, cand

    def actions(self, env, agents: Sequence[str], learned: np.ndarray, cand: Any = None
                ) -> dict[str, np.ndarray]:
        """Env actions ``{agent: action}`` from the learned actions (n, k) of ``agents``
        (``cand``: from :meth:`observe` on the same step)."""
        layer = self.layer(env)
        rows = agent_indices(env, agents)
        learned = np.asarray(learned)
        if learned.shape != (len(rows), layer.action_dim):
            raise ValueError(f"learned actions must have shape ({len(rows)}, "
                             f"{layer.action_dim}) for {len(rows)} agents, got {learned.shape}")
        full = np.zeros((1, len(env.unwrapped.possible_agents), layer.action_dim))
        full[0, rows] = learned
        out = layer(env.unwrapped.geometry.batched(), full, cand)[0]
        return {a: out[k] for a, k in zip(agents, rows)}


__all__ = ["PolicyLayer"]
