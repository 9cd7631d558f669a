"""Scripted repair policies through the action layers: an observation-only rule for the
residual layer (a learnability check) and the shift layer's rule policy.

:class:`ScriptedRepairPolicy`: "the surplus agent flies to its hole": agents whose slot
left the target shape steer towards the vacant slot the env matched to them
(``assigned_hole``) with a PD law in the formation frame, climbing ``climb`` metres while
farther than a spacing so they pass above the formation; everyone else outputs a zero
residual (the consensus law of the residual layer holds the formation). It acts through the
residual layer (on a :class:`~swarm_env.envs.layers.parallel.LayerParallelEnv`, or applying
the layer itself on a plain env), exactly like a learned policy, so it shows whether the
observation suffices for repair.

:class:`ScriptedShiftPolicy`: guidance alone for surplus UAVs through the shift layer
(:mod:`swarm_env.envs.layers.shift`), and an eligible UAV shifts when the layer's
flight-time estimates say it pays (policies ``shift-scripted`` and, without shifts,
``guidance``).
"""

from __future__ import annotations

import numpy as np

from swarm_env.config import EnvConfig
from swarm_env.envs.layers.residual import ResidualSettings
from swarm_env.envs.layers.shift import ShiftLayer, ShiftSettings
from swarm_env.envs.pettingzoo import agent_indices
from swarm_env.policies.base import stack_observations
from swarm_env.policies.layered import PolicyLayer
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.observation import OBS_SLICES, VELOCITY_SCALE


class ScriptedRepairPolicy:
    """Observation-only repair heuristic for the residual action layer (module docstring).

    With the layer's default velocity actions a surplus UAV asks for ``gain`` times its
    vector to the hole as relative velocity; with acceleration actions it uses a PD law
    (``kp``, ``kd``) on the same vector and its relative velocity.
    """

    def __init__(self, config: EnvConfig, settings: ResidualSettings | None = None,
                 gain: float = 0.5, kp: float = 0.6, kd: float = 1.6, climb: float = 10.0):
        self.config = config
        self.settings = (settings or ResidualSettings()).validate()
        self.gain, self.kp, self.kd, self.climb = gain, kp, kd, climb
        self.limits = np.array(config.accel_limits)
        self._layer = PolicyLayer(self.settings)

    @classmethod
    def for_env(cls, env, **kwargs) -> ScriptedRepairPolicy:
        """A scripted policy for a swarm_env env wrapped in the residual layer (uses its
        layer's settings)."""
        layer = getattr(env, "layer", None)
        settings = layer.settings if layer is not None else None
        return cls(env.unwrapped.config, settings, **kwargs)

    def reset(self, seed: int | None = None) -> None:
        """Stateless; nothing to reset."""

    def actions(self, obs: np.ndarray) -> np.ndarray:
        """Learned-style actions (..., 3) from observations (..., OBS_DIM)."""
        obs = np.asarray(obs, dtype=float)
        spacing = self.config.spacing
        hole = obs[..., OBS_SLICES["assigned_hole"]]
        surplus = (obs[..., OBS_SLICES["in_target"]][..., 0] < 0.5) & (hole[..., 0] > 0.5)
        to_hole = hole[..., 1:4] * spacing
        far = np.linalg.norm(to_hole[..., :2], axis=-1) > spacing
        to_hole[..., 2] += np.where(far, self.climb, 0.0)
        if self.settings.detached_action == "velocity":
            scale = np.array([self.settings.detached_speed, self.settings.detached_speed,
                              self.settings.detached_climb])
            command = self.gain * to_hole / scale
        else:
            rel_vel = obs[..., OBS_SLICES["velocity_error"]] * VELOCITY_SCALE
            command = (self.kp * to_hole - self.kd * rel_vel) / self.limits
        return np.where(surplus[..., None], np.clip(command, -1, 1), 0.0)

    def act(self, observations, env) -> dict[str, np.ndarray]:
        """Actions for the env's live agents from their observations.

        On a :class:`~swarm_env.envs.layers.parallel.LayerParallelEnv` these are its
        learned actions; on a plain swarm_env env the policy applies the residual layer
        itself.
        """
        agents = list(env.agents)
        if not agents:
            return {}
        learned = self.actions(stack_observations(observations, agents))
        if getattr(env, "layer", None) is not None:
            return dict(zip(agents, learned))
        return self._layer.actions(env, agents, learned)


class ScriptedShiftPolicy:
    """Rule policy through the shift layer: guidance alone for surplus UAVs, and an
    eligible UAV shifts when the flight-time estimate says it pays: the matched surplus
    UAV's saving exceeds the shift's transit time by ``margin`` s. ``shifts=False`` never
    shifts (guidance alone)."""

    def __init__(self, config: EnvConfig, settings: ShiftSettings | None = None,
                 margin: float = 0.0, shifts: bool = True):
        self.layer = ShiftLayer(config, settings)
        self.margin, self.shifts = float(margin), bool(shifts)

    def reset(self, seed: int | None = None) -> None:
        """Stateless; nothing to reset."""

    def learned_actions(self, geo: Geometry) -> np.ndarray:
        """Layer actions (B, N, 4) for a batched geometry: zero residual, rule shift."""
        return self._rule(self.layer.candidates(geo), geo.alive.shape)

    def _rule(self, cand: dict, shape: tuple[int, int]) -> np.ndarray:
        """Layer actions (B, N, 4) from the layer's candidates: the shift rule alone."""
        gain = cand["t_vacancy"] - cand["t_own"] - cand["t_shift"] - self.margin
        pays = cand["eligible"] & (cand["surplus"] >= 0) & (gain > 0) & self.shifts
        out = np.zeros(shape + (4,))
        out[..., 3] = np.where(pays, 1.0, -1.0)
        return out

    def act(self, observations, env) -> dict[str, np.ndarray]:
        """Env actions for the env's live agents."""
        agents = list(env.agents)
        if not agents:
            return {}
        geo = env.unwrapped.geometry.batched()
        cand = self.layer.candidates(geo)
        out = self.layer(geo, self._rule(cand, geo.alive.shape), cand)[0]
        return {a: out[k] for a, k in zip(agents, agent_indices(env, agents))}


__all__ = ["ScriptedRepairPolicy", "ScriptedShiftPolicy"]
