"""A trained shared RLlib policy as a swarm policy, loaded without starting Ray.

:func:`load_policy` reads the shared RLModule of a checkpoint written by
:func:`swarm_env.training.rllib.trainer.train`; :class:`RLlibPolicy` follows the policy
protocol of :mod:`swarm_env.policies.base` (``reset(seed)``, ``act(observations, env)``,
deterministic: the Gaussian's mean). Checkpoints contain pickles: load only checkpoints
from a source you trust.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

try:
    import torch
    from ray.rllib.core.columns import Columns
    from ray.rllib.core.rl_module.rl_module import RLModule
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("swarm_env.policies.rllib needs Ray RLlib and torch: pip install -e "
                      f"'.[rllib]' (missing: {exc.name})") from exc

from swarm_env.envs.rllib import ENV_CONFIG_FILE, POLICY_ID
from swarm_env.policies.base import stack_observations

_RLMODULE_SUBDIR = Path("learner_group", "learner", "rl_module")


class RLlibPolicy:
    """Deterministic actions of a trained shared RLlib policy (module docstring).

    ``policy.act({"uav_1": obs, ...}, env)`` (or ``policy({"uav_1": obs, ...})``) returns
    ``{"uav_1": action, ...}`` (float32 arrays in the action space, the Gaussian's mean
    clipped to [-1, 1]); ``policy.actions(obs)`` does the same for an array
    ``(..., obs_dim)``. ``env_kwargs`` are the env keyword arguments
    it was trained with (None when the checkpoint does not record them).
    """

    def __init__(self, module: RLModule, env_kwargs: Mapping[str, Any] | None = None,
                 checkpoint: Path | None = None):
        self.module = module
        self.env_kwargs = None if env_kwargs is None else dict(env_kwargs)
        self.checkpoint = checkpoint
        self.observation_shape = tuple(module.observation_space.shape)
        self._low = np.asarray(module.action_space.low, dtype=np.float32)
        self._high = np.asarray(module.action_space.high, dtype=np.float32)
        self._dist_cls = module.get_inference_action_dist_cls()

    def reset(self, seed: int | None = None) -> None:
        """Nothing to forget: the policy is stateless and deterministic."""

    def act(self, observations: Mapping[str, np.ndarray], env=None) -> dict[str, np.ndarray]:
        """Actions for the live agents (all in one forward pass); ``env`` is not needed."""
        if not observations:
            return {}
        agents = list(observations if env is None else env.agents)
        return dict(zip(agents, self.actions(stack_observations(observations, agents))))

    def actions(self, observations: np.ndarray) -> np.ndarray:
        """Actions for an observation array of shape ``(..., obs_dim)``."""
        obs = np.asarray(observations, dtype=np.float32)
        if obs.shape[-len(self.observation_shape):] != self.observation_shape:
            raise ValueError(f"observations must end in shape {self.observation_shape}, "
                             f"got {obs.shape}")
        lead = obs.shape[:-len(self.observation_shape)]
        flat = torch.from_numpy(obs.reshape((-1,) + self.observation_shape))
        with torch.no_grad():
            out = self.module.forward_inference({Columns.OBS: flat})
            dist = self._dist_cls.from_logits(out[Columns.ACTION_DIST_INPUTS])
            actions = dist.to_deterministic().sample().numpy()
        actions = np.clip(actions, self._low, self._high).astype(np.float32)
        return actions.reshape(lead + self._low.shape)

    def __call__(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``act(observations)``: a dict agent -> observation to a dict agent -> action."""
        return self.act(observations)


def load_policy(checkpoint: str | Path) -> RLlibPolicy:
    """Load the shared policy of an RLlib checkpoint folder (from :func:`train`).

    Accepts the algorithm checkpoint folder or its RLModule folder
    (``learner_group/learner/rl_module/shared``). Raises FileNotFoundError when the path
    does not exist and ValueError when it is not a readable RLlib checkpoint. The files are
    pickles: load only checkpoints from a source you trust.
    """
    path = Path(checkpoint).expanduser()
    if not path.exists():
        raise FileNotFoundError(f"no RLlib checkpoint at {path}")
    if not path.is_dir():
        raise ValueError(f"{path} is not an RLlib checkpoint: expected a folder written by "
                         "train() (with rllib_checkpoint.json)")
    module_dir, root = path / _RLMODULE_SUBDIR / POLICY_ID, path
    if not module_dir.is_dir():
        module_dir, root = path, path.parents[3] if len(path.parents) > 3 else path
    if not (module_dir / "metadata.json").is_file() or \
            not (module_dir / "class_and_ctor_args.pkl").is_file():
        raise ValueError(f"{path} is not an RLlib checkpoint of a '{POLICY_ID}' policy: "
                         f"expected {_RLMODULE_SUBDIR / POLICY_ID} with metadata.json and "
                         "class_and_ctor_args.pkl in it")
    try:
        module = RLModule.from_checkpoint(str(module_dir.resolve()))  # pyarrow: absolute
    except Exception as exc:  # RLlib raises many types for broken files; name the file
        raise ValueError(f"cannot read the RLlib checkpoint {module_dir}: "
                         f"{type(exc).__name__}: {exc}") from exc
    env_kwargs = None
    meta_file = root / ENV_CONFIG_FILE
    if meta_file.is_file():
        try:
            env_kwargs = json.loads(meta_file.read_text())["env_kwargs"]
        except (ValueError, KeyError) as exc:
            raise ValueError(f"cannot read {meta_file}: {exc}") from exc
    return RLlibPolicy(module, env_kwargs, path)


__all__ = ["RLlibPolicy", "load_policy"]
