"""A native Stable-Baselines3 ``VecEnv`` over the batched engine: B swarms x N UAV slots.

=====================  ==========================================================
Slots                  ``num_envs = B * N``; slot ``k`` is UAV ``k % N + 1`` of swarm
                       ``k // N`` (``swarm_of_slot``, ``agent_of_slot``)
Action space           the ``parallel_env`` action space, identical for every slot
Observation space      the ``parallel_env`` observation space, identical for every slot
Arguments              every ``parallel_env`` keyword, plus ``num_swarms`` (B) and ``seed``
=====================  ==========================================================

Per-slot contract (parameter-shared training, one policy for every UAV):

- A UAV that dies on a step (struck, crashed or out of the flight envelope:
  ``infos[k]["death"]``) reports ``done`` on that step, once, with its last observation in
  ``infos[k]["terminal_observation"]`` and ``infos[k]["TimeLimit.truncated"] = False``. From
  the next step on its slot is *masked* until its swarm resets: zero observation, zero
  reward, ``done = False``, actions ignored (even non-finite ones).
- When a swarm's episode ends (time limit ``max_cycles``, or no UAV left), every slot whose
  UAV was alive at the start of that step reports ``done``, with ``terminal_observation``;
  ``TimeLimit.truncated`` is True for the UAVs that reached the time limit alive, so SB3
  bootstraps from their value instead of treating the time-out as a terminal state.
- The swarm resets on the same step (SB3 convention): the observation returned for each of
  its slots, done or masked, is the first observation of the new episode.
- Swarm statistics, once per swarm episode (not once per UAV): on the step a swarm's
  episode ends, the info of its lowest-numbered slot that is done on that step carries
  ``"episode"``: ``r`` (the swarm's total reward over the episode divided by N, i.e. the
  return of the average UAV), ``l`` (episode length in control steps), ``t`` (seconds since
  the env was made), ``swarm``, ``return_sum`` (total reward of all N UAVs) and ``metrics``
  (``SwarmEngine.episode_metrics``: hole-seconds, reconfiguration times, energy, ...).
  SB3 reads ``r`` and ``l`` of these entries for ``rollout/ep_rew_mean`` and
  ``rollout/ep_len_mean``, so no monitor wrapper is needed.

Wrappers. ``VecNormalize`` works as usual (it also normalises ``terminal_observation``; the
``episode`` entries stay in raw reward units, as a monitor's should). SB3's ``VecMonitor``
cannot know that slots belong to swarms: it treats every slot as an env, counts one episode
per UAV life (N per swarm episode) and overwrites the swarm entries above with per-slot
ones. Use :class:`SwarmVecMonitor` instead when a ``monitor.csv`` is wanted (one row per
swarm episode), or no monitor at all. ``get_attr``/``env_method`` address the slot
objects (:class:`SwarmSlot`: ``swarm``, ``agent``, ``alive``, ``episode_metrics()``, ...),
which fall back to the shared attributes of the vector env; ``set_attr`` sets a shared
attribute and needs all slots.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from typing import Any

import numpy as np
from gymnasium import spaces

try:
    from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
except ImportError as exc:  # pragma: no cover - depends on the install
    raise ImportError("swarm_env.envs.vec_env needs stable-baselines3: "
                      "pip install 'swarm-env[rl]'") from exc

from swarm_env.config import make_config
from swarm_env.envs.render import check_render_size
from swarm_env.sim.engine import DEATH_CAUSES, SwarmEngine
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.inputs import MAX_SEED, check_seed, real_array
from swarm_env.validation import as_array, scalar


class SwarmSlot:
    """What ``get_attr``/``env_method`` see at one index: UAV ``agent`` of swarm ``swarm``.

    Unknown attribute names fall back to the public attributes of the vector env.
    """

    def __init__(self, venv: SwarmVecEnv, index: int):
        self._venv = venv
        self.index = index
        self.swarm, k = divmod(index, venv.num_uavs)
        self.agent = f"uav_{k + 1}"
        self.uav = k

    @property
    def alive(self) -> bool:
        """Whether this slot's UAV is alive in the current episode."""
        return bool(self._venv.engine.alive[self.swarm, self.uav])

    @property
    def masked(self) -> bool:
        """Whether this slot is masked (its UAV was struck earlier in this episode)."""
        return bool(self._venv._masked[self.swarm, self.uav])

    def episode_metrics(self) -> dict:
        """Episode metrics of this slot's swarm so far (``SwarmEngine.episode_metrics``)."""
        return self._venv.engine.episode_metrics(self.swarm)

    def step_metrics(self) -> dict:
        """Last step's metrics of this slot's swarm (``SwarmEngine.step_metrics``)."""
        return self._venv.engine.step_metrics(self.swarm)

    def state(self) -> np.ndarray:
        """Global state of this slot's swarm (``parallel_env().state()`` layout)."""
        return self._venv.engine.global_state()[self.swarm]

    def render(self) -> np.ndarray:
        """RGB top view (H, W, 3) uint8 of this slot's swarm."""
        return self._venv.swarm_image(self.swarm)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self._venv, name)


class SwarmVecEnv(VecEnv):
    """B swarms of N UAVs as B * N parameter-shared SB3 env slots (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, num_swarms: int = 8, seed: int | None = None,
                 render_mode: str | None = None, render_size: int = 256, **kwargs):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        render_size = check_render_size(render_size)
        seed = check_seed(seed)
        self.config = make_config(**kwargs)
        self.engine = SwarmEngine(self.config, num_swarms)
        self.num_swarms = B = self.engine.num_swarms
        self.num_uavs = N = self.engine.num_uavs
        self.render_mode = render_mode
        self.render_size = render_size
        clip = self.config.obs_clip
        observation_space = spaces.Box(-clip, clip, (self.engine.obs_dim,), np.float32)
        action_space = spaces.Box(-1.0, 1.0, (self.engine.act_dim,), np.float32)
        self.swarm_of_slot = np.repeat(np.arange(B), N)
        self.agent_of_slot = [f"uav_{k + 1}" for k in range(N)] * B
        self._masked = np.zeros((B, N), dtype=bool)
        self._returns = np.zeros(B)
        self._actions: np.ndarray | None = None
        self._swarm_seeds: list[int | None] = [None] * B
        self._t_start = time.time()
        self._started = False
        super().__init__(B * N, observation_space, action_space)
        if seed is not None:
            self.seed(int(seed))

    @property
    def geometry(self) -> Geometry:
        """Read-only live view of every swarm's geometry, arrays (B, ...) (see
        :mod:`swarm_env.sim.geometry`); what action layers and monitors read."""
        return self.engine.geometry

    # ------------------------------------------------------------------ core API
    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed the next ``reset()``: swarm ``b`` gets ``seed + b``; returns each slot's seed.

        As in SB3, the seeds take effect at the next ``reset()``; auto-resets during
        ``step`` keep drawing from each swarm's generator, so a seeded run is reproducible.
        """
        if seed is None:
            seed = int(np.random.default_rng().integers(np.iinfo(np.uint32).max))
        seed = check_seed(seed)
        if seed + self.num_swarms - 1 > MAX_SEED:
            raise ValueError(f"seed {seed} + {self.num_swarms - 1} swarms exceeds {MAX_SEED}")
        self._swarm_seeds = [seed + b for b in range(self.num_swarms)]
        return [self._swarm_seeds[b] for b in self.swarm_of_slot]

    def reset(self) -> np.ndarray:
        """Start new episodes in every swarm; observations (B * N, obs_dim) float32.

        Seeds from :meth:`seed` apply once; ``set_options`` values are not used (the env
        has no reset options, like ``parallel_env``).
        """
        self.engine.reset(seeds=self._swarm_seeds)
        self._swarm_seeds = [None] * self.num_swarms
        self._reset_options()
        self._masked[:] = False
        self._returns[:] = 0.0
        self._actions = None
        self._started = True
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self.engine.observations().reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions (B * N, act_dim) (or (B, N, act_dim)) for ``step_wait``."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = real_array(actions)
        dim = self.engine.act_dim
        if a.shape not in ((self.num_envs, dim), (self.num_swarms, self.num_uavs, dim)):
            raise ValueError(f"actions must have shape ({self.num_envs}, {dim}) (one row per "
                             f"slot), got {a.shape}")
        self._actions = a.reshape(self.num_swarms, self.num_uavs, dim)

    def step_wait(self):
        """Step every swarm; (obs, rewards, dones, infos) per slot (module docstring)."""
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async(actions)")
        engine = self.engine
        actions, self._actions = self._actions, None
        was_live = ~self._masked
        result = engine.step(actions)  # raises, changing nothing, on bad actions
        obs = engine.observations()
        rewards = result.rewards.astype(np.float32)
        self._returns += result.rewards.sum(axis=-1)
        ended = np.flatnonzero(result.done)
        done = result.died.copy()
        done[ended] |= was_live[ended]
        infos = [{} for _ in range(self.num_envs)]
        for flat in np.flatnonzero(done):
            b, i = divmod(flat, self.num_uavs)
            infos[flat] = {
                "terminal_observation": obs[b, i].copy(),
                "TimeLimit.truncated": bool(result.truncated[b] and not result.died[b, i]),
            }
            if result.died[b, i]:
                infos[flat]["death"] = DEATH_CAUSES[result.cause[b, i]]
        for b in ended:
            first = b * self.num_uavs + int(np.argmax(done[b]))
            infos[first]["episode"] = self._episode_info(b, int(engine.steps[b]))
        self._masked |= result.died
        obs[self._masked] = 0.0
        if ended.size:
            engine.reset(indices=ended)
            self._masked[ended] = False
            self._returns[ended] = 0.0
            obs[ended] = engine.observations(ended)
        return (obs.reshape(self.num_envs, -1), rewards.reshape(-1), done.reshape(-1), infos)

    def _episode_info(self, b: int, length: int) -> dict:
        total = float(self._returns[b])
        return {"r": total / self.num_uavs, "l": length,
                "t": round(time.time() - self._t_start, 6), "swarm": int(b),
                "return_sum": total, "metrics": self.engine.episode_metrics(b)}

    def close(self) -> None:
        """Nothing to release (no subprocesses, no window)."""

    # ---------------------------------------------------- attributes and methods
    def _slot(self, index: int) -> SwarmSlot:
        return SwarmSlot(self, index)

    def _slot_indices(self, indices) -> list[int]:
        """``indices`` (None, an int or a 1-D sequence of ints) as a list of slot numbers;
        ValueError naming ``indices`` otherwise or when one is out of range."""
        if indices is None:
            return list(range(self.num_envs))
        rule = "None, an int or a 1-D sequence of ints"
        if isinstance(indices, (str, bytes)) or isinstance(scalar(indices), (bool, np.bool_)):
            raise ValueError(f"indices must be {rule}, got {indices!r}")
        try:
            idx = np.atleast_1d(as_array(list(indices) if isinstance(indices, Iterable)
                                         and not hasattr(indices, "ndim") else indices))
        except (TypeError, ValueError, RuntimeError):
            raise ValueError(f"indices must be {rule}, got {indices!r}") from None
        if idx.ndim != 1 or (idx.size and idx.dtype.kind not in "iu"):
            raise ValueError(f"indices must be {rule}, got {indices!r}")
        out = [int(k) for k in idx]
        bad = [k for k in out if not 0 <= k < self.num_envs]
        if bad:
            raise ValueError(f"indices must be slot indices in 0..{self.num_envs - 1}, "
                             f"got {bad}")
        return out

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        """``attr_name`` of each slot (:class:`SwarmSlot`, falling back to shared attributes)."""
        return [getattr(self._slot(k), attr_name) for k in self._slot_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        """Set a shared attribute of the vector env; all slots share it, so ``indices``
        must be None or cover every slot (ValueError otherwise)."""
        chosen = self._slot_indices(indices)
        if len(set(chosen)) != self.num_envs:
            raise ValueError(f"{attr_name!r} is shared by all {self.num_envs} slots of the "
                             "batched engine; set it for all indices (indices=None)")
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None,
                   **method_kwargs) -> list[Any]:
        """Call ``method_name`` of each slot (:class:`SwarmSlot`) in ``indices``."""
        return [getattr(self._slot(k), method_name)(*method_args, **method_kwargs)
                for k in self._slot_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices=None) -> list[bool]:
        """No slot is wrapped in a gymnasium wrapper (the engine is not a gym.Env)."""
        return [False] * len(self._slot_indices(indices))

    # ------------------------------------------------------------------ rendering
    def swarm_image(self, b: int) -> np.ndarray:
        """RGB top view (render_size, render_size, 3) uint8 of swarm ``b``."""
        from swarm_env.envs.render import render_swarm
        return render_swarm(self.engine, int(b), self.render_size)

    def get_images(self) -> list[np.ndarray]:
        """One frame per *swarm* (not per slot: all N slots of a swarm share a picture)."""
        return [self.swarm_image(b) for b in range(self.num_swarms)]


class SwarmVecMonitor(VecEnvWrapper):
    """Monitor for :class:`SwarmVecEnv`: one record per *swarm* episode, optional CSV.

    Stock ``VecMonitor`` counts one episode per slot (per UAV life, N per swarm episode);
    this wrapper passes the env's swarm ``episode`` entries through unchanged and, with
    ``filename``, writes them as rows of an SB3 ``monitor.csv`` (``r``, ``l``, ``t`` plus
    ``info_keywords`` taken from the episode's ``metrics``).
    """

    def __init__(self, venv: VecEnv, filename: str | None = None,
                 info_keywords: tuple[str, ...] = ()):
        from stable_baselines3.common.monitor import ResultsWriter
        VecEnvWrapper.__init__(self, venv)
        self.episode_count = 0
        self.info_keywords = tuple(info_keywords)
        self.results_writer = None
        if filename:
            self.results_writer = ResultsWriter(
                filename, header={"t_start": time.time(), "env_id": "swarm_env.SwarmVecEnv"},
                extra_keys=self.info_keywords)

    def reset(self) -> np.ndarray:
        """Reset the wrapped env."""
        return self.venv.reset()

    def step_wait(self):
        """Step the wrapped env; count and log its swarm episodes."""
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:
            episode = info.get("episode")
            if episode is None:
                continue
            self.episode_count += 1
            if self.results_writer:
                row = {"r": episode["r"], "l": episode["l"], "t": episode["t"]}
                row.update({key: episode["metrics"][key] for key in self.info_keywords})
                self.results_writer.write_row(row)
        return obs, rewards, dones, infos

    def close(self) -> None:
        """Close the CSV file and the wrapped env."""
        if self.results_writer:
            self.results_writer.close()
        self.venv.close()


__all__ = ["SwarmSlot", "SwarmVecEnv", "SwarmVecMonitor"]
