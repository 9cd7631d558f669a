"""PettingZoo environment of a quadrotor swarm under strikes (``swarm_v0``).

=====================  ==========================================================
Agents                 ``uav_1`` ... ``uav_N`` (N = rows x cols, default 36), numbered
                       row by row like the paper (``uav_26`` is "UAV No. 26")
Action space           ``Box(-1, 1, (3,))`` desired world acceleration (default), or
                       ``Box(-1, 1, (4,))`` normalised thrust and torques
Observation space      ``Box(-obs_clip, obs_clip, (55,))``, identical for every agent
State space            ``Box(-inf, inf, (15 N + 2 N + 8,))`` (620 for N = 36)
Parallel / AEC         ``parallel_env(**kwargs)`` / ``env(**kwargs)``
Arguments              every field of :class:`swarm_env.config.EnvConfig`, plus
                       ``strikes``, ``reward_weights``, ``quadrotor``,
                       ``attitude_gains`` and ``render_mode``
=====================  ==========================================================

A struck UAV gets ``terminations = True`` with its last observation on the step it dies,
then leaves ``agents`` for good; its slot becomes a hole. The time limit ``max_cycles``
sets ``truncations = True`` for every agent still alive. See the README for the
observation, action and reward tables.
"""

from __future__ import annotations

import warnings

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv
from pettingzoo.utils import conversions

from swarm_env.config import make_config
from swarm_env.sim.engine import SwarmEngine
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.observation import decode_state
from swarm_env.sim.reward import REWARD_TERMS


class raw_env(ParallelEnv, EzPickle):  # noqa: N801 - PettingZoo's naming convention
    """The swarm ParallelEnv; ``parallel_env()`` returns one of these."""

    metadata = {
        "name": "swarm_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(self, render_mode: str | None = None, render_size: int = 512, **kwargs):
        EzPickle.__init__(self, render_mode=render_mode, render_size=render_size, **kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        if not isinstance(render_size, int) or render_size < 64:
            raise ValueError(f"render_size must be an integer >= 64, got {render_size!r}")
        self.config = make_config(**kwargs)
        self.engine = SwarmEngine(self.config, num_swarms=1)
        self._geometry = self.engine.geometry.swarm(0)  # views: they follow the engine
        self.render_mode = render_mode
        self.render_size = render_size
        self.possible_agents = [f"uav_{k + 1}" for k in range(self.config.num_uavs)]
        self._index = {a: k for k, a in enumerate(self.possible_agents)}
        clip = self.config.obs_clip
        self._observation_space = spaces.Box(-clip, clip, (self.engine.obs_dim,), np.float32)
        self._action_space = spaces.Box(-1.0, 1.0, (self.engine.act_dim,), np.float32)
        self.state_space = spaces.Box(-np.inf, np.inf, (self.engine.state_dim,), np.float32)
        self.agents: list[str] = []
        self._alive_set: set[str] = set()
        self._window = None

    # PettingZoo's parallel_api_test assigns ``env.max_cycles``; keep it in the engine.
    @property
    def max_cycles(self) -> int:
        """Episode length in control steps (time limit -> truncation)."""
        return self.engine.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        if not isinstance(value, (int, np.integer)) or value < 1:
            raise ValueError(f"max_cycles must be an integer >= 1, got {value!r}")
        self.engine.max_cycles = int(value)

    @property
    def geometry(self) -> Geometry:
        """Read-only live view of the swarm's geometry: arrays (N, ...) or (S, ...) with
        positions, slots, target shape, holes, links (see :mod:`swarm_env.sim.geometry`)."""
        return self._geometry

    def observation_space(self, agent: str) -> spaces.Box:
        """The (shared) observation space; the same object for every agent."""
        self._check_agent(agent)
        return self._observation_space

    def action_space(self, agent: str) -> spaces.Box:
        """The (shared) action space; the same object for every agent."""
        self._check_agent(agent)
        return self._action_space

    def _check_agent(self, agent: str) -> int:
        try:
            return self._index[agent]
        except (KeyError, TypeError):
            raise ValueError(f"unknown agent {agent!r}; agents are uav_1 .. "
                             f"uav_{len(self.possible_agents)}") from None

    # --------------------------------------------------------------- episode
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Start an episode; ``seed`` fixes initial scatter, disturbances and strikes.

        ``options`` is accepted for API compatibility and not used.
        """
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise ValueError(f"seed must be an integer or None, got {seed!r}")
        self.engine.reset(seeds=None if seed is None else int(seed))
        self.agents = list(self.possible_agents)
        self._alive_set = set(self.agents)
        obs = self.engine.observations()[0]
        observations = {a: obs[k] for k, a in enumerate(self.agents)}
        metrics = self.engine.step_metrics(0)
        slots = self.engine.slot_of[0].tolist()
        zeros = [0.0] * len(REWARD_TERMS)
        infos = {a: self._agent_info(slots[k], zeros, metrics, None)
                 for k, a in enumerate(self.agents)}
        self._render_if_human()
        return observations, infos

    def step(self, actions: dict):
        """Step all live agents; missing live agents hover (zero action).

        Raises ValueError, leaving the env unchanged, for actions of unknown or dead agents
        and for actions that are not finite arrays of the action space's shape.
        """
        if not self.agents:
            raise RuntimeError("the episode is over (no live agents); call reset()")
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict agent -> action, got "
                            f"{type(actions).__name__}")
        engine = self.engine
        batch = self._action_batch(actions)
        result = engine.step(batch)
        obs = engine.observations()[0]
        truncated = bool(result.truncated[0])
        metrics = engine.step_metrics(0)
        episode = None
        if truncated or not engine.alive[0].any():
            episode = engine.episode_metrics(0)
        agents, index = self.agents, self._index
        live = [index[a] for a in agents]
        reward_list = result.rewards[0].tolist()
        died_list = result.died[0].tolist()
        term_rows = list(zip(*[result.terms[name][0].tolist() for name in REWARD_TERMS]))
        slots = engine.slot_of[0].tolist()
        died = [died_list[k] for k in live]
        observations = dict(zip(agents, obs[live]))
        rewards = dict(zip(agents, [reward_list[k] for k in live]))
        terminations = dict(zip(agents, died))
        truncations = dict(zip(agents, [truncated and not d for d in died]))
        infos = {a: self._agent_info(slots[k], term_rows[k], metrics, episode)
                 for a, k in zip(agents, live)}
        self.agents = [] if truncated else [a for a, d in zip(agents, died) if not d]
        self._alive_set = set(self.agents)
        self._render_if_human()
        return observations, rewards, terminations, truncations, infos

    def _action_batch(self, actions: dict) -> np.ndarray:
        """Validated (1, N, act_dim) array from an action dict (see ``step``)."""
        engine = self.engine
        batch = np.zeros((1, engine.num_uavs, engine.act_dim))
        given = [(a, v) for a, v in actions.items() if v is not None]
        if not self._alive_set.issuperset(actions):
            for agent in actions:
                if agent not in self._alive_set:
                    self._check_agent(agent)
                    raise ValueError(f"action given for {agent}, which is dead")
        if not given:
            return batch
        try:
            values = np.asarray([v for _, v in given], dtype=float)
        except (TypeError, ValueError):
            values = None  # ragged or non-numeric: find the culprit below
        if values is None or values.shape != (len(given), engine.act_dim) or \
                not np.isfinite(values).all():
            for agent, action in given:
                arr = np.asarray(action, dtype=float)
                if arr.shape != (engine.act_dim,):
                    raise ValueError(f"action for {agent} must have shape "
                                     f"({engine.act_dim},), got {arr.shape}")
                if not np.isfinite(arr).all():
                    raise ValueError(f"action for {agent} is not finite: {arr}")
        batch[0, [self._index[a] for a, _ in given]] = values
        return batch

    @staticmethod
    def _agent_info(slot: int, terms: list, metrics: dict, episode: dict | None) -> dict:
        """One agent's info: owned slot (1-based), weighted reward terms, shared metrics."""
        info = {"slot": slot + 1, "reward_terms": dict(zip(REWARD_TERMS, terms)),
                "metrics": metrics}
        if episode is not None:
            info["episode"] = episode
        return info

    def state(self) -> np.ndarray:
        """Global state vector for centralised critics (layout: README, 'State')."""
        return self.engine.global_state()[0]

    def decode_state(self, state: np.ndarray) -> dict[str, np.ndarray]:
        """Split a ``state()`` vector into named SI arrays (see ``observation.decode_state``)."""
        cfg = self.config
        return decode_state(state, cfg.rows, cfg.cols, cfg.spacing, cfg.altitude)

    def episode_metrics(self) -> dict:
        """Metrics of the current episode so far (README, 'Metrics')."""
        return self.engine.episode_metrics(0)

    # ------------------------------------------------------------- rendering
    def render(self):
        """``rgb_array``: an (H, W, 3) uint8 top view; ``human``: show it, return None."""
        if self.render_mode is None:
            warnings.warn("render() called without render_mode; pass render_mode='rgb_array' "
                          "or 'human' to parallel_env()", stacklevel=2)
            return None
        from swarm_env.envs.render import render_swarm
        frame = render_swarm(self.engine, 0, self.render_size)
        if self.render_mode == "rgb_array":
            return frame
        self._show(frame)
        return None

    def _render_if_human(self) -> None:
        if self.render_mode == "human":
            from swarm_env.envs.render import render_swarm
            self._show(render_swarm(self.engine, 0, self.render_size))

    def _show(self, frame: np.ndarray) -> None:
        if self._window is None:
            from swarm_env.envs.render import HumanWindow
            self._window = HumanWindow(self.render_size, self.metadata["render_fps"])
        self._window.show(frame)

    def close(self) -> None:
        """Close the render window, if any."""
        if self._window is not None:
            self._window.close()
            self._window = None


def parallel_env(**kwargs) -> raw_env:
    """The swarm environment as a PettingZoo ParallelEnv (keyword arguments: module doc)."""
    return raw_env(**kwargs)


def env(**kwargs):
    """The swarm environment as an AEC env (``parallel_to_aec`` adds order enforcing)."""
    return conversions.parallel_to_aec(raw_env(**kwargs))
