"""A Stable-Baselines3 model as a swarm policy (parameter sharing over the agents).

``SB3Policy(path)`` loads a model trained on the env's per-agent observations, stacks the
live agents' observations into one batch, calls ``model.predict(batch,
deterministic=True)`` and returns an action per live agent. Models trained through the
residual consensus layer (``agents/train_ppo.py``'s default) or the shift layer
(``--action-layer shift``: the shift features are appended to the observations here) have
their training config saved beside them (``model.json`` next to ``model.zip``); the policy
reads it and applies the same layer, so it acts on the plain env exactly as during training.

SB3 model files are zip archives holding **pickled** Python objects: loading one can run
arbitrary code. Load only models from sources you trust.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarm_env.envs.pettingzoo import agent_indices
from swarm_env.envs.residual import (
    ResidualSettings,
    action_layer_from_json,
    cached_action_layer,
    layer_env_actions,
)
from swarm_env.envs.shift import ShiftSettings
from swarm_env.policies.base import stack_observations

ALGORITHMS = ("A2C", "DDPG", "PPO", "SAC", "TD3")
OFF_POLICY = ("DDPG", "SAC", "TD3")


def saved_algorithm_family(path: Path) -> str | None:
    """What an SB3 .zip holds, from the hyperparameters SB3 saves with it: ``"PPO"``
    (``clip_range``), ``"A2C"`` (on-policy without it), ``"off-policy"``
    (``buffer_size``: DDPG, SAC, TD3), or None when the file does not say."""
    import json
    import zipfile

    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None  # SB3's own loader gives the error message
    if "buffer_size" in data:
        return "off-policy"
    if "n_steps" in data:
        return "PPO" if "clip_range" in data else "A2C"
    return None


def _resolve_model_path(path: str | Path) -> Path:
    path = Path(path)
    if path.is_file():
        return path
    zipped = path.with_name(path.name + ".zip")  # SB3 adds ".zip" to names without one
    if path.suffix != ".zip" and zipped.is_file():
        return zipped
    raise FileNotFoundError(f"no SB3 model file at {path}")


def load_model(path: str | Path, algo: str = "PPO", device: str = "cpu", env=None):
    """Load an SB3 model (bound to ``env`` if given); return it and its file's path.

    FileNotFoundError if missing, ValueError if unreadable or if it does not fit ``env``.
    """
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown SB3 algorithm {algo!r}; choose from {', '.join(ALGORITHMS)}")
    path = _resolve_model_path(path)
    family = saved_algorithm_family(path)
    if family is not None and family != (algo if algo not in OFF_POLICY else "off-policy"):
        raise ValueError(f"{path} holds a{'n' if family[0] in 'AO' else ''} {family} model, "
                         f"not {algo}: pass the algorithm it was trained with")
    try:
        import stable_baselines3
    except ImportError as exc:
        raise ImportError("SB3Policy needs stable-baselines3: pip install 'swarm-env[rl]'"
                          ) from exc
    try:
        return getattr(stable_baselines3, algo).load(str(path), env=env, device=device), path
    except Exception as exc:  # SB3 raises zip, pickle, key and value errors alike
        raise ValueError(f"cannot load a {algo} model from {path}: {type(exc).__name__}: "
                         f"{exc} (is it an SB3 {algo} .zip file?)") from exc


class SB3Policy:
    """A shared-parameter SB3 model acting for every live agent (module docstring).

    ``model``: a path to a saved model or an SB3 model object. ``residual``: the residual
    layer's settings, ``None`` for raw env actions, or ``"from_config"`` (default) to read
    them from the ``.json`` training config beside a saved model (raw when there is none).
    """

    def __init__(self, model, algo: str = "PPO", device: str = "cpu",
                 residual: ResidualSettings | str | None = "from_config"):
        self.path = None
        if isinstance(model, (str, Path)):
            model, self.path = load_model(model, algo, device)
        self.model, self.algo = model, algo
        if residual == "from_config":
            residual = None
            config_path = self.path.with_suffix(".json") if self.path is not None else None
            if config_path is not None and config_path.is_file():
                residual = action_layer_from_json(config_path)
        elif residual is not None and not isinstance(residual, (ResidualSettings,
                                                                 ShiftSettings)):
            raise ValueError(f"residual must be ResidualSettings, ShiftSettings, None or "
                             f"'from_config', got {residual!r}")
        self.residual = residual
        self.obs_shape = tuple(self.model.observation_space.shape)
        self.act_shape = tuple(self.model.action_space.shape)
        self._layer = None

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget: the model is stateless and acts deterministically."""

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """Deterministic model actions (n, act_dim) for observations (n, obs_dim)."""
        obs = np.asarray(observations, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1:] != self.obs_shape:
            raise ValueError(f"observations must have shape (n, {self.obs_shape[0]}) for this "
                             f"model, got {obs.shape}")
        actions, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(actions, dtype=float).reshape(len(obs), *self.act_shape)

    def act(self, observations, env) -> dict[str, np.ndarray]:
        """Env actions for the env's live agents (through the residual layer if trained so)."""
        base = env.unwrapped
        agents = list(env.agents)
        if not agents:
            return {}
        if isinstance(self.residual, ShiftSettings):
            layer = self._layer = cached_action_layer(self._layer, base.config, self.residual)
            index = agent_indices(env, agents)
            geo = base.geometry.batched()
            cand = layer.candidates(geo)
            obs = stack_observations(observations, agents)
            full = np.zeros((1, len(base.possible_agents), obs.shape[1]))
            full[0, index] = obs
            learned = self(layer.observe(geo, full, cand)[0, index])
            return layer_env_actions(layer, env, agents, learned, cand)
        learned = self(stack_observations(observations, agents))
        if self.residual is None:
            if base.action_space(agents[0]).shape[0] != self.act_shape[0]:
                raise ValueError(f"the model outputs {self.act_shape[0]} numbers per agent "
                                 f"but the env's action_mode={base.config.action_mode!r} "
                                 f"takes {base.action_space(agents[0]).shape[0]}")
            return dict(zip(agents, learned))
        self._layer = cached_action_layer(self._layer, base.config, self.residual)
        return layer_env_actions(self._layer, env, agents, learned)
