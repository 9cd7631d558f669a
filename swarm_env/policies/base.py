"""The one protocol every swarm policy follows, and the agent/array helpers they share.

A policy is an object with two methods::

    policy.reset(seed=None)                       # at every episode start
    actions = policy.act(observations, env)       # at every step

- ``observations``: the live agents' observations, ``{agent: (obs_dim,) array}``, as
  ``parallel_env().reset()`` / ``.step()`` returned them (the episode runner
  :func:`swarm_env.evaluation.runner.run_episode` drops the final observations of agents
  that just died).
- ``env``: the PettingZoo parallel env (or a wrapper of it). Besides the observations a
  policy may read only the env's public interface: ``env.agents``, ``env.state()`` (the
  global state), ``env.unwrapped.config`` (the arguments the env was built with) and
  ``env.unwrapped.geometry`` (the read-only :class:`~swarm_env.sim.geometry.Geometry` of
  the swarm). Never the engine.
- ``act`` returns ``{agent: action}`` for live agents; a live agent left out hovers.
- ``reset(seed)``: forget the last episode; ``seed`` is the episode's seed, which a
  stochastic policy may use to draw its own random numbers reproducibly.

CCC, the no-repair and random baselines, the scripted repair, the Fig. 13 planners, SB3
and RLlib models all follow it, so :func:`~swarm_env.evaluation.runner.run_episode`
runs any of them on the same seeded strikes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from swarm_env.envs.pettingzoo import agent_indices


@runtime_checkable
class Policy(Protocol):
    """What the episode runner calls (module docstring)."""

    def reset(self, seed: int | None = None) -> None:
        """Start a new episode (``seed``: the episode's seed, for stochastic policies)."""

    def act(self, observations: Mapping[str, np.ndarray], env) -> dict[str, np.ndarray]:
        """Actions ``{agent: action}`` for the live agents of ``env``."""


def stack_observations(observations: Mapping[str, np.ndarray],
                       agents: Sequence[str]) -> np.ndarray:
    """Observations (n, obs_dim) float32 of ``agents``; ValueError naming a missing agent."""
    missing = [a for a in agents if a not in observations]
    if missing:
        raise ValueError(f"no observation for live agent(s) {missing}: pass the observations "
                         "the env returned for its live agents")
    return np.stack([np.asarray(observations[a], dtype=np.float32) for a in agents])


__all__ = ["Policy", "agent_indices", "stack_observations"]
