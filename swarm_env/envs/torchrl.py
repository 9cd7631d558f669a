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
``("uav", "info", <term>)``     [B, N]           the UAV's weighted reward terms of the
                                                 step (``REWARD_TERMS``; they sum to its
                                                 reward before a layer's cost)
``("uav", "neighbours")``       [B, N, 4, 8]     with ``neighbour_sets`` (local information
                                                 only): the four heard-neighbour messages
                                                 (flag, position, velocity, age: the
                                                 observation's ``heard_*`` blocks, which
                                                 then leave ``observation``), a set for a
                                                 graph network over the heard links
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

Learners. ``learners="uav"`` (default): the agents are the N UAVs, as above.
``learners="repair"`` with ``team_size=K``: the agents are K repair roles per swarm
(group ``repair``, ``repair_1`` .. ``repair_K``, :class:`swarm_env.envs.roles.RepairRoles`):
a surplus UAV holds a role from its strike until it has settled on a target slot, and only
the role holders' learned actions reach the layer (everyone else gets a zero learned
action: through the residual layer, the formation law alone). A role's observation and
reward are its UAV's; an idle role has ``mask = False``, zero observation and reward and
is ``done``; a role's trajectory is ``terminated`` on every step its holder changes (the
UAV settled or died, or a new one took it), so no advantage runs from one UAV's flight
into another's. Under local information a UAV holds a role while it is surplus or
believes itself so (``roles.candidates_of(charged=True)``: its return is charged from
its strike on, and for the hole a wrong belief makes it open), but a holder's action
takes effect only once the UAV *believes* itself surplus (the residual layer detaches by
beliefs, ``observation_modes``), so no action can use news that has not reached its UAV.
``stop_when_restored``: a swarm's episode ends (``terminated``) on the step every UAV has
settled on a target slot, no hole is left and no strike is pending.
Finished episodes' metrics land in ``last_episode_metrics[b]`` on the step they end, and
in the queue ``finished_episodes`` (a training callback reads it).

Seeding. ``set_seed(s)`` seeds the next reset: swarm ``b`` of a full reset gets ``s + b``
(the swarms of a partial reset take ``s, s + 1, ...`` in order); later resets draw from
each swarm's generator, so a seeded run is reproducible. With ``seeds`` (a list), episode
``k`` of the env, counted in reset order (the first full reset starts episodes 0..B-1),
gets ``seeds[k % len(seeds)]`` and ``set_seed`` restarts the list. With ``scenario`` (a
name of :mod:`swarm_env.scenarios`) each episode meets that scenario's strikes for its
seed (default seeds: :data:`~swarm_env.scenarios.EVAL_SEEDS`), exactly as
``run_scenario`` would play it; a *training* scenario
(:data:`~swarm_env.scenarios.TRAINING_SCENARIOS`) draws each episode's seed from
:data:`~swarm_env.scenarios.TRAIN_SEEDS` with a generator ``set_seed`` seeds.

Action layers. ``action_layer`` (a name of :data:`~swarm_env.envs.layers.LAYERS`, default
``"raw"``: the learned action is the env's action) with ``layer_settings`` (a dict of the
layer's settings fields; the registry's defaults where absent) puts that layer of
:mod:`swarm_env.envs.layers` between the learned action and the engine, for all B x N UAVs
at once: ``("uav", "action")`` has the layer's components, each observation gets the
layer's features appended, and the layer's ``penalty`` comes off the reward, as
``LayerVecEnv`` does for SB3 (without its zeroing of passive UAVs: every live UAV reports
normally). Learned actions are checked first (real numbers, finite for every alive UAV, the
right shape: a ValueError naming the agent, nothing changed). ``residual_scale`` and
``shift_settings`` are accepted as the older spellings of layer settings (BenchMARL
configs saved before the registry).

Backends. With ``backend="torch"`` (and ``device``/``dtype``, :mod:`swarm_env.sim.backends`)
and an identity layer (``raw``), actions go to the engine as tensors and observations, state,
rewards and flags come back as the backend's own device tensors: nothing crosses to the
host but what the engine itself needs (strike scheduling). The other backends, and the
other layers (numpy over the geometry), go through host arrays.
"""

from __future__ import annotations

from collections import deque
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
from swarm_env.envs.layers.base import learned_array
from swarm_env.envs.layers.registry import layer_settings as settings_of_layer
from swarm_env.envs.layers.registry import make_layer
from swarm_env.envs.roles import candidates_of, make_learners, unsettled_uavs
from swarm_env.scenarios import EVAL_SEEDS, TRAIN_SEEDS, get_scenario, is_training
from swarm_env.sim.engine import SwarmEngine
from swarm_env.sim.inputs import check_seed
from swarm_env.sim.local_observation import HEARD, HEARD_DIRECTIONS, MESSAGE_DIM, split_heard
from swarm_env.sim.reward import REWARD_TERMS
from swarm_env.validation import FieldTypeError

GROUP = "uav"
"""The agent group of ``learners="uav"``: ``uav_1`` .. ``uav_N`` (``"repair"``: ``repair``)."""
FINISHED_KEPT = 1000
"""Finished episodes' metrics :attr:`SwarmTorchRLEnv.finished_episodes` keeps (the oldest
go first): a training callback reads and clears them."""
HEARD_DIM = HEARD.stop - HEARD.start
_REAL_DTYPES = (torch.bool, torch.uint8, torch.int8, torch.int16, torch.int32, torch.int64,
                torch.float16, torch.bfloat16, torch.float32, torch.float64)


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
    name of :mod:`swarm_env.scenarios`, a training distribution included), ``seeds``
    (episode seeds, a list), ``seed`` (for :meth:`set_seed`), ``device`` (where the tensors
    live, and with ``backend="torch"`` the engine too; default: the torch backend's device,
    else the CPU), ``action_layer`` and ``layer_settings``, ``learners`` and ``team_size``,
    ``stop_when_restored``, ``neighbour_sets`` (module docstring).
    """

    batch_locked = True

    def __init__(self, num_swarms: int = 1, *, scenario: str | None = None,
                 seeds: Sequence[int] | None = None, seed: int | None = None,
                 device: str | torch.device | None = None, action_layer: str = "raw",
                 layer_settings: dict | None = None, learners: str = "uav",
                 team_size: int | None = None, stop_when_restored: bool = False,
                 neighbour_sets: bool = False, **kwargs):
        if kwargs.get("backend") == "torch" and device is not None:
            kwargs["device"] = device  # one device for the engine and the tensors
        legacy = {k: kwargs.pop(k) for k in ("residual_scale", "shift_settings") if k in kwargs}
        settings = settings_of_layer(action_layer, layer_settings, owner="SwarmTorchRLEnv",
                                     **legacy)
        if not isinstance(stop_when_restored, bool):
            raise ValueError(f"stop_when_restored must be True or False, got "
                             f"{stop_when_restored!r}")
        if not isinstance(neighbour_sets, bool):
            raise ValueError(f"neighbour_sets must be True or False, got {neighbour_sets!r}")
        self.config = _env_config(scenario, kwargs)
        if neighbour_sets and self.config.observation != "local":
            raise ValueError("neighbour_sets needs observation='local' (the heard "
                             f"neighbours' messages), got observation="
                             f"{self.config.observation!r}")
        self.neighbour_sets = neighbour_sets
        self.action_layer = action_layer
        self.layer = make_layer(self.config, settings)
        self._cand = None  # the layer's candidates of the geometry last observed
        self.scenario = scenario
        self.stop_when_restored = stop_when_restored
        self._overrides = dict(kwargs)
        self._train_rng = None  # a training scenario's seed stream (set_seed seeds it)
        if seeds is None and scenario is not None and not is_training(scenario):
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
        self.learners = make_learners(learners, B, N, team_size,
                                      self.config.formation_velocity,
                                      candidates_of(self.config, charged=True))
        self.group = self.learners.group
        self._native = self.engine.backend.name == "torch" and self.layer.identity \
            and learners == "uav"
        if device is None:
            device = self.engine.backend.device if self._native else "cpu"
        super().__init__(device=device, batch_size=torch.Size([B]))
        self.agent_names = list(self.learners.agent_names)
        self.group_map = {self.group: list(self.agent_names)}
        self._pending_seed: int | None = None
        self._cursor = 0  # episodes started, for ``seeds``
        self._strike_cache: dict[int, StrikeConfig] = {}  # seed -> the scenario's strikes
        self.episode_seeds: list[int | None] = [None] * B
        self.last_episode_metrics: list[dict | None] = [None] * B
        self.finished_episodes: deque[dict] = deque(maxlen=FINISHED_KEPT)
        self._make_specs()
        if seed is not None:
            self.set_seed(seed)

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        B, K, e, group = self.num_swarms, self.learners.size, self.engine, self.group
        act_dim, extra = self.layer.action_dim, self.layer.num_features
        dev, clip = self.device, float(self.config.obs_clip)
        if extra:  # one bound for the env's entries and the layer's features
            clip = max(clip, float(self.layer.feature_bound))
        agents, swarm = (B, K), (B,)

        def flag(shape):
            return Categorical(2, shape=torch.Size(shape), dtype=torch.bool, device=dev)

        def dones(shape):
            return {k: flag((*shape, 1)) for k in ("done", "terminated", "truncated")}

        def real(shape):
            return Unbounded(shape=shape, dtype=torch.float32, device=dev)

        def box(shape):
            return Bounded(-clip, clip, shape=shape, dtype=torch.float32, device=dev)

        info = Composite({name: real(agents) for name in REWARD_TERMS}, shape=agents,
                         device=dev)
        inputs = {"observation": box((*agents, e.obs_dim + extra))}
        if self.neighbour_sets:  # the heard blocks as a set of messages
            inputs = {"observation": box((*agents, e.obs_dim + extra - HEARD_DIM)),
                      "neighbours": box((*agents, len(HEARD_DIRECTIONS), MESSAGE_DIM))}
        self.full_observation_spec = Composite(
            {group: Composite(**inputs, mask=flag(agents), info=info, shape=agents,
                              device=dev),
             "state": real((B, e.state_dim))},
            shape=swarm, device=dev)
        self.full_action_spec = Composite(
            {group: Composite(action=Bounded(-1.0, 1.0, shape=(*agents, act_dim),
                                             dtype=torch.float32, device=dev),
                              shape=agents, device=dev)},
            shape=swarm, device=dev)
        self.full_reward_spec = Composite(
            {group: Composite(reward=real((*agents, 1)), shape=agents, device=dev)},
            shape=swarm, device=dev)
        self.full_done_spec = Composite(
            {**dones(swarm), group: Composite(dones(agents), shape=agents, device=dev)},
            shape=swarm, device=dev)

    # --------------------------------------------------------------- episodes
    def _set_seed(self, seed: int | None) -> None:
        """Seed the next reset (module docstring); with ``seeds``, restart the list."""
        seed = check_seed(seed)
        if seed is not None and seed + self.num_swarms - 1 > 2 ** 63 - 1:
            raise ValueError(f"seed {seed} + {self.num_swarms - 1} swarms is too large")
        self._pending_seed = seed
        self._cursor = 0
        if self.scenario is not None and is_training(self.scenario):
            self._train_rng = np.random.default_rng(seed)

    def _seeds_for(self, count: int) -> list[int | None]:
        if self.seeds is not None:
            picked = [self.seeds[(self._cursor + k) % len(self.seeds)] for k in range(count)]
            self._cursor += count
            return picked
        if self._train_rng is not None or (self.scenario is not None
                                           and is_training(self.scenario)):
            if self._train_rng is None:  # never seeded: fresh entropy, as Gymnasium does
                self._train_rng = np.random.default_rng()
            return [int(s) for s in self._train_rng.choice(TRAIN_SEEDS, size=count)]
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
            seeds = self._seeds_for(idx.size)
            strikes = None if self.scenario is None else [self._strikes_for(s) for s in seeds]
            engine.reset(seeds=seeds, indices=idx, strikes=strikes)
            self.learners.reset(idx, engine.geometry)
            for b, s in zip(idx, seeds):
                self.episode_seeds[b] = s
        return self._observe()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get((self.group, "action"))
        if self._native:  # torch backend: the tensor goes to the engine as it is
            if action.dtype not in _REAL_DTYPES:
                raise ValueError(f"actions must be real numbers, got a tensor of dtype "
                                 f"{action.dtype}")
            backend = self.engine.backend
            result = self.engine.step(action.detach().to(backend.device, backend.dtype),
                                      host=False)
            return self._observe(result.rewards, result.terms)
        layer, geo = self.layer, self.engine.geometry  # the geometry last observed
        view = self.learners
        learned = learned_array(action.detach().cpu().numpy())
        if learned.shape[1:] != (view.size, layer.action_dim):
            raise ValueError(f"actions must have shape ({self.num_swarms}, {view.size}, "
                             f"{layer.action_dim}), got {tuple(learned.shape)}")
        learned = layer.check(geo, view.scatter(learned, self.num_uavs))  # names the UAV
        penalty = layer.penalty(geo, learned)
        result = self.engine.step(layer(geo, learned, self._cand))
        terms = {name: view.gather(term) for name, term in result.terms.items()}
        rewards = view.gather(result.rewards - penalty)  # the roles held during the step
        before = view.update(self.engine.geometry)
        return self._observe(rewards, terms, before)

    def _engine_tensors(self):
        """Observations (B, N, D), global state and step counts (B,) as tensors: the
        torch backend's own (no copy to the host), else views of the host arrays."""
        engine = self.engine
        if self._native:
            return (engine.observations(host=False), engine.global_state(host=False),
                    engine.backend.clock_steps)
        obs = engine.observations()
        self._cand = self.layer.candidates(engine.geometry)
        obs = self.layer.observe(engine.geometry, obs, self._cand)
        return (torch.from_numpy(obs), torch.from_numpy(engine.global_state()),
                torch.from_numpy(engine.steps))

    def _restored(self) -> np.ndarray:
        """Swarms whose repair is complete (``stop_when_restored``): every UAV settled on a
        target slot of its own, no hole and no strike left, (B,) bool."""
        geo = self.engine.geometry
        unsettled = unsettled_uavs(geo, self.config.formation_velocity)
        return (~unsettled.any(-1) & ~geo.holes.any(-1)
                & ~np.isfinite(self.engine.next_strike_time) & (self.engine.steps > 0))

    def _observe(self, rewards=None, terms=None, before=None) -> TensorDictBase:
        """Observations, state, mask, info and done flags of the current engine state (and
        the step's agent rewards (B, K), reward terms and role table ``before`` it)."""
        dev, view, engine = self.device, self.learners, self.engine
        obs, state, steps = (x.to(dev) for x in self._engine_tensors())
        if self._native:
            active = cont = engine.backend.arrays.alive.clone().to(dev)
        else:
            active = torch.from_numpy(view.active())
            cont = active if before is None else torch.from_numpy(view.continuing(before))
            obs = torch.from_numpy(view.gather(obs.numpy()))
        obs = torch.where(active.unsqueeze(-1), obs.to(torch.float32), 0.0)
        inputs = {"observation": obs}
        if self.neighbour_sets:
            own, heard = split_heard(obs.cpu().numpy())
            inputs = {"observation": torch.from_numpy(own).to(dev),
                      "neighbours": torch.from_numpy(heard).to(dev)}
        timeout = steps.to(dev) >= engine.max_cycles
        over = ~torch.as_tensor(engine.alive.any(-1), device=dev)
        if self.stop_when_restored:
            over |= torch.as_tensor(self._restored(), device=dev)
        ended = (~cont | over[:, None]).unsqueeze(-1)  # an agent's trajectory ends
        late = (timeout[:, None] & cont & ~over[:, None]).unsqueeze(-1)
        group = {**inputs, "mask": active,
                 "terminated": ended, "truncated": late, "done": ended | late}
        if rewards is not None:
            group["reward"] = torch.as_tensor(rewards, device=dev).to(torch.float32)[..., None]
            group["info"] = TensorDict(
                {k: torch.as_tensor(v, device=dev).to(torch.float32) for k, v in terms.items()},
                batch_size=active.shape, device=dev)
        else:
            group["info"] = TensorDict({k: torch.zeros(active.shape, device=dev)
                                        for k in REWARD_TERMS},
                                       batch_size=active.shape, device=dev)
        done = (over | timeout)
        for b in np.flatnonzero(done.cpu().numpy()):  # the finished episodes' metrics
            self.last_episode_metrics[b] = engine.episode_metrics(int(b))
            self.finished_episodes.append(self.last_episode_metrics[b])
        return TensorDict({self.group: TensorDict(group, batch_size=active.shape, device=dev),
                           "state": state.to(torch.float32),
                           "terminated": over.unsqueeze(-1),
                           "truncated": (timeout & ~over).unsqueeze(-1),
                           "done": done.unsqueeze(-1)},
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
