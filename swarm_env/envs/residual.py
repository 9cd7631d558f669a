"""Residual control on the consensus formation law: the action layer for learned repair.

A learned policy rarely needs to learn how to fly in formation; it needs to learn the
repair. This layer (outside the env core) turns a learned action ``u`` into the env's
``acceleration`` action:

- a UAV **attached** to the formation gets the consensus law of eq. 13 plus a bounded
  residual: ``a = consensus + residual_scale * u`` (both in normalised action units);
- a **detached** UAV leaves the consensus graph (as CCC's repair UAVs do) and flies on
  ``u`` alone. Without detaching, the Laplacian pull grows with the distance from the slot
  and soon exceeds any bounded residual (docs/design.md, section 7). With
  ``detached_action="velocity"`` (default) ``u`` is a desired velocity relative to the
  formation, ``detached_speed`` m/s per unit horizontally and ``detached_climb`` m/s
  vertically, realised by a first-order velocity loop (time constant ``velocity_tau``);
  with ``"acceleration"`` it is the env's acceleration action itself. A velocity command
  makes "fly to the hole and stop there" a near-linear function of the observed hole
  vector, which PPO learns far faster than the second-order acceleration problem.

Who is detached: ``detach="auto"`` detaches the surplus UAVs (whose slot left the target
shape: the repair candidates) and, if ``detach_radius`` is set, any UAV farther than that
many spacings from its slot; ``detach="action"`` adds a fourth action component, detached
when > 0. ``detach_radius`` is off by default: in training it let UAVs that drifted off
their slot leave the consensus for good, since nothing pulled them back.

Batch-first over the engine's geometry arrays ``(B, N, ...)``; :func:`residual_parallel_env`
wraps a PettingZoo env for evaluation with the same layer.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from gymnasium import spaces
from pettingzoo.utils.wrappers import BaseParallelWrapper

from swarm_env.config import EnvConfig
from swarm_env.control.consensus import ConsensusGains, consensus_acceleration
from swarm_env.envs.pettingzoo import agent_indices, parallel_env
from swarm_env.sim import topology
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.links import member_links
from swarm_env.validation import PlainFields, check_choice, check_instance, check_real

DETACH_MODES = ("auto", "action")
DETACHED_ACTIONS = ("velocity", "acceleration")
ACTION_LAYERS = ("residual", "residual-detach", "shift", "raw")
"""Action layers a policy can be trained through (:func:`settings_for_action_layer`)."""
DEFAULT_ACTION_LAYER = "residual"
DEFAULT_TRAINED_RESIDUAL_SCALE = 0.0  # training default: attached UAVs fly the law alone


@dataclass(frozen=True)
class ResidualSettings(PlainFields):
    """How learned actions combine with the consensus law."""

    residual_scale: float = 0.25  # residual range of an attached UAV, fraction of the limits
    detach: str = "auto"  # "auto" or "action"
    detach_radius: float | None = None  # spacings from its slot beyond which UAVs detach
    detached_action: str = "velocity"  # "velocity" or "acceleration"
    detached_speed: float = 8.0  # m/s per unit action, horizontal, relative to the formation
    detached_climb: float = 5.0  # m/s per unit action, vertical
    velocity_tau: float = 0.5  # s, velocity-loop time constant of detached UAVs
    consensus: ConsensusGains = field(default_factory=ConsensusGains)

    def validate(self) -> ResidualSettings:
        """Check the settings; return self."""
        owner = "ResidualSettings"
        check_real(owner, "residual_scale", self.residual_scale, low=0.0, high=1.0)
        check_choice(owner, "detach", self.detach, DETACH_MODES)
        check_real(owner, "detach_radius", self.detach_radius, low=0, low_open=True,
                   optional=True)
        for name in ("detached_speed", "detached_climb", "velocity_tau"):
            check_real(owner, name, getattr(self, name), low=0, low_open=True)
        check_choice(owner, "detached_action", self.detached_action, DETACHED_ACTIONS)
        check_instance(owner, "consensus", self.consensus, ConsensusGains).validate()
        return self


def settings_for_action_layer(name: str, residual_scale: float,
                              shift_settings: dict | None = None):
    """The layer's settings for action layer ``name`` (ACTION_LAYERS), None for ``raw``.

    ``residual``: surplus UAVs detach automatically; ``residual-detach``: a fourth action
    component detaches; ``residual_scale`` is the attached UAVs' residual range (fraction
    of the acceleration limits); ``shift``: :class:`swarm_env.envs.shift.ShiftSettings`
    from the fields in ``shift_settings`` (defaults where absent; guided surplus UAVs,
    formation UAVs may step into an adjacent hole).
    """
    check_choice("TrainConfig", "action_layer", name, ACTION_LAYERS)
    if name == "raw":
        return None
    if name == "shift":
        from swarm_env.envs.shift import ShiftSettings
        return ShiftSettings.from_json(shift_settings or {})
    scale = check_real("TrainConfig", "residual_scale", residual_scale, low=0.0, high=1.0)
    detach = "action" if name == "residual-detach" else "auto"
    return ResidualSettings(residual_scale=scale, detach=detach).validate()


def build_action_layer(config: EnvConfig, settings):
    """The action layer for ``settings`` (from :func:`settings_for_action_layer`): a
    :class:`ResidualConsensus` for ResidualSettings, a
    :class:`~swarm_env.envs.shift.ShiftLayer` for ShiftSettings, None for None (raw)."""
    if settings is None:
        return None
    if isinstance(settings, ResidualSettings):
        return ResidualConsensus(config, settings)
    from swarm_env.envs.shift import ShiftLayer
    return ShiftLayer(config, settings)


def layer_env_actions(layer, env, agents: list[str], learned: np.ndarray,
                      cand=None) -> dict[str, np.ndarray]:
    """Env actions for ``agents`` of a swarm_env env from their learned actions (n, k)
    through an action layer (``cand``: the layer's candidates of the env's geometry)."""
    base = env.unwrapped
    index = agent_indices(env, agents)
    full = np.zeros((1, len(base.possible_agents), layer.action_dim))
    full[0, index] = learned
    out = layer(base.geometry.batched(), full, cand)[0]
    return {a: out[k] for a, k in zip(agents, index)}


def cached_action_layer(layer, config: EnvConfig, settings):
    """``layer`` if it was built for ``config``, else :func:`build_action_layer`'s."""
    if layer is not None and layer.config is config:
        return layer
    return build_action_layer(config, settings)


def action_layer_from_json(path: str | Path):
    """The action layer a model was trained with, from the training config JSON beside it.

    Reads ``action_layer``, ``residual_scale`` and ``shift_settings`` of the file's ``train``
    block (or of the whole file without one; the training defaults where absent).
    ValueError if unreadable.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read the training config {path}: {exc}") from exc
    train = data.get("train", data) if isinstance(data, dict) else data
    if not isinstance(train, dict):
        raise ValueError(f"the training config {path} is not a JSON object with a 'train' "
                         f"block")
    return settings_for_action_layer(train.get("action_layer", DEFAULT_ACTION_LAYER),
                                     train.get("residual_scale", DEFAULT_TRAINED_RESIDUAL_SCALE),
                                     train.get("shift_settings"))


class ResidualConsensus:
    """Maps learned actions (B, N, action_dim) to env actions (B, N, 3); module docstring."""

    def __init__(self, config: EnvConfig, settings: ResidualSettings | None = None):
        if config.action_mode != "acceleration":
            raise ValueError("residual control needs the env's 'acceleration' action mode")
        self.config = config
        self.settings = (settings or ResidualSettings()).validate()
        self.action_dim = 4 if self.settings.detach == "action" else 3
        self.action_space = spaces.Box(-1.0, 1.0, (self.action_dim,), np.float32)
        offsets = topology.slot_offsets(config.rows, config.cols, config.spacing)
        self.offsets = np.column_stack([offsets, np.zeros(len(offsets))])
        self.limits = np.array(config.accel_limits)
        self.drag = np.array(config.quad.linear_drag)

    num_features = 0  # the layer adds nothing to the observation

    def candidates(self, geo: Geometry) -> None:
        """Nothing to precompute per geometry (the shift layer's shift candidates go here)."""
        return None

    def penalty(self, geo: Geometry, learned: np.ndarray) -> np.ndarray:
        """Reward cost of the learned actions: none for this layer, zeros (B, N)."""
        return np.zeros(geo.alive.shape)

    def observe(self, geo: Geometry, obs: np.ndarray, cand=None) -> np.ndarray:
        """The env observations unchanged (the shift layer appends its features here)."""
        return obs

    def detached(self, geo: Geometry, learned: np.ndarray) -> np.ndarray:
        """Which UAVs fly on the learned action alone, (B, N) bool."""
        if self.settings.detach == "action":
            return geo.alive & (learned[..., 3] > 0)
        detached = ~np.take_along_axis(geo.target, geo.slot_of, axis=1)
        if self.settings.detach_radius is not None:
            detached |= geo.slot_distance > self.settings.detach_radius * self.config.spacing
        return geo.alive & detached

    def __call__(self, geo: Geometry, learned: np.ndarray, cand=None) -> np.ndarray:
        """Env actions (B, N, 3) in [-1, 1] from a geometry view (B swarms, or one swarm's
        view, then (N, 3)) and learned actions of the same leading shape (``cand``: unused,
        the layers share one call)."""
        if geo.alive.ndim == 1:  # one swarm's view (parallel_env().geometry)
            return self(geo.batched(), np.asarray(learned)[None])[0]
        cfg = self.config
        learned = np.clip(np.asarray(learned, dtype=float), -1.0, 1.0)
        if learned.shape[-1] != self.action_dim:
            raise ValueError(f"learned actions must have {self.action_dim} components, "
                             f"got shape {learned.shape}")
        detached = self.detached(geo, learned)
        attached = geo.alive & ~detached
        adjacency = member_links(geo.adjacency, attached)  # the sim's links, attached UAVs
        base = consensus_acceleration(geo.pos, geo.vel, self.offsets[geo.slot_of],
                                      topology.laplacian(adjacency),
                                      np.asarray(cfg.formation_velocity), cfg.altitude,
                                      self.settings.consensus, self.drag) / self.limits
        out = np.where(detached[..., None], self._detached_command(geo, learned[..., :3]),
                       base + self.settings.residual_scale * learned[..., :3])
        out[~geo.alive] = 0.0
        return np.clip(out, -1.0, 1.0)

    def _detached_command(self, geo: Geometry, u: np.ndarray) -> np.ndarray:
        """Normalised acceleration of detached UAVs from their learned actions (B, N, 3)."""
        st = self.settings
        if st.detached_action == "acceleration":
            return u
        desired = np.empty_like(u)
        desired[..., :2] = np.asarray(self.config.formation_velocity) + st.detached_speed * u[
            ..., :2]
        desired[..., 2] = st.detached_climb * u[..., 2]
        accel = (desired - geo.vel) / st.velocity_tau + self.drag * geo.vel
        return accel / self.limits


class ResidualParallelEnv(BaseParallelWrapper):
    """A swarm_env ParallelEnv whose actions go through :class:`ResidualConsensus`."""

    def __init__(self, env, settings: ResidualSettings | None = None):
        super().__init__(env)
        self.layer = ResidualConsensus(env.unwrapped.config, settings)

    def action_space(self, agent):
        """The learned action space (3 or 4 components), the same object for every agent."""
        self.env.action_space(agent)  # validates the agent name
        return self.layer.action_space

    def step(self, actions):
        """Turn learned actions into env actions with the consensus law, then step."""
        index = {a: k for k, a in enumerate(self.env.possible_agents)}
        learned = np.zeros((len(index), self.layer.action_dim))
        for agent, action in actions.items():
            if agent not in index:
                raise ValueError(f"unknown agent {agent!r}")
            arr = np.asarray(action, dtype=float)
            if arr.shape != (self.layer.action_dim,) or not np.isfinite(arr).all():
                raise ValueError(f"action for {agent} must be a finite array of shape "
                                 f"({self.layer.action_dim},), got {arr!r}")
            learned[index[agent]] = arr
        env_actions = self.layer(self.env.unwrapped.geometry, learned)
        for agent in actions:
            if agent not in self.env.agents:
                raise ValueError(f"action given for {agent}, which is dead")
        return self.env.step({a: env_actions[index[a]] for a in self.env.agents})


def residual_parallel_env(settings: ResidualSettings | None = None, **kwargs):
    """``swarm_env.parallel_env(**kwargs)`` with the residual consensus action layer."""
    return ResidualParallelEnv(parallel_env(**kwargs), settings)
