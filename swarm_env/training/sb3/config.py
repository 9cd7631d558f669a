"""What defines a training run, apart from the trainer: imports without SB3 or torch.

:class:`TrainConfig` (with its curriculum of phases from
:mod:`swarm_env.training.distribution`) is what :func:`swarm_env.training.sb3.trainer.train`
runs and what :func:`save_config` writes beside every model as JSON; :func:`load_config`
reads it back (also the files written before the layer registry, with ``residual_scale``
and ``shift_settings`` keys). The action layer a model acts through is read from that JSON
by :func:`swarm_env.envs.layers.registry.layer_from_json` (what ``SB3Policy`` uses), so
loading a policy needs nothing from this module.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import json
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from swarm_env.config import EnvConfig, make_config
from swarm_env.envs.layers.base import LayerSettings
from swarm_env.envs.layers.registry import (
    DEFAULT_ACTION_LAYER,
    check_layer_name,
    layer_settings,
    legacy_fields,
)
from swarm_env.scenarios import SCENARIOS
from swarm_env.training.distribution import (
    DEFAULT_CURRICULUM,
    TRAINING_MAX_CYCLES,
    TRAINING_REWARD_WEIGHTS,
    PhaseConfig,
    training_env_kwargs,
)
from swarm_env.validation import (
    PlainFields,
    check_choice,
    check_instance,
    check_int,
    check_real,
    check_sequence,
    fail,
    read_json,
)

__all__ = ["TrainConfig", "library_versions", "load_config", "save_config"]


@dataclass(frozen=True)
class TrainConfig(PlainFields):
    """Everything that defines a training run (saved as JSON beside the model)."""

    total_timesteps: int = 20_000_000
    num_swarms: int = 16
    seed: int = 0
    action_layer: str = DEFAULT_ACTION_LAYER  # a name of swarm_env.envs.layers.LAYERS
    # fields of the layer's settings (the registry's defaults where absent); the saved JSON
    # holds every field, so a model keeps its layer if the defaults change
    layer_settings: dict = field(default_factory=dict)
    rows: int = EnvConfig.rows  # the formation grid trained (and validated) on
    cols: int = EnvConfig.cols
    max_cycles: int = TRAINING_MAX_CYCLES  # 30 s episodes
    curriculum: tuple[PhaseConfig, ...] = DEFAULT_CURRICULUM  # swarm_env.training.distribution
    reward_weights: dict = field(default_factory=lambda: dict(TRAINING_REWARD_WEIGHTS))
    n_steps: int = 64
    batch_size: int = 4608
    n_epochs: int = 5
    learning_rate: float = 5e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    log_std_init: float = -1.0
    net_arch: tuple[int, ...] = (128, 128)
    eval_freq: int = 500_000  # timesteps between validation evaluations (0: never)
    eval_scenarios: tuple[str, ...] = ("single", "several")
    eval_episodes: int = 4  # validation seeds per scenario during training
    checkpoint_freq: int = 1_000_000  # timesteps between checkpoints (0: never)
    torch_threads: int = 1

    def validate(self) -> TrainConfig:
        """Check the fields and every phase's env arguments; ValueError naming the bad one."""
        owner = "TrainConfig"
        for name in ("total_timesteps", "num_swarms", "rows", "cols", "max_cycles", "n_steps",
                     "batch_size", "n_epochs", "eval_episodes", "torch_threads"):
            check_int(owner, name, getattr(self, name), low=1)
        for name in ("seed", "eval_freq", "checkpoint_freq"):
            check_int(owner, name, getattr(self, name), low=0)
        check_layer_name(self.action_layer, owner)
        check_instance(owner, "layer_settings", self.layer_settings, dict)
        self.action_layer_settings()  # a bad layer setting raises, naming its field
        for name in ("learning_rate", "clip_range"):
            check_real(owner, name, getattr(self, name), low=0.0, low_open=True)
        for name in ("gamma", "gae_lambda"):
            check_real(owner, name, getattr(self, name), low=0.0, high=1.0, low_open=True)
        check_real(owner, "ent_coef", self.ent_coef, low=0.0)
        check_real(owner, "log_std_init", self.log_std_init)
        for width in check_sequence(owner, "net_arch", self.net_arch,
                                    "a list of layer widths (integers >= 1)"):
            check_int(owner, "net_arch", width, low=1)
        for name in check_sequence(owner, "eval_scenarios", self.eval_scenarios,
                                   f"a list of scenario names {tuple(SCENARIOS)}"):
            check_choice(owner, "eval_scenarios", name, tuple(SCENARIOS))
        check_instance(owner, "reward_weights", self.reward_weights, dict)
        phases = check_sequence(owner, "curriculum", self.curriculum,
                                "a non-empty list of PhaseConfig", min_length=1)
        for phase in phases:
            check_instance(owner, "curriculum", phase, PhaseConfig).validate()
        total = sum(p.fraction for p in phases)
        if abs(total - 1) > 1e-6:
            fail(owner, "curriculum", "phases whose fractions sum to 1", total)
        for phase in phases:
            self.env_kwargs(phase)  # validates reward weights and strikes
        return self

    def action_layer_settings(self) -> LayerSettings:
        """The settings of the action layer the run trains through (``action_layer`` with
        ``layer_settings``; ValueError naming a bad field)."""
        return layer_settings(self.action_layer, self.layer_settings, owner="TrainConfig")

    @property
    def rollout_size(self) -> int:
        """Agent-steps of one PPO rollout: n_steps x swarms x UAVs per swarm. SB3 collects
        whole rollouts, so a run's length is a multiple of it."""
        uavs = make_config(**self.env_kwargs(self.curriculum[0])).num_uavs
        return self.n_steps * self.num_swarms * uavs

    @property
    def rounded_timesteps(self) -> int:
        """``total_timesteps`` rounded up to whole rollouts: what a run trains."""
        size = self.rollout_size
        return -(-self.total_timesteps // size) * size

    def phase_boundaries(self) -> tuple[int, ...]:
        """Timesteps at which each phase starts, then the run's end (len phases + 1), each
        a whole number of rollouts (:attr:`rounded_timesteps` in all)."""
        size, total = self.rollout_size, self.rounded_timesteps
        cumulative = np.cumsum([p.fraction for p in self.curriculum])
        inner = [int(round(c * total / size)) * size for c in cumulative[:-1]]
        return (0, *inner, total)

    def phase_at(self, timesteps: int) -> int:
        """Index of the phase a run that has done ``timesteps`` steps is in (the last one
        once the run is complete)."""
        bounds = self.phase_boundaries()
        for k in range(len(self.curriculum)):
            if timesteps < bounds[k + 1]:
                return k
        return len(self.curriculum) - 1

    def env_kwargs(self, phase: PhaseConfig) -> dict:
        """``parallel_env``/``SwarmVecEnv`` keyword arguments for a curriculum phase (on
        the config's grid)."""
        kwargs = {**training_env_kwargs(phase, self.max_cycles, self.reward_weights),
                  **self.grid()}
        make_config(**kwargs)  # raises on bad values before any training starts
        return kwargs

    def grid(self) -> dict:
        """``{"rows": ..., "cols": ...}``: the env arguments of the formation grid (what
        validation scenarios are played on too)."""
        return {"rows": self.rows, "cols": self.cols}

    def to_json(self) -> dict:
        """JSON-friendly dict of the config (``layer_settings`` with every field)."""
        data = dataclasses.asdict(self)
        data["layer_settings"] = self.action_layer_settings().to_json()
        return data

    @classmethod
    def from_json(cls, data: dict) -> TrainConfig:
        """Rebuild a config from :meth:`to_json` output; unknown keys raise ValueError."""
        if not isinstance(data, dict):
            fail(None, "the train block", "a JSON object of TrainConfig fields", data)
        data = dict(data)
        legacy = {k: data.pop(k) for k in ("residual_scale", "shift_settings") if k in data}
        if legacy:  # written before the layer registry: the layer's fields had keys of their own
            name = check_layer_name(data.get("action_layer", DEFAULT_ACTION_LAYER),
                                    "TrainConfig")
            fields = data.get("layer_settings") or {}
            check_instance("TrainConfig", "layer_settings", fields, dict)
            data["layer_settings"] = {**legacy_fields(name, **legacy), **fields}
        _known_keys(cls, data, "TrainConfig")
        if "curriculum" in data:
            phases = data["curriculum"]
            if not isinstance(phases, list) or not all(isinstance(p, dict) for p in phases):
                fail("TrainConfig", "curriculum", "a list of PhaseConfig objects", phases)
            for p in phases:
                _known_keys(PhaseConfig, p, "PhaseConfig")
            data["curriculum"] = tuple(PhaseConfig(**p) for p in phases)
        return cls(**data).validate()


def _known_keys(cls: type, data: dict, what: str) -> None:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - names
    if unknown:
        raise ValueError(f"unknown {what} fields: {sorted(unknown)}")
    missing = {f.name for f in dataclasses.fields(cls)
               if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
               } - set(data)
    if missing:
        raise ValueError(f"missing {what} fields: {sorted(missing)}")


def library_versions() -> dict[str, str | None]:
    """Installed versions of swarm_env, stable-baselines3, torch, numpy and Python (None
    for a library that is not installed); reads package metadata, imports nothing."""
    from swarm_env._version import __version__

    def version(dist: str) -> str | None:
        try:
            return importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            return None

    return {"swarm_env": __version__,
            "stable_baselines3": version("stable-baselines3"), "torch": version("torch"),
            "numpy": np.__version__, "python": platform.python_version()}


def save_config(path: str | Path, config: TrainConfig, extra: dict | None = None,
                versions: dict | None = None) -> None:
    """Write the exact config, the library versions (default :func:`library_versions`)
    and ``extra`` as JSON at ``path``."""
    payload: dict[str, Any] = {
        "train": config.to_json(),
        "versions": library_versions() if versions is None else dict(versions),
        **(extra or {})}
    Path(path).write_text(json.dumps(payload, indent=2))


def load_config(path: str | Path) -> TrainConfig:
    """The TrainConfig saved beside a model (``model.json`` next to ``model.zip``)."""
    data = read_json(path, "training config")
    return TrainConfig.from_json(data["train"] if isinstance(data, dict) and "train" in data
                                 else data)
