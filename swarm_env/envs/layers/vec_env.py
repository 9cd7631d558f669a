"""``LayerVecEnv``: a :class:`~swarm_env.envs.vec_env.SwarmVecEnv` whose slots act through any
action layer (needs stable-baselines3, like the VecEnv it wraps).

Per step, for all B x N slots at once:

- the learned actions ``(B * N, k)`` (or ``(B, N, k)``) are checked (shape, real numbers,
  finite for every alive UAV: a ValueError naming the agent, nothing changed) and mapped to
  the env's actions by the layer from the engine's current geometry;
- the observations get the layer's features appended (``observation_space``: the env's Box
  with the features' bounds);
- the rewards are the env's less the layer's ``penalty``, float32 like the env's;
- *passive* slots (``layer.passive``: UAVs whose learned action has no effect, such as the
  attached UAVs of the residual layer with ``residual_scale`` 0, or the shift layer's
  formation UAVs with no vacant neighbour) report a zero observation and a zero reward,
  like the masked slots of struck UAVs: they carry no learning signal, only noise that
  dilutes PPO's normalised advantages; the others report normally;
- a ``terminal_observation`` carries the env's observation with zero features (the
  geometry it belongs to is gone after the auto-reset), all zeros for a passive slot.

Dones, masking and every other info are the wrapped env's.
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from swarm_env.envs.layers.base import ActionLayer, LayerSettings, learned_array
from swarm_env.envs.layers.registry import make_layer
from swarm_env.envs.vec_env import SwarmVecEnv


def learned_actions(venv: SwarmVecEnv, actions, k: int) -> np.ndarray:
    """Learned actions (B * N, k) or (B, N, k) of a layer wrapper as (B, N, k); ValueError
    for another shape or an array of anything but numbers (the layer's check names the
    agent of a complex, NaN or inf value)."""
    a = learned_array(actions, "actions")
    if a.shape not in ((venv.num_envs, k), (venv.num_swarms, venv.num_uavs, k)):
        raise ValueError(f"actions must have shape ({venv.num_envs}, {k}) (one row per "
                         f"slot), got {a.shape}")
    return a.reshape(venv.num_swarms, venv.num_uavs, k)


class LayerVecEnv(VecEnvWrapper):
    """A :class:`SwarmVecEnv` acting through an action layer (module docstring).

    ``layer``: an :class:`~swarm_env.envs.layers.base.ActionLayer` built for the env's
    config, a layer's settings, or a registered layer name (its default settings).
    """

    def __init__(self, venv: SwarmVecEnv,
                 layer: ActionLayer | LayerSettings | str = "residual"):
        if not isinstance(venv, SwarmVecEnv):
            raise TypeError(f"LayerVecEnv wraps a SwarmVecEnv, got {type(venv).__name__}")
        self.layer = make_layer(venv.config, layer)
        self._passive = np.zeros((venv.num_swarms, venv.num_uavs), dtype=bool)
        self._penalty = np.zeros(venv.num_envs)  # the layer's cost of the last actions
        self._cand = None  # the layer's candidates of the geometry last observed
        self._has_reset = False
        super().__init__(venv, observation_space=self.layer.observation_space(
            venv.observation_space), action_space=self.layer.action_space)

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        """Observations with the layer's features, passive slots quiet; keeps the
        geometry's candidates, which the next step's actions act on."""
        venv = self.venv
        geo = venv.geometry
        self._cand = self.layer.candidates(geo)
        full = self.layer.observe(geo, obs.reshape(venv.num_swarms, venv.num_uavs, -1),
                                  self._cand)
        full[self.layer.passive(geo, self._cand) | ~geo.alive] = 0.0
        return full.reshape(venv.num_envs, -1)

    def reset(self) -> np.ndarray:
        """Reset the wrapped env."""
        self._has_reset = True
        return self._observe(self.venv.reset())

    def step_async(self, actions: np.ndarray) -> None:
        """Check the learned actions, map them through the layer and pass them on."""
        if not self._has_reset:
            raise RuntimeError("call reset() before step()")
        venv = self.venv
        geo = venv.geometry
        learned = self.layer.check(geo, learned_actions(venv, actions, self.layer.action_dim))
        passive = self.layer.passive(geo, self._cand)
        penalty = self.layer.penalty(geo, learned).reshape(-1)
        venv.step_async(self.layer(geo, learned, self._cand).reshape(venv.num_envs, -1))
        self._passive, self._penalty = passive, penalty

    def step_wait(self):
        """Step the wrapped env; charge the penalty, append the features, quiet the
        passive slots (module docstring)."""
        obs, rewards, dones, infos = self.venv.step_wait()
        passive = self._passive.reshape(-1)
        rewards = (rewards - self._penalty).astype(np.float32)
        rewards[passive] = 0.0
        k = self.layer.num_features
        for j in np.flatnonzero(dones):
            term = infos[j]["terminal_observation"]
            infos[j]["terminal_observation"] = (
                np.zeros(term.shape[0] + k, np.float32) if passive[j]
                else np.concatenate([term, np.zeros(k, np.float32)]))
        return self._observe(obs), rewards, dones, infos


__all__ = ["LayerVecEnv", "learned_actions"]
