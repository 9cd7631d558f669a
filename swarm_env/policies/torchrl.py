"""A TorchRL or BenchMARL actor as a swarm policy (the protocol of :mod:`.base`).

Needs the ``marl`` extra. :class:`TorchRLPolicy` wraps any ``TensorDictModule`` that maps
``("uav", "observation")`` [..., N, obs_dim] to ``("uav", "action")`` [..., N, act_dim]
(a BenchMARL ``experiment.policy``, say) and runs it deterministically (TorchRL's
``ExplorationType.DETERMINISTIC``: the mode of the action distribution), so that a
trained actor plays :func:`swarm_env.evaluation.runner.run_episode` exactly like CCC.
Dead UAVs are fed zero observations, as :class:`swarm_env.envs.torchrl.SwarmTorchRLEnv`
gives them during training. An actor of the repair roles (``learners="repair"``, group
``repair`` of ``team_size`` agents) acts for every UAV that would hold a role in training
(:class:`~swarm_env.envs.roles.RepairRoles` with a role for every UAV, so no surplus UAV
waits for one), fed to the actor in teams of ``team_size`` (its agent count: the actor is
shared by the roles and each role reads its own observation, so the split changes nothing);
every other UAV flies the layer's formation law. :func:`load_benchmarl_policy` restores the
actor of a BenchMARL checkpoint (a file, an exported model folder or a run folder: the
newest checkpoint that loads) without writing anything beside it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

try:
    import torch
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("swarm_env.policies.torchrl needs TorchRL: pip install -e '.[marl]' "
                      f"(missing: {exc.name})") from exc

from swarm_env.envs.layers.registry import layer_settings as settings_of_layer
from swarm_env.envs.roles import RepairRoles, make_learners, roles_for
from swarm_env.policies.layered import PolicyLayer
from swarm_env.sim.local_observation import split_heard


class TorchRLPolicy:
    """Deterministic actions of a TorchRL actor over the ``uav`` group (module docstring).

    ``module``: a TensorDictModule reading ``(group, "observation")`` (and ``"state"``,
    ``(group, "mask")`` if it asks for them) and writing ``(group, "action")``.
    ``action_layer``/``layer_settings``: the action layer the actor was trained through
    (the env's arguments of the same names; ``residual_scale``/``shift_settings``, their
    older spellings, are accepted too); its learned actions are mapped to env actions
    here, so evaluate it on the plain env (no ``wrap``). ``learners``/``team_size``: the
    agents it was trained as (module docstring; ``group`` follows them by default).
    """

    def __init__(self, module, *, group: str | None = None,
                 device: str | torch.device = "cpu", action_layer: str = "raw",
                 layer_settings: dict | None = None, learners: str = "uav",
                 team_size: int | None = None, **legacy):
        view = make_learners(learners, 1, max(team_size or 1, 1), team_size)  # checks both
        self.module = module
        self.group = view.group if group is None else group
        self.learners, self.team_size = learners, team_size
        self.device = torch.device(device)
        self.action_layer = action_layer
        self.settings = settings_of_layer(action_layer, layer_settings, owner="TorchRLPolicy",
                                          **legacy)
        self._layer = PolicyLayer(self.settings)
        self._roles: RepairRoles | None = None  # the acting UAVs of the repair roles
        in_keys = getattr(module, "in_keys", [(self.group, "observation")])
        self._keys = {k if isinstance(k, str) else tuple(k) for k in in_keys}

    def reset(self, seed: int | None = None) -> None:
        """Forget the last episode's repair roles (the actor is stateless and
        deterministic)."""
        self._roles = None

    def act(self, observations: Mapping[str, np.ndarray], env) -> dict[str, np.ndarray]:
        """Actions {agent: (act_dim,) float32 in [-1, 1]} for the live agents of ``env``."""
        agents = list(env.agents)
        if not agents:
            return {}
        full, live, cand = self._layer.observe(env, observations, agents)
        mask = np.zeros(full.shape[:2], dtype=bool)
        mask[0, live] = True
        full[~mask] = 0.0  # as SwarmTorchRLEnv gives dead UAVs
        if self.learners == "repair":
            learned = self._role_actions(env, full[0])
        else:
            data = {**self._inputs(full), (self.group, "mask"): torch.from_numpy(mask)}
            if "state" in self._keys:
                data["state"] = torch.from_numpy(np.asarray(env.state(), np.float32)[None])
            learned = self.actions(TensorDict(data, batch_size=[1]).to(self.device))[0]
        actions = self._layer.actions(env, agents, np.clip(learned, -1.0, 1.0)[live], cand)
        return {a: v.astype(np.float32) for a, v in actions.items()}

    def _role_actions(self, env, obs: np.ndarray) -> np.ndarray:
        """Learned actions (N, k) of the UAVs holding repair roles (zeros elsewhere) from
        every UAV's observation (N, D): the actor on teams of ``team_size``."""
        geo = env.unwrapped.geometry.batched()
        n, k = obs.shape[0], int(self.team_size)
        if self._roles is None:
            self._roles = roles_for(env.unwrapped.config, 1, n)
            self._roles.reset(np.arange(1), geo)
        else:
            self._roles.update(geo)
        holders = self._roles.member[0][self._roles.member[0] >= 0]
        out = np.zeros((n, self._layer.layer(env).action_dim))
        if holders.size:
            teams = -(-holders.size // k)
            team_obs = np.zeros((teams * k, obs.shape[-1]), np.float32)
            team_obs[:holders.size] = obs[holders]
            data = {**self._inputs(team_obs.reshape(teams, k, -1)),
                    (self.group, "mask"): torch.from_numpy(
                        (np.arange(teams * k) < holders.size).reshape(teams, k))}
            td = TensorDict(data, batch_size=[teams]).to(self.device)
            out[holders] = self.actions(td).reshape(teams * k, -1)[:holders.size]
        return out

    def _inputs(self, obs: np.ndarray) -> dict:
        """The actor's observation entries from full observations (..., D): the
        observation, or (an actor trained with ``neighbour_sets``) its own entries and
        the heard-neighbour set."""
        if (self.group, "neighbours") not in self._keys:
            return {(self.group, "observation"): torch.from_numpy(obs)}
        own, heard = split_heard(obs)
        return {(self.group, "observation"): torch.from_numpy(own),
                (self.group, "neighbours"): torch.from_numpy(heard)}

    def actions(self, td: TensorDict) -> np.ndarray:
        """The module's deterministic ``(group, "action")`` for a tensordict, as numpy."""
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            out = self.module(td)
        return out.get((self.group, "action")).detach().cpu().numpy()


CHECKPOINT_GLOB = "checkpoint_*.pt"
"""The file names of BenchMARL's checkpoints (``checkpoint_<frames>.pt``)."""


def checkpoint_frames(path: Path) -> int:
    """The frame count in a checkpoint's name (``checkpoint_<frames>.pt``), -1 if none."""
    tail = path.stem.rpartition("_")[2]
    return int(tail) if tail.isdigit() else -1


def checkpoints(folder: str | Path) -> list[Path]:
    """The BenchMARL checkpoints of ``folder``, newest (most frames) first: those of an
    experiment folder or an exported model (``folder/checkpoints/``) and of a run folder
    holding experiment folders (``folder/*/checkpoints/``)."""
    folder = Path(folder)
    found = [*folder.glob(f"checkpoints/{CHECKPOINT_GLOB}"),
             *folder.glob(f"*/checkpoints/{CHECKPOINT_GLOB}")]
    return sorted(found, key=lambda f: -checkpoint_frames(f))


def latest_checkpoint(folder: str | Path, notify=None) -> Path | None:
    """The newest checkpoint of ``folder`` (:func:`checkpoints`) that loads, falling back
    past damaged ones (``notify(message)`` hears about each one skipped), or None."""
    for path in checkpoints(folder):
        try:
            torch.load(path, map_location="cpu", weights_only=False)
        except Exception as exc:  # noqa: BLE001 - any failure to load: a damaged file
            if notify:
                notify(f"skipping the damaged checkpoint {path.name} ({type(exc).__name__})")
            continue
        return path
    return None


def benchmarl_checkpoint(path: str | Path) -> Path:
    """The checkpoint file ``path`` names: a ``checkpoint_*.pt`` file with ``config.pkl``
    two folders above it, or the newest checkpoint that loads in a folder
    (:func:`latest_checkpoint`: an exported model, an experiment or a run folder).
    FileNotFoundError for a missing path, ValueError for one that holds no checkpoint."""
    path = Path(path).expanduser()
    if not path.exists():
        raise FileNotFoundError(f"no BenchMARL checkpoint file at {path}")
    if path.is_dir():
        found = latest_checkpoint(path)
        if found is None:
            raise ValueError(f"{path} holds no BenchMARL checkpoint that loads (looked for "
                             f"checkpoints/{CHECKPOINT_GLOB} and */checkpoints/"
                             f"{CHECKPOINT_GLOB})")
        path = found
    if not (path.parent.parent / "config.pkl").is_file():
        raise ValueError(f"{path} is not a BenchMARL checkpoint: expected config.pkl in "
                         f"{path.parent.parent}")
    return path


RELOAD_PATCH = {"loggers": [], "create_json": False, "restore_map_location": "cpu",
                "sampling_device": "cpu", "train_device": "cpu", "buffer_device": "cpu",
                "checkpoint_interval": 0, "checkpoint_at_end": False}
"""ExperimentConfig fields a reload for playing overrides: no loggers, no checkpoints,
everything on the CPU (``save_folder`` goes to a scratch folder)."""


def reload_experiment(checkpoint: str | Path):
    """The BenchMARL ``Experiment`` of a checkpoint file (:func:`benchmarl_checkpoint`),
    rebuilt by ``Experiment.reload_from_file`` with :data:`RELOAD_PATCH` and a scratch
    ``save_folder`` deleted afterwards, so nothing is written beside the checkpoint and
    the folder it was trained in need not exist; BenchMARL's messages go to stderr."""
    import contextlib
    import sys
    import tempfile

    from benchmarl.experiment import Experiment

    path = benchmarl_checkpoint(checkpoint).resolve()
    with tempfile.TemporaryDirectory(prefix="swarm-benchmarl-reload-") as scratch, \
            contextlib.redirect_stdout(sys.stderr):
        return Experiment.reload_from_file(
            str(path), experiment_patch={**RELOAD_PATCH, "save_folder": scratch})


def load_benchmarl_policy(checkpoint: str | Path, group: str | None = None) -> TorchRLPolicy:
    """The actor of a BenchMARL checkpoint as a swarm policy.

    ``checkpoint``: a ``<experiment>/checkpoints/checkpoint_*.pt`` file, or a folder holding
    checkpoints (an exported model of :func:`swarm_env.training.benchmarl.export.
    export_model`, an experiment folder or a benchmark run folder: the newest one that
    loads). Rebuilds the experiment (:func:`reload_experiment`: it needs the ``config.pkl``
    BenchMARL writes two folders above the checkpoint, and the task class,
    ``swarm_env.benchmarl``, importable) and wraps its policy with the task's action layer
    and learners (``group``: default, the task's). FileNotFoundError when the path is
    missing, ValueError when it holds no checkpoint; the files are pickles: load only
    checkpoints from a source you trust.
    """
    experiment = reload_experiment(checkpoint)
    env_kwargs = dict(experiment.task.config.get("env", {}))
    legacy = {k: env_kwargs[k] for k in ("residual_scale", "shift_settings") if k in env_kwargs}
    policy = TorchRLPolicy(experiment.policy, group=group,
                           action_layer=env_kwargs.get("action_layer", "raw"),
                           layer_settings=env_kwargs.get("layer_settings"),
                           learners=env_kwargs.get("learners", "uav"),
                           team_size=env_kwargs.get("team_size"), **legacy)
    experiment.close()  # the collector's envs; the actor lives on in the policy
    return policy


__all__ = ["CHECKPOINT_GLOB", "RELOAD_PATCH", "TorchRLPolicy", "benchmarl_checkpoint",
           "checkpoint_frames", "checkpoints", "latest_checkpoint", "load_benchmarl_policy",
           "reload_experiment"]
