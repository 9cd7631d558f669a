"""A native TorchRL ``EnvBase`` over the batched engine: B swarms, one agent group ``uav``.

Needs the ``marl`` extra (``pip install -e ".[marl]"``). Not TorchRL's PettingZoo wrapper
around ``parallel_env``: every step is one batched engine step for all B swarms, and the
tensors come from the engine's arrays without a Python loop over swarms or UAVs.

==============================  ===============  ========================================
Key                             Shape            Meaning
==============================  ===============  ========================================
``("uav", "observation")``      [B, N, obs_dim]  the ``parallel_env`` observation, float32;
                                                 zeros for a dead UAV
``("uav", "action")``           [B, N, act_dim]  the ``parallel_env`` action, in [-1, 1]
                                                 (or the action layer's learned action)
``("uav", "reward")``           [B, N, 1]        the UAV's reward; zero once it is dead
``("uav", "mask")``             [B, N]           True while the UAV is alive
``("uav", "terminated")``       [B, N, 1]        dead (struck, crashed, out of bounds)
``("uav", "truncated")``        [B, N, 1]        alive at the time limit
``("uav", "done")``             [B, N, 1]        terminated or truncated
``"state"``                     [B, state_dim]   ``parallel_env().state()``, float32
``"terminated"``                [B, 1]           no UAV of the swarm left
``"truncated"``                 [B, 1]           time limit ``max_cycles`` with UAVs alive
``"done"``                      [B, 1]           the swarm's episode is over
==============================  ===============  ========================================

Dead UAVs. A UAV that dies on a step reports, on that step, its reward for the step,
``terminated = done = True``, ``mask = False`` and a zero observation (its terminal value is
never bootstrapped, so the observation carries nothing); from then on until its swarm
resets it stays ``done`` and masked, with zero observation and zero reward, and its actions
are ignored. The swarm is done when the time limit is reached or no UAV is left; TorchRL's
collectors then reset that swarm alone (``"_reset"``), the others carry on untouched.

Seeding. ``set_seed(s)`` seeds the next reset: swarm ``b`` of a full reset gets ``s + b``
(the swarms of a partial reset take ``s, s + 1, ...`` in order); later resets draw from
each swarm's generator, so a seeded run is reproducible. With ``seeds`` (a list), episode
``k`` of the env, counted in reset order (the first full reset starts episodes 0..B-1),
gets ``seeds[k % len(seeds)]`` and ``set_seed`` restarts the list. With ``scenario`` (a
name of :mod:`swarm_env.scenarios`) each episode meets that scenario's strikes for its
seed (default seeds: :data:`~swarm_env.scenarios.EVAL_SEEDS`), exactly as
``run_scenario`` would play it.

Action layers. ``action_layer="residual"`` or ``"residual-detach"`` (with
``residual_scale``; :data:`~swarm_env.envs.residual.ACTION_LAYERS`) puts the residual
consensus layer of :mod:`swarm_env.envs.residual` between the learned action (3 or 4
components) and the engine, for all B x N UAVs at once, as ``ResidualVecEnv`` does for
SB3 (without its zeroing of passive attached UAVs: every live UAV reports normally);
``"shift"`` puts the shift layer of :mod:`swarm_env.envs.shift` there (4 components, and
its ``SHIFT_FEATURES`` appended to each observation), as ``ShiftVecEnv`` does for SB3;
the layer's ``penalty`` (the shift layer's ``residual_cost``) comes off the reward.
``"raw"`` (default): the learned action is the env's action.

Backends. With ``backend="torch"`` (and ``device``/``dtype``, :mod:`swarm_env.sim.backends`)
and the raw action layer, actions go to the engine as tensors and observations, state,
rewards and flags come back as the backend's own device tensors: nothing crosses to the
host but what the engine itself needs (strike scheduling). The other backends, and the
residual layers (numpy over the geometry), go through host arrays.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

try:
    import torch
    from tensordict import TensorDict, TensorDictBase
    from torchrl.data import Bounded, Categorical, Composite, Unbounded
    from torchrl.envs import EnvBase
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("swarm_env.envs.torchrl needs TorchRL: pip install -e '.[marl]' "
                      f"(missing: {exc.name})") from exc

from swarm_env.config import StrikeConfig, make_config
from swarm_env.envs.residual import build_action_layer, settings_for_action_layer
from swarm_env.scenarios import EVAL_SEEDS, get_scenario
from swarm_env.sim.engine import SwarmEngine, check_seed
from swarm_env.validation import FieldTypeError

GROUP = "uav"
"""The one agent group; its agents are ``uav_1`` .. ``uav_N``."""


def _env_config(scenario: str | None, kwargs: dict):
    """The engine config (checked) for plain kwargs or a scenario's kwargs."""
    if scenario is not None:
        if not isinstance(scenario, str):
            raise ValueError(f"scenario must be a scenario name, got {scenario!r}")
        kwargs = get_scenario(scenario).env_kwargs(EVAL_SEEDS[0], **kwargs)
    try:
        return make_config(**kwargs)
    except FieldTypeError:
        raise
    except TypeError as exc:  # unknown keyword: a ValueError too, like every bad field
        raise FieldTypeError(str(exc)) from None


class SwarmTorchRLEnv(EnvBase):
    """B swarms of N UAVs as one TorchRL env with ``batch_size=[B]`` (module docstring).

    Arguments: every ``parallel_env`` keyword, plus ``num_swarms`` (B), ``scenario`` (a
    name of :mod:`swarm_env.scenarios`), ``seeds`` (episode seeds, a list), ``seed`` (for
    :meth:`set_seed`), ``device`` (where the tensors live, and with ``backend="torch"``
    the engine too; default: the torch backend's device, else the CPU), ``action_layer``,
    ``residual_scale`` and ``shift_settings`` (ShiftSettings fields of the shift layer,
    a dict; module docstring).
    """

    batch_locked = True

    def __init__(self, num_swarms: int = 1, *, scenario: str | None = None,
                 seeds: Sequence[int] | None = None, seed: int | None = None,
                 device: str | torch.device | None = None, action_layer: str = "raw",
                 residual_scale: float = 0.0, shift_settings: dict | None = None, **kwargs):
        if kwargs.get("backend") == "torch" and device is not None:
            kwargs["device"] = device  # one device for the engine and the tensors
        self.config = _env_config(scenario, kwargs)
        settings = settings_for_action_layer(action_layer, residual_scale, shift_settings)
        self.action_layer = action_layer
        self.layer = build_action_layer(self.config, settings)
        self._cand = None  # the layer's candidates of the geometry last observed
        self.scenario = scenario
        self._overrides = dict(kwargs)
        if seeds is None and scenario is not None:
            seeds = EVAL_SEEDS
        if seeds is not None:
            if isinstance(seeds, (str, bytes, int)) or not hasattr(seeds, "__len__") \
                    or len(seeds) == 0:
                raise ValueError(f"seeds must be a non-empty list of integers, got {seeds!r}")
            seeds = [check_seed(s, f"seeds[{k}]") for k, s in enumerate(seeds)]
            if None in seeds:
                raise ValueError(f"seeds must be integers, got {seeds!r}")
        self.seeds = None if seeds is None else tuple(seeds)
        self.engine = SwarmEngine(self.config, num_swarms)  # ValueError naming num_swarms
        B, N = self.num_swarms, self.num_uavs = self.engine.num_swarms, self.engine.num_uavs
        self._native = self.engine.backend.name == "torch" and self.layer is None
        if device is None:
            device = self.engine.backend.device if self._native else "cpu"
        super().__init__(device=device, batch_size=torch.Size([B]))
        self.agent_names = [f"uav_{k + 1}" for k in range(N)]
        self.group_map = {GROUP: list(self.agent_names)}
        self._pending_seed: int | None = None
        self._cursor = 0  # episodes started, for ``seeds``
        self._strike_cache: dict[int, StrikeConfig] = {}  # seed -> the scenario's strikes
        self.episode_seeds: list[int | None] = [None] * B
        self.last_episode_metrics: list[dict | None] = [None] * B
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        B, N, e = self.num_swarms, self.num_uavs, self.engine
        act_dim = e.act_dim if self.layer is None else self.layer.action_dim
        extra = 0 if self.layer is None else self.layer.num_features
        dev, clip = self.device, float(self.config.obs_clip)
        if extra:  # the shift layer's features lie in [-10, 10]
            clip = max(clip, 10.0)
        agents, swarm = (B, N), (B,)

        def flag(shape):
            return Categorical(2, shape=torch.Size(shape), dtype=torch.bool, device=dev)

        def dones(shape):
            return {k: flag((*shape, 1)) for k in ("done", "terminated", "truncated")}

        self.full_observation_spec = Composite(
            {GROUP: Composite(
                observation=Bounded(-clip, clip, shape=(*agents, e.obs_dim + extra),
                                    dtype=torch.float32, device=dev),
                mask=flag(agents), shape=agents, device=dev),
             "state": Unbounded(shape=(B, e.state_dim), dtype=torch.float32, device=dev)},
            shape=swarm, device=dev)
        self.full_action_spec = Composite(
            {GROUP: Composite(action=Bounded(-1.0, 1.0, shape=(*agents, act_dim),
                                             dtype=torch.float32, device=dev),
                              shape=agents, device=dev)},
            shape=swarm, device=dev)
        self.full_reward_spec = Composite(
            {GROUP: Composite(reward=Unbounded(shape=(*agents, 1), dtype=torch.float32, device=dev),
                              shape=agents, device=dev)}, shape=swarm, device=dev)
        self.full_done_spec = Composite(
            {**dones(swarm), GROUP: Composite(dones(agents), shape=agents, device=dev)},
            shape=swarm, device=dev)

    # --------------------------------------------------------------- episodes
    def _set_seed(self, seed: int | None) -> None:
        """Seed the next reset (module docstring); with ``seeds``, restart the list."""
        seed = check_seed(seed)
        if seed is not None and seed + self.num_swarms - 1 > 2 ** 63 - 1:
            raise ValueError(f"seed {seed} + {self.num_swarms - 1} swarms is too large")
        self._pending_seed = seed
        self._cursor = 0

    def _seeds_for(self, count: int) -> list[int | None]:
        if self.seeds is not None:
            picked = [self.seeds[(self._cursor + k) % len(self.seeds)] for k in range(count)]
            self._cursor += count
            return picked
        if self._pending_seed is not None:
            first, self._pending_seed = self._pending_seed, None
            return [first + k for k in range(count)]
        return [None] * count

    def _strikes_for(self, seed: int) -> StrikeConfig:
        """The scenario's strikes for ``seed`` (its own victims); the engine gives every
        swarm its own strike process, so two swarms on one seed share no strike state."""
        if seed not in self._strike_cache:
            kwargs = get_scenario(self.scenario).env_kwargs(seed, **self._overrides)
            self._strike_cache[seed] = make_config(**kwargs).strikes
        return self._strike_cache[seed]

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        engine = self.engine
        reset = None if tensordict is None else tensordict.get("_reset", None)
        if reset is None:
            idx = np.arange(self.num_swarms)
        else:
            idx = np.flatnonzero(reset.reshape(self.num_swarms, -1).any(-1).cpu().numpy())
        if idx.size:
            for b in idx[engine.steps[idx] > 0]:  # keep what the finished episodes measured
                self.last_episode_metrics[b] = engine.episode_metrics(int(b))
            seeds = self._seeds_for(idx.size)
            strikes = None if self.scenario is None else [self._strikes_for(s) for s in seeds]
            engine.reset(seeds=seeds, indices=idx, strikes=strikes)
            for b, s in zip(idx, seeds):
                self.episode_seeds[b] = s
        return self._observe()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get((GROUP, "action"))
        if self._native:  # torch backend: the tensor goes to the engine as it is
            backend = self.engine.backend
            result = self.engine.step(action.detach().to(backend.device, backend.dtype),
                                      host=False)
        else:
            actions = action.detach().cpu().numpy()
            penalty = 0.0
            if self.layer is not None:  # on the geometry (and candidates) last observed
                geo = self.engine.geometry
                penalty = self.layer.penalty(geo, actions)
                actions = self.layer(geo, actions, self._cand)
            result = self.engine.step(actions)
            return self._observe(torch.as_tensor(result.rewards - penalty))
        return self._observe(torch.as_tensor(result.rewards))

    def _engine_tensors(self):
        """Alive mask (B, N), observations, global state and step counts (B,) as tensors:
        the torch backend's own (no copy to the host), else views of the host arrays."""
        engine = self.engine
        if self._native:
            return (engine.backend.arrays.alive.clone(), engine.observations(host=False),
                    engine.global_state(host=False), engine.backend.clock_steps)
        obs = engine.observations()
        if self.layer is not None:
            self._cand = self.layer.candidates(engine.geometry)
            obs = self.layer.observe(engine.geometry, obs, self._cand)
        return (torch.from_numpy(engine.alive.copy()), torch.from_numpy(obs),
                torch.from_numpy(engine.global_state()), torch.from_numpy(engine.steps))

    def _observe(self, rewards: torch.Tensor | None = None) -> TensorDictBase:
        """Observations, state, mask and done flags of the current engine state (and the
        step's rewards (B, N))."""
        dev = self.device
        alive, obs, state, steps = (x.to(dev) for x in self._engine_tensors())
        obs = torch.where(alive.unsqueeze(-1), obs.to(torch.float32), 0.0)
        timeout = steps >= self.engine.max_cycles
        any_alive = alive.any(-1)
        dead = (~alive).unsqueeze(-1)
        late = (timeout[:, None] & alive).unsqueeze(-1)
        over = (~any_alive).unsqueeze(-1)
        out_of_time = (timeout & any_alive).unsqueeze(-1)
        group = {"observation": obs, "mask": alive,
                 "terminated": dead, "truncated": late, "done": dead | late}
        if rewards is not None:
            group["reward"] = rewards.to(dev, torch.float32).unsqueeze(-1)
        return TensorDict({GROUP: TensorDict(group, batch_size=alive.shape, device=dev),
                           "state": state.to(torch.float32),
                           "terminated": over, "truncated": out_of_time,
                           "done": over | out_of_time},
                          batch_size=self.batch_size, device=dev)

    # ----------------------------------------------------------------- extras
    @property
    def max_steps(self) -> int:
        """Episode length in control steps (the time limit)."""
        return self.config.max_cycles

    def episode_metrics(self, b: int) -> dict:
        """Episode metrics of swarm ``b`` so far (``SwarmEngine.episode_metrics``)."""
        return self.engine.episode_metrics(int(b))


__all__ = ["GROUP", "SwarmTorchRLEnv"]
