"""swarm-env as BenchMARL tasks: :class:`SwarmTask`, its task class and yaml configs.

Needs the ``marl`` extra (``pip install -e ".[marl]"``). Importing this module registers
the tasks with BenchMARL (``benchmarl.environments.task_config_registry["swarm/train"]``
and one entry per scenario, plus their hydra schemas), following BenchMARL's documented
extension (``examples/extending/task`` in its repository)::

    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig
    from swarm_env.benchmarl import SwarmTask

    experiment = Experiment(task=SwarmTask.TRAIN.get_from_yaml(),
                            algorithm_config=MappoConfig.get_from_yaml(),
                            model_config=MlpConfig.get_from_yaml(),
                            critic_model_config=MlpConfig.get_from_yaml(),
                            seed=0, config=ExperimentConfig.get_from_yaml())
    experiment.run()

Tasks: ``TRAIN``, the training distribution (the final phase of the default curriculum of
:mod:`swarm_env.training.distribution`, as SB3 trains: one strike of 4 interior UAVs, 30 s
episodes, no coverage reward; its yaml is generated from there), and
one per named scenario of :mod:`swarm_env.scenarios` (``PAPER``, ``SINGLE``, ...) played on
its held-out seeds :data:`~swarm_env.scenarios.EVAL_SEEDS`. A task config
(:class:`TaskConfig`, ``conf/task/swarm/<name>.yaml``) has ``scenario``, ``seeds`` and
``env`` (``parallel_env`` keyword arguments); BenchMARL's ``num_envs`` becomes the number of
swarms of one batched :class:`~swarm_env.envs.torchrl.SwarmTorchRLEnv`.

The communication scenarios (``LOSSY``, ``DELAYED``, ``JAMMED``, ``PARTITIONED``,
``LOCAL_SINGLE`` ... ``LOCAL_OVERLOAD``: :data:`swarm_env.scenarios.COMM_SCENARIOS`, the
yaml's ``scenario`` spelled with a hyphen, ``local-single``) are tasks the same way.

The repair ladder (``REPAIR_ONE``, ``REPAIR_THREE``, ``REPAIR_CLUSTER``, ``REPAIR_SUITE``,
``REPAIR_LOCAL``:
:data:`swarm_env.training.distribution.REPAIR_TASKS`) is the task variant standard MARL
learns from scratch, with its tuned recipe (:mod:`swarm_env.training.benchmarl.recipe`)
shipped as this package's hydra configs and loaded by :func:`tuned_configs`::

    algorithm, experiment, model = tuned_configs("ippo")
    run = Experiment(task=SwarmTask.REPAIR_SUITE.get_from_yaml(), algorithm_config=algorithm,
                     model_config=model, critic_model_config=model, seed=0, config=experiment)
    lock_env_specs(run)  # optional: the same data, a 1.06-1.24x faster collection
    run.run()

The hydra runner: ``python -m swarm_env.benchmarl algorithm=ippo task=swarm/repair_suite``
(BenchMARL's ``benchmarl/run.py`` with this package's config folder first on the search
path, so every BenchMARL override works; its defaults are the tuned recipe, and
``experiment=base_experiment model=layers/mlp model@critic_model=layers/mlp`` gives
BenchMARL's own).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:
    from benchmarl.environments import _task_class_registry, task_config_registry
    from benchmarl.environments.common import Task, TaskClass
    from benchmarl.utils import _read_yaml_config
    from torchrl.data import Composite
    from torchrl.envs import EnvBase
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("swarm_env.benchmarl needs BenchMARL and TorchRL: pip install -e "
                      f"'.[marl]' (missing: {exc.name})") from exc

from swarm_env.envs.torchrl import SwarmTorchRLEnv
from swarm_env.scenarios import COMM_SCENARIOS, SCENARIOS, TRAINING_SCENARIOS
from swarm_env.training.benchmarl.algorithms import ActiveIppoConfig
from swarm_env.training.benchmarl.experiments import lock_env_specs

ENV_NAME = "swarm"
"""The environment's name in BenchMARL (``task=swarm/<task>``)."""
CONF_DIR = Path(__file__).resolve().parent / "conf"
"""This package's hydra config folder: ``config.yaml`` and ``task/swarm/<task>.yaml``."""


@dataclass
class TaskConfig:
    """A swarm task's config (the yaml's fields; BenchMARL's typed task schema)."""

    scenario: str | None = None  # a (training) scenario of swarm_env.scenarios, or None
    seeds: list[int] | None = None  # episode seeds (None: the scenario's EVAL_SEEDS)
    env: dict[str, Any] = field(default_factory=dict)  # parallel_env keyword arguments

    def check(self) -> dict:
        """The config as a dict; ValueError naming a bad field or scenario."""
        names = [*SCENARIOS, *COMM_SCENARIOS, *TRAINING_SCENARIOS]
        if self.scenario is not None and self.scenario not in names:
            raise ValueError(f"TaskConfig.scenario: unknown scenario {self.scenario!r}; "
                             f"choose from {', '.join(names)}")
        if not isinstance(self.env, dict):
            raise ValueError(f"TaskConfig.env must be a mapping of parallel_env keyword "
                             f"arguments (got {self.env!r})")
        return {"scenario": self.scenario,
                "seeds": None if self.seeds is None else list(self.seeds),
                "env": dict(self.env)}


def _check_config(config: dict | None) -> dict:
    config = {} if config is None else dict(config)
    names = {f.name for f in dataclasses.fields(TaskConfig)}
    unknown = sorted(set(config) - names)
    if unknown:
        raise ValueError(f"unknown swarm task config field(s) {unknown}; the fields are "
                         f"{sorted(names)}")
    return TaskConfig(**config).check()


class SwarmTaskClass(TaskClass):
    """How BenchMARL builds and reads a swarm task (BenchMARL's ``TaskClass`` interface)."""

    def __init__(self, name: str, config: dict[str, Any] | None):
        super().__init__(name, _check_config(config))

    def get_env_fun(self, num_envs: int, continuous_actions: bool, seed: int | None,
                    device) -> Callable[[], EnvBase]:
        """A function making a :class:`SwarmTorchRLEnv` of ``num_envs`` swarms."""
        if not continuous_actions:
            raise ValueError("swarm tasks have continuous actions only (the acceleration "
                             "Box); use an algorithm with continuous actions")
        config = copy.deepcopy(self.config)
        return lambda: SwarmTorchRLEnv(num_swarms=num_envs, scenario=config["scenario"],
                                       seeds=config["seeds"], seed=seed, device=device,
                                       **config["env"])

    def supports_continuous_actions(self) -> bool:
        """True: the env's actions are a Box [-1, 1]^act_dim."""
        return True

    def supports_discrete_actions(self) -> bool:
        """False."""
        return False

    def has_render(self, env: EnvBase) -> bool:
        """False: BenchMARL's video logging is not wired (swarm_env.evaluation.video is)."""
        return False

    def max_steps(self, env: EnvBase) -> int:
        """Control steps of one episode (``max_cycles``)."""
        return int(env.max_steps)

    def group_map(self, env: EnvBase) -> dict[str, list[str]]:
        """One group: ``uav`` (``uav_1`` .. ``uav_N``) or, with ``learners="repair"``,
        ``repair`` (``repair_1`` .. ``repair_K``)."""
        return {env.group: list(env.agent_names)}

    def observation_spec(self, env: EnvBase) -> Composite:
        """``(group, observation)`` (unbatched: [K, obs_dim]); the mask, the info and the
        state are not policy inputs."""
        spec = env.full_observation_spec_unbatched.clone()
        for key in ((env.group, "mask"), (env.group, "info"), "state"):
            del spec[key]
        return spec

    def info_spec(self, env: EnvBase) -> Composite | None:
        """``(group, info)``: each agent's weighted reward terms of the step (BenchMARL
        logs their means)."""
        info = env.full_observation_spec_unbatched[(env.group, "info")].clone()
        return Composite({env.group: Composite({"info": info}, shape=info.shape)})

    def state_spec(self, env: EnvBase) -> Composite | None:
        """``state`` ([state_dim], the global state) for centralised critics; None for
        the repair roles, whose centralised critic reads every role's observation
        instead (the global state cannot tell which role is idle)."""
        if env.group != "uav":
            return None
        return Composite({"state": env.full_observation_spec_unbatched["state"].clone()})

    def action_spec(self, env: EnvBase) -> Composite:
        """``(group, action)`` (unbatched: [K, act_dim])."""
        return env.full_action_spec_unbatched.clone()

    def action_mask_spec(self, env: EnvBase) -> Composite | None:
        """None: every action is allowed (dead UAVs' actions are ignored)."""
        return None

    @staticmethod
    def env_name() -> str:
        """``swarm``."""
        return ENV_NAME


class SwarmTask(Task):
    """The swarm tasks: the training distribution and the named scenarios (module doc)."""

    TRAIN = None
    PAPER = None
    SINGLE = None
    SEVERAL = None
    CLUSTER = None
    LEADING = None
    OVERLOAD = None
    REPEATED = None
    REPAIR_ONE = None
    REPAIR_THREE = None
    REPAIR_CLUSTER = None
    REPAIR_SUITE = None
    REPAIR_LOCAL = None
    LOSSY = None
    DELAYED = None
    JAMMED = None
    PARTITIONED = None
    LOCAL_SINGLE = None
    LOCAL_SEVERAL = None
    LOCAL_CLUSTER = None
    LOCAL_LEADING = None
    LOCAL_REPEATED = None
    LOCAL_OVERLOAD = None

    @staticmethod
    def associated_class():
        """:class:`SwarmTaskClass`."""
        return SwarmTaskClass

    def get_from_yaml(self, path: str | None = None) -> SwarmTaskClass:
        """The task with its config from ``path`` (default: this package's
        ``conf/task/swarm/<name>.yaml``), checked against :class:`TaskConfig`."""
        if path is None:
            path = str(CONF_DIR / "task" / ENV_NAME / f"{self.name.lower()}.yaml")
        return self.get_task(_read_yaml_config(path))

    def get_task(self, config: dict[str, Any] | None = None) -> SwarmTaskClass:
        """The task with ``config`` (a :class:`TaskConfig` dict; None: the yaml's)."""
        if config is None:
            return self.get_from_yaml()
        return SwarmTaskClass(name=self.name, config=config)


def _register() -> None:
    """Put the tasks into BenchMARL's registries (and hydra's config store, if present)."""
    for task in SwarmTask:
        name = f"{ENV_NAME}/{task.name.lower()}"
        task_config_registry[name] = task
        _task_class_registry[name.replace("/", "_")] = TaskConfig
    try:
        from hydra.core.config_store import ConfigStore
    except ImportError:  # pragma: no cover - hydra comes with benchmarl's extras
        return
    store = ConfigStore.instance()
    store.store(name="swarm_ippo_config", group="algorithm", node=ActiveIppoConfig)
    for task in SwarmTask:
        store.store(name=f"{ENV_NAME}_{task.name.lower()}_config", group="task",
                    node=TaskConfig)


_register()

def tuned_configs(algorithm: str):
    """The repair ladder's tuned recipe for ``algorithm`` (``mappo``, ``ippo``, ``masac``):
    BenchMARL's algorithm config, ``ExperimentConfig`` and ``MlpConfig`` (actors and
    critics) from this package's config files."""
    from benchmarl.algorithms import MappoConfig, MasacConfig
    from benchmarl.experiment import ExperimentConfig
    from benchmarl.models import MlpConfig

    from swarm_env.training.benchmarl.recipe import CONFIG_FILES

    classes = {"mappo": MappoConfig, "ippo": ActiveIppoConfig, "masac": MasacConfig}
    if algorithm not in classes:
        raise ValueError(f"unknown algorithm {algorithm!r}; the recipe has "
                         f"{', '.join(classes)}")
    return (classes[algorithm].get_from_yaml(str(CONF_DIR / CONFIG_FILES[algorithm])),
            ExperimentConfig.get_from_yaml(str(CONF_DIR / CONFIG_FILES["experiment"])),
            MlpConfig.get_from_yaml(str(CONF_DIR / CONFIG_FILES["model"])))


__all__ = ["CONF_DIR", "ENV_NAME", "SwarmTask", "SwarmTaskClass", "TaskConfig",
           "lock_env_specs", "tuned_configs"]
