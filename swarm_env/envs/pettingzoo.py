"""PettingZoo environment of a quadrotor swarm under strikes (``swarm_v0``).

=====================  ==========================================================
Agents                 ``uav_1`` ... ``uav_N`` (N = rows x cols, default 36), numbered
                       row by row like the paper (``uav_26`` is "UAV No. 26")
Action space           ``Box(-1, 1, (3,))`` desired world acceleration (default), or
                       ``Box(-1, 1, (4,))`` normalised thrust and torques
Observation space      ``Box(-obs_clip, obs_clip, (55,))``, identical for every agent
State space            ``Box(-inf, inf, (15 N + 2 N + 8,))`` (620 for N = 36)
Parallel / AEC         ``parallel_env(**kwargs)`` / ``env(**kwargs)`` (``raw_env``: the
                       AEC env without the order-enforcing wrapper)
Arguments              every field of :class:`swarm_env.config.EnvConfig`, plus
                       ``strikes``, ``reward_weights``, ``quadrotor``,
                       ``attitude_gains`` and ``render_mode``
=====================  ==========================================================

A UAV that dies (struck, below the ground or out of the flight envelope: the cause is
``infos[agent]["death"]``) gets ``terminations = True`` with its last observation on the
step it dies, then leaves ``agents`` for good; its slot becomes a hole. The time limit
``max_cycles`` sets ``truncations = True`` for every agent still alive. See the docs' env
reference for the observation, action and reward tables.

Names follow PettingZoo's convention for parallel-native envs (its ``parallel_rps``
example): :class:`SwarmParallelEnv` is the ParallelEnv, :func:`raw_env` turns it into the
AEC API, :func:`env` adds the order-enforcing wrapper; ``swarm_env.swarm_v0`` is the
versioned module with the three of them.
"""

from __future__ import annotations

import warnings

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper
from pettingzoo.utils.wrappers import OrderEnforcingWrapper

from swarm_env.config import make_config
from swarm_env.envs.render import check_render_size
from swarm_env.sim.engine import DEATH_CAUSES, SwarmEngine
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.inputs import check_seed
from swarm_env.sim.observation import decode_state
from swarm_env.sim.reward import REWARD_TERMS
from swarm_env.validation import as_array


class SwarmParallelEnv(ParallelEnv, EzPickle):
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
        render_size = check_render_size(render_size)
        self._kwargs = dict(kwargs)
        self._build(make_config(**kwargs))
        self.render_mode = render_mode
        self.render_size = render_size
        self.possible_agents = [f"uav_{k + 1}" for k in range(self.config.num_uavs)]
        self._index = {a: k for k, a in enumerate(self.possible_agents)}
        clip = self.config.obs_clip
        self._observation_space = spaces.Box(-clip, clip, (self.engine.obs_dim,), np.float32)
        self._action_space = spaces.Box(-1.0, 1.0, (self.engine.act_dim,), np.float32)
        self.state_space = spaces.Box(-np.inf, np.inf, (self.engine.state_dim,), np.float32)
        self._window = None

    def _build(self, config) -> None:
        """Make the engine for ``config``; no episode is running afterwards."""
        self.engine = SwarmEngine(config, num_swarms=1)
        self.config = config
        self.agents: list[str] = []
        self._alive_set: set[str] = set()
        self._has_reset = False

    @property
    def max_cycles(self) -> int:
        """Episode length in control steps (time limit -> truncation).

        Assigning it (PettingZoo's ``parallel_api_test`` does) rebuilds the env's config
        and engine with the new episode length, so the random strikes, the state's time
        entry and ``config.max_cycles`` all follow it; the current episode ends: call
        ``reset()`` next. A bad value raises and changes nothing.
        """
        return self.config.max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int) -> None:
        kwargs = {**self._kwargs, "max_cycles": value}
        self._build(make_config(**kwargs))  # validates before anything changes
        self._kwargs = kwargs
        self._ezpickle_kwargs["max_cycles"] = value

    @property
    def geometry(self) -> Geometry:
        """Read-only live view of the swarm's geometry: arrays (N, ...) or (S, ...) with
        positions, slots, target shape, holes, links (see :mod:`swarm_env.sim.geometry`).
        Taken from the engine at each access: with the torch backend on a GPU the host
        arrays are copies, refreshed after each step."""
        return self.engine.geometry.swarm(0)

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
        self.engine.reset(seeds=check_seed(seed))
        self._has_reset = True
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
        and for actions that are not finite real arrays of the action space's shape
        (:meth:`check_action`).
        """
        if not self.agents:
            raise RuntimeError("the episode is over (no live agents); call reset()")
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict agent -> action, got "
                            f"{type(actions).__name__}")
        engine = self.engine
        batch = self.action_batch(actions)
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
        for a, k, d in zip(agents, live, died):
            if d:
                infos[a]["death"] = DEATH_CAUSES[result.cause[0, k]]
        self.agents = [] if truncated else [a for a, d in zip(agents, died) if not d]
        self._alive_set = set(self.agents)
        self._render_if_human()
        return observations, rewards, terminations, truncations, infos

    def action_batch(self, actions: dict, dim: int | None = None) -> np.ndarray:
        """Validated (1, N, dim) array from an action dict (see ``step``; ``dim``: the
        components of one action, default the env's ``act_dim``; an action layer's
        wrapper passes its own). ValueError naming the agent, nothing changed."""
        engine = self.engine
        dim = engine.act_dim if dim is None else dim
        batch = np.zeros((1, engine.num_uavs, dim))
        given = [(a, v) for a, v in actions.items() if v is not None]
        if not self._alive_set.issuperset(actions):
            for agent in actions:
                if agent not in self._alive_set:
                    self._check_agent(agent)
                    raise ValueError(f"action given for {agent}, which is dead")
        if not given:
            return batch
        try:  # the fast path: one array of real numbers of the right shape
            values = np.asarray([v for _, v in given])
        except (TypeError, ValueError, RuntimeError):
            values = None  # ragged, or tensors that need detaching: one by one below
        if values is None or values.dtype.kind not in "biuf" or \
                values.shape != (len(given), dim) or not np.isfinite(values).all():
            values = np.stack([check_agent_action(agent, action, dim)
                               for agent, action in given])
        batch[0, [self._index[a] for a, _ in given]] = values
        return batch

    def check_action(self, agent: str, action) -> np.ndarray:
        """``action`` of ``agent`` as a float array (act_dim,); ValueError naming the agent
        when it is not an array of finite real numbers of that shape."""
        return check_agent_action(agent, action, self.engine.act_dim)

    @staticmethod
    def _agent_info(slot: int, terms: list, metrics: dict, episode: dict | None) -> dict:
        """One agent's info: owned slot (1-based), weighted reward terms, shared metrics."""
        info = {"slot": slot + 1, "reward_terms": dict(zip(REWARD_TERMS, terms)),
                "metrics": metrics}
        if episode is not None:
            info["episode"] = episode
        return info

    def state(self) -> np.ndarray:
        """Global state vector for centralised critics (layout: the docs' state table)."""
        if not self._has_reset:
            raise RuntimeError("call reset() before state()")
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


def check_agent_action(agent: str, action, dim: int) -> np.ndarray:
    """``action`` of ``agent`` as a float array (dim,); ValueError naming the agent when it
    is not an array of finite real numbers of that shape (a tensor is taken detached:
    :func:`~swarm_env.validation.as_array`)."""
    try:
        arr = as_array(action)
    except (TypeError, ValueError, RuntimeError) as exc:
        raise ValueError(f"action for {agent} is not an array of numbers: {exc}") from None
    if arr.dtype.kind not in "biuf":
        raise ValueError(f"action for {agent} must be real numbers, got {action!r} "
                         f"(dtype {arr.dtype})")
    if arr.shape != (dim,):
        raise ValueError(f"action for {agent} must have shape ({dim},), got {arr.shape}")
    arr = arr.astype(float)
    if not np.isfinite(arr).all():
        raise ValueError(f"action for {agent} is not finite: {arr}")
    return arr


def agent_indices(env, agents) -> np.ndarray:
    """UAV indices (0-based, int64) of the agent names ``agents`` in a swarm_env env."""
    index = env.unwrapped._index
    return np.array([index[a] for a in agents], dtype=np.int64)


class SwarmAECEnv(parallel_to_aec_wrapper):
    """The AEC form of :class:`SwarmParallelEnv` (what :func:`raw_env` returns).

    PettingZoo's conversion collects the agents' actions and checks them only when the last
    agent of the cycle steps, and then keeps the bad action, so every later step raises
    too. This one checks each action at its agent's turn (``SwarmParallelEnv.check_action``)
    and does not store a rejected one: fix it and step again.
    """

    def step(self, action):
        """Check ``action`` of the current agent, then take PettingZoo's AEC step."""
        agent = self.agent_selection
        if action is not None and not (self.terminations.get(agent)
                                       or self.truncations.get(agent)):
            action = self.env.check_action(agent, action)
        super().step(action)


def parallel_env(**kwargs) -> SwarmParallelEnv:
    """The swarm environment as a PettingZoo ParallelEnv (keyword arguments: module doc)."""
    return SwarmParallelEnv(**kwargs)


def raw_env(**kwargs) -> SwarmAECEnv:
    """The swarm environment in PettingZoo's AEC API, without wrappers (PettingZoo's
    ``raw_env`` convention: the parallel env converted to AEC)."""
    return SwarmAECEnv(SwarmParallelEnv(**kwargs))


def env(**kwargs) -> OrderEnforcingWrapper:
    """The swarm environment in PettingZoo's AEC API with the order-enforcing wrapper
    (what ``pettingzoo.utils.parallel_to_aec`` gives, plus per-turn action checks)."""
    return OrderEnforcingWrapper(raw_env(**kwargs))


__all__ = ["SwarmAECEnv", "SwarmParallelEnv", "agent_indices", "env", "parallel_env",
           "raw_env"]
