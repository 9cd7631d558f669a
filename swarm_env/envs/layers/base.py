"""What every action layer is: the protocol, its settings, and the one check of learned actions.

An *action layer* sits between a learned policy and the env, outside the env core: it turns
the policy's *learned actions* ``(B, N, action_dim)`` in [-1, 1] into the env's actions
``(B, N, act_dim)`` from the engine's read-only :class:`~swarm_env.sim.geometry.Geometry`,
may append features to the observations and may charge a reward cost. The faces take any
layer through this protocol alone (:class:`~swarm_env.envs.layers.vec_env.LayerVecEnv`,
:class:`~swarm_env.envs.layers.parallel.LayerParallelEnv`,
:class:`~swarm_env.envs.torchrl.SwarmTorchRLEnv`, the policies), and the registry
(:mod:`swarm_env.envs.layers.registry`) builds one by name.

A layer subclasses :class:`ActionLayer` and implements :meth:`~ActionLayer.map_actions`
(and, where it has them, ``candidates``, ``features``, ``cost`` and ``passive``); its
settings subclass :class:`LayerSettings` (a frozen dataclass with ``validate``, and
``to_json``/``from_json`` inherited). Calling the layer (``layer(geo, learned, cand)``)
and :meth:`~ActionLayer.penalty` check the learned actions first (:meth:`~ActionLayer.check`:
real numbers, the right shape, finite for every alive UAV, a ValueError naming the agent
otherwise, nothing changed), so every layer and every face rejects bad input the same way.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from swarm_env.config import EnvConfig
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.inputs import number_array
from swarm_env.validation import PlainFields


@dataclasses.dataclass(frozen=True)
class LayerSettings(PlainFields):
    """Base of every layer's settings: a frozen dataclass of plain fields (nested settings
    are dataclasses too); JSON in and out."""

    def validate(self) -> LayerSettings:
        """Check the fields; return self (ValueError naming a bad field)."""
        return self

    def to_json(self) -> dict:
        """Every field as a JSON-friendly dict (nested dataclasses as dicts)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_json(cls, data) -> LayerSettings:
        """Validated settings from a dict of fields (defaults where absent; a nested
        dataclass field from a dict of its fields); ValueError naming an unknown or bad
        field."""
        owner = cls.__name__
        data = _known_fields(owner, cls, data)
        for f in dataclasses.fields(cls):
            default = f.default_factory() if f.default_factory is not dataclasses.MISSING \
                else f.default
            if f.name in data and dataclasses.is_dataclass(default):
                nested = type(default)
                data[f.name] = nested(**_known_fields(f"{owner}.{f.name}", nested,
                                                      data[f.name]))
        return cls(**data).validate()


def _known_fields(owner: str, cls: type, data) -> dict:
    """``data`` as a dict of fields of dataclass ``cls``; ValueError naming ``owner``."""
    if isinstance(data, cls):
        return {f.name: getattr(data, f.name) for f in dataclasses.fields(cls)}
    if not isinstance(data, Mapping):
        raise ValueError(f"{owner}: expected a JSON object of fields, got {data!r}")
    unknown = set(data) - {f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise ValueError(f"unknown {owner} fields: {sorted(unknown)}")
    return dict(data)


def learned_array(values, what: str = "learned actions") -> np.ndarray:
    """``values`` as an array of numbers, not converted (bool, int, float, or complex:
    :meth:`ActionLayer.check` names the agent of a complex one); ValueError for strings,
    objects and ragged lists."""
    return number_array(values, what, kinds="biufc")


class ActionLayer(ABC):
    """The action-layer protocol (module docstring); a subclass implements
    :meth:`map_actions` and whichever of the other hooks it needs.

    Attributes: ``config`` (the env's :class:`~swarm_env.config.EnvConfig`), ``settings``
    (a validated :class:`LayerSettings`), ``action_dim`` and ``action_space`` (the learned
    action, a Box in [-1, 1]), ``num_features`` (observation entries appended, each within
    +-``feature_bound``), ``identity`` (True when the learned action *is* the env's action,
    no features, no cost: a face may then hand it to the engine as it is).
    """

    settings_class: ClassVar[type[LayerSettings]] = LayerSettings
    num_features: int = 0
    feature_bound: float = 10.0
    identity: bool = False

    def __init__(self, config: EnvConfig, settings: LayerSettings | None = None):
        if not isinstance(config, EnvConfig):
            raise TypeError(f"an action layer needs an EnvConfig, got {type(config).__name__}")
        if settings is None:
            settings = self.settings_class()
        if not isinstance(settings, self.settings_class):
            raise TypeError(f"{type(self).__name__} takes {self.settings_class.__name__}, "
                            f"got {type(settings).__name__}")
        self.config = config
        self.settings = settings.validate()
        self.action_dim = self.learned_dim()
        self.action_space = spaces.Box(-1.0, 1.0, (self.action_dim,), np.float32)

    @abstractmethod
    def learned_dim(self) -> int:
        """Components of one UAV's learned action (from the config and settings)."""

    # ------------------------------------------------------------ the checks
    def check(self, geo: Geometry, learned) -> np.ndarray:
        """Learned actions (B, N, action_dim) as float64, dead UAVs' rows set to 0.

        ValueError, naming the agent and swarm, for a non-real value (a complex number, a
        string) or a NaN/inf of an alive UAV, and for any other shape; the caller has
        changed nothing yet. Dead UAVs' actions are ignored, even non-finite ones, as the
        engine ignores them.
        """
        a = learned_array(learned)
        expected = tuple(geo.alive.shape) + (self.action_dim,)
        if a.shape != expected:
            raise ValueError(f"learned actions must have shape {expected} (swarms, UAVs, "
                             f"{self.action_dim} components), got {a.shape}")
        alive = geo.alive
        if a.dtype.kind == "c":  # name the first alive UAV with an imaginary part
            nonreal = alive & (a.imag != 0).any(axis=-1)
            where = np.argwhere(nonreal if nonreal.any() else alive)
            b, i = where[0] if len(where) else (0, 0)
            raise ValueError(f"learned action for uav_{i + 1} in swarm {b} must be real "
                             f"numbers, got {a[b, i]} (dtype {a.dtype})")
        a = a.astype(float)
        bad = alive & ~np.isfinite(a).all(axis=-1)
        if bad.any():
            b, i = np.argwhere(bad)[0]
            raise ValueError(f"learned action for uav_{i + 1} in swarm {b} is not finite: "
                             f"{a[b, i]}")
        return np.where(alive[..., None], a, 0.0)

    # ------------------------------------------------------------ the protocol
    def __call__(self, geo: Geometry, learned, cand: Any = None) -> np.ndarray:
        """Env actions (B, N, act_dim) in [-1, 1] from a geometry view (B swarms, or one
        swarm's view, then (N, ...)) and learned actions of the same leading shape
        (checked: :meth:`check`); ``cand``: :meth:`candidates` of ``geo`` if already
        computed (ignored for a one-swarm view)."""
        if geo.alive.ndim == 1:  # one swarm's view (parallel_env().geometry)
            return self(geo.batched(), learned_array(learned)[None])[0]
        learned = np.clip(self.check(geo, learned), -1.0, 1.0)
        out = self.map_actions(geo, learned, self.candidates(geo) if cand is None else cand)
        out[~geo.alive] = 0.0
        return np.clip(out, -1.0, 1.0)

    @abstractmethod
    def map_actions(self, geo: Geometry, learned: np.ndarray, cand: Any) -> np.ndarray:
        """Env actions (B, N, act_dim) from checked learned actions (B, N, action_dim) in
        [-1, 1] (dead UAVs' rows 0) and the candidates of ``geo``; the caller zeroes dead
        UAVs and clips. Call the layer instead of this."""

    def candidates(self, geo: Geometry) -> Any:
        """What the layer precomputes per geometry, shared by :meth:`observe`,
        :meth:`passive` and the call (the faces compute it once per step); None here."""
        return None

    def features(self, geo: Geometry, cand: Any = None) -> np.ndarray:
        """Observation features (B, N, num_features) float32 (none here)."""
        return np.zeros(geo.alive.shape + (self.num_features,), np.float32)

    def observe(self, geo: Geometry, obs: np.ndarray, cand: Any = None) -> np.ndarray:
        """Env observations (B, N, D) with the layer's features appended, (B, N, D + K)."""
        if not self.num_features:
            return obs
        feats = self.features(geo, self.candidates(geo) if cand is None else cand)
        return np.concatenate([obs, feats], axis=-1).astype(np.float32)

    def observation_space(self, base: spaces.Box) -> spaces.Box:
        """The per-agent observation space: ``base`` with the features' bounds appended."""
        if not self.num_features:
            return base
        k, bound = self.num_features, np.float32(self.feature_bound)
        return spaces.Box(np.concatenate([base.low, np.full(k, -bound, np.float32)]),
                          np.concatenate([base.high, np.full(k, bound, np.float32)]),
                          dtype=np.float32)

    def penalty(self, geo: Geometry, learned) -> np.ndarray:
        """Reward cost (B, N) of the learned actions (checked: :meth:`check`), which the
        faces subtract from the step's reward."""
        return self.cost(geo, np.clip(self.check(geo, learned), -1.0, 1.0))

    def cost(self, geo: Geometry, learned: np.ndarray) -> np.ndarray:
        """Reward cost (B, N) of checked learned actions: none here, zeros."""
        return np.zeros(geo.alive.shape)

    def passive(self, geo: Geometry, cand: Any = None) -> np.ndarray:
        """UAVs whose learned action has no effect now, (B, N) bool (none here); the SB3
        face reports zero observation and reward for them."""
        return np.zeros(geo.alive.shape, dtype=bool)


__all__ = ["ActionLayer", "LayerSettings", "learned_array"]
