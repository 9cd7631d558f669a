"""A Stable-Baselines3 model as a swarm policy (parameter sharing over the agents).

``SB3Policy(path, algo="PPO")`` loads a model trained on the env's per-agent observations
(51 numbers) and raw ``acceleration`` actions (3 numbers), stacks the live agents'
observations into one batch, calls ``model.predict(batch, deterministic=True)`` and returns
an action per live agent. It reads the observations the env returned from its last
``reset``/``step`` (the env's own observation builder), so it sees exactly what the model
was trained on.

SB3 model files are zip archives holding **pickled** Python objects: loading one can run
arbitrary code. Load only models from sources you trust.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ALGORITHMS = ("A2C", "DDPG", "PPO", "SAC", "TD3")


class SB3Policy:
    """A shared-parameter SB3 model acting for every live agent (module docstring)."""

    def __init__(self, path: str | Path, algo: str = "PPO", device: str = "cpu"):
        if algo not in ALGORITHMS:
            raise ValueError(f"unknown SB3 algorithm {algo!r}; choose from {', '.join(ALGORITHMS)}")
        path = Path(path)
        if not path.is_file():
            # SB3 appends ".zip" when the name has no suffix; accept that spelling too
            zipped = path.with_name(path.name + ".zip")
            if path.suffix != ".zip" and zipped.is_file():
                path = zipped
            else:
                raise FileNotFoundError(f"no SB3 model file at {path}")
        try:
            import stable_baselines3
        except ImportError as exc:
            raise ImportError("SB3Policy needs stable-baselines3: pip install 'swarm-env[rl]'"
                              ) from exc
        try:
            self.model = getattr(stable_baselines3, algo).load(str(path), device=device)
        except Exception as exc:  # SB3 raises zip, pickle, key and value errors alike
            raise ValueError(f"cannot load a {algo} model from {path}: {type(exc).__name__}: "
                             f"{exc} (is it an SB3 {algo} .zip file?)") from exc
        self.path, self.algo = path, algo
        self.obs_shape = tuple(self.model.observation_space.shape)
        self.act_shape = tuple(self.model.action_space.shape)

    def reset(self) -> None:
        """Nothing to forget: the model is stateless (call at every episode start)."""

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """Deterministic actions (n, act_dim) for a batch of observations (n, obs_dim)."""
        obs = np.asarray(observations, dtype=np.float32)
        if obs.ndim != 2 or obs.shape[1:] != self.obs_shape:
            raise ValueError(f"observations must have shape (n, {self.obs_shape[0]}) for this "
                             f"model, got {obs.shape}")
        actions, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(actions, dtype=float).reshape(len(obs), *self.act_shape)

    def act(self, env) -> dict[str, np.ndarray]:
        """Actions for the env's live agents from the observations of its last step."""
        base = env.unwrapped
        if base.engine.act_dim != self.act_shape[0]:
            raise ValueError(f"the model outputs {self.act_shape[0]} numbers per agent but the "
                             f"env's action_mode={base.config.action_mode!r} takes "
                             f"{base.engine.act_dim}")
        agents = list(env.agents)
        if not agents:
            return {}
        index = [base.possible_agents.index(a) for a in agents]
        obs = base.engine.observations()[0][index]
        return dict(zip(agents, self(obs)))
