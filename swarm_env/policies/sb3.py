"""A Stable-Baselines3 model as a swarm policy (parameter sharing over the agents).

``SB3Policy(path)`` loads a model trained on the env's per-agent observations, stacks the
live agents' observations into one batch, calls ``model.predict(batch,
deterministic=True)`` and returns an action per live agent. A model acts through the action
layer it was trained with (:mod:`swarm_env.envs.layers`: ``agents/train_ppo.py``'s default
``residual``, ``--action-layer shift``, ...): its training config is saved beside it
(``model.json`` next to ``model.zip``), the policy reads the layer from there
(:func:`~swarm_env.envs.layers.registry.layer_from_json`) and applies it, features
included, so it acts on the plain env exactly as during training.

SB3 model files are zip archives holding **pickled** Python objects: loading one can run
arbitrary code. Load only models from sources you trust.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarm_env.envs.layers.base import LayerSettings
from swarm_env.envs.layers.registry import layer_from_json, layer_settings
from swarm_env.policies.layered import PolicyLayer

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

    ``model``: a path to a saved model or an SB3 model object. ``layer``: the action layer
    it acts through: a layer's settings, a registered layer name (its default settings),
    or ``"from_config"`` (default) to read it from the ``.json`` training config beside a
    saved model (``raw`` when there is none).
    """

    def __init__(self, model, algo: str = "PPO", device: str = "cpu",
                 layer: LayerSettings | str = "from_config"):
        self.path = None
        if isinstance(model, (str, Path)):
            model, self.path = load_model(model, algo, device)
        self.model, self.algo = model, algo
        if layer == "from_config":
            config_path = self.path.with_suffix(".json") if self.path is not None else None
            found = config_path is not None and config_path.is_file()
            layer = layer_from_json(config_path) if found else "raw"
        if isinstance(layer, str):
            layer = layer_settings(layer, owner="SB3Policy")
        self.layer_settings = layer
        self._layer = PolicyLayer(layer)  # ValueError for anything but a layer's settings
        self.obs_shape = tuple(self.model.observation_space.shape)
        self.act_shape = tuple(self.model.action_space.shape)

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
        """Env actions for the env's live agents, through the model's action layer."""
        agents = list(env.agents)
        if not agents:
            return {}
        layer = self._layer.layer(env)
        if self.act_shape != (layer.action_dim,):
            raise ValueError(f"the model outputs {self.act_shape[0]} numbers per agent but "
                             f"its {type(layer).__name__} on this env (action_mode="
                             f"{env.unwrapped.config.action_mode!r}) takes "
                             f"{layer.action_dim}")
        full, rows, cand = self._layer.observe(env, observations, agents)
        return self._layer.actions(env, agents, self(full[0, rows]), cand)
