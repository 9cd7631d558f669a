"""``ShiftVecEnv``: a :class:`~swarm_env.envs.vec_env.SwarmVecEnv` acting through the shift layer.

Kept apart from :mod:`swarm_env.envs.vec_env` (which it wraps) and from
:mod:`swarm_env.envs.shift` (which imports without SB3).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper

from swarm_env.envs.vec_env import SwarmVecEnv, learned_actions


class ShiftVecEnv(VecEnvWrapper):
    """A :class:`SwarmVecEnv` whose slots act through the shift layer
    (:class:`swarm_env.envs.shift.ShiftLayer`): 4 action components, observations with
    ``SHIFT_FEATURES`` appended.

    *Passive* slots (attached UAVs with no vacant grid neighbour: their action has no
    effect) report zero observation and zero reward, like masked slots; surplus UAVs and
    UAVs eligible to shift report normally, a surplus UAV's reward less the layer's
    residual cost (:meth:`~swarm_env.envs.shift.ShiftLayer.penalty`). A
    ``terminal_observation`` carries the env's observation with zero shift features (the
    geometry it belongs to is gone after the auto-reset).
    """

    def __init__(self, venv: SwarmVecEnv, settings=None):
        from swarm_env.envs.shift import ShiftLayer

        if not isinstance(venv, SwarmVecEnv):
            raise TypeError(f"ShiftVecEnv wraps a SwarmVecEnv, got {type(venv).__name__}")
        self.layer = ShiftLayer(venv.config, settings)
        base = venv.observation_space
        k = self.layer.num_features
        observation_space = spaces.Box(
            np.concatenate([base.low, np.full(k, -10.0, np.float32)]),
            np.concatenate([base.high, np.full(k, 10.0, np.float32)]), dtype=np.float32)
        self._passive = np.zeros((venv.num_swarms, venv.num_uavs), dtype=bool)
        self._cand: dict | None = None  # candidates of the geometry last observed
        self._penalty = np.zeros(venv.num_envs)  # the layer's cost of the last actions
        super().__init__(venv, observation_space=observation_space,
                         action_space=self.layer.action_space)

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        """Observations with the shift features; keeps the geometry's candidates, which
        the next step's actions act on (the geometry does not change in between)."""
        venv = self.venv
        geo = venv.geometry
        self._cand = self.layer.candidates(geo)
        full = self.layer.observe(geo, obs.reshape(venv.num_swarms, venv.num_uavs, -1),
                                  self._cand)
        full[self.layer.passive(geo, self._cand) | ~geo.alive] = 0.0
        return full.reshape(venv.num_envs, -1)

    def reset(self) -> np.ndarray:
        """Reset the wrapped env."""
        return self._observe(self.venv.reset())

    def step_async(self, actions: np.ndarray) -> None:
        """Map learned actions (B * N, 4) through the shift layer and pass them on."""
        venv = self.venv
        learned = learned_actions(venv, actions, self.layer.action_dim)
        geo = venv.geometry
        self._passive = self.layer.passive(geo, self._cand)
        self._penalty = self.layer.penalty(geo, learned).reshape(-1)
        env_actions = self.layer(geo, learned, self._cand)
        venv.step_async(env_actions.reshape(venv.num_envs, -1))

    def step_wait(self):
        """Step the wrapped env; charge the layer's residual cost; append the shift
        features; quiet the passive slots."""
        obs, rewards, dones, infos = self.venv.step_wait()
        rewards = rewards - self._penalty
        rewards[self._passive.reshape(-1)] = 0.0
        k = self.layer.num_features
        for j in np.flatnonzero(dones):
            term = infos[j]["terminal_observation"]
            infos[j]["terminal_observation"] = (
                np.zeros(term.shape[0] + k, np.float32) if self._passive.reshape(-1)[j]
                else np.concatenate([term, np.zeros(k, np.float32)]))
        return self._observe(obs), rewards, dones, infos


__all__ = ["ShiftVecEnv"]
