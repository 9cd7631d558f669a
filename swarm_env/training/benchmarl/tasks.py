"""The BenchMARL tasks the MARL benchmark and its throughput bench run on, by name.

- ``train``: the native swarm task on the training distribution (``SwarmTask.TRAIN`` of
  :mod:`swarm_env.benchmarl`, the batched engine as a TorchRL env), looked up in
  BenchMARL's task registry (``swarm/train``), which importing ``swarm_env.benchmarl``
  fills: this layer does not import the package face. Needs the ``marl`` extra.
- ``wrapped``: the same env through TorchRL's ``PettingZooWrapper`` around
  ``swarm_env.parallel_env()`` (one swarm per env, stepped in Python, batches simulated by
  BenchMARL with a ``SerialEnv``): the route the native env is measured against. The
  wrapper cannot take the env's nested ``infos`` (dicts of dicts), so they are dropped.
- ``vmas-navigation``: VMAS ``navigation`` with 36 agents (BenchMARL's own task), the
  vectorised reference of the throughput bench.
- ``repair_one``, ``repair_three``, ``repair_cluster``, ``repair_suite``: the repair ladder
  (``swarm/repair_*``, :data:`swarm_env.training.distribution.REPAIR_TASKS`).
- the communication scenarios' tasks (``swarm/lossy``, ``swarm/delayed``, ``swarm/jammed``,
  ``swarm/partitioned``, ``swarm/local_<suite scenario>``: :data:`COMM_TASKS`) are
  registered by ``swarm_env.benchmarl`` like the scenario tasks, with generated yamls.

:func:`get_task` turns a name into a BenchMARL ``TaskClass``; a name outside ``TASKS``
is a ValueError naming the valid ones, a missing library an ImportError naming the extra.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping

from swarm_env.scenarios import COMM_SCENARIOS
from swarm_env.training.distribution import REPAIR_TASKS, train_task_env

REPAIR_TASK_NAMES = tuple(REPAIR_TASKS)
COMM_TASKS = {name.replace("-", "_"): name for name in COMM_SCENARIOS}
"""BenchMARL task name -> communication scenario (``swarm/lossy``, ``swarm/local_single``,
...: task names cannot hold a hyphen), each on its held-out seeds."""
TASKS = ("train", "wrapped", "vmas-navigation", *REPAIR_TASK_NAMES)
MARL_EXTRA = "pip install 'swarm-env[marl]'"
TASK_YAML_DIR = "swarm_env/benchmarl/conf/task/swarm"
TRAIN_TASK_YAML = f"{TASK_YAML_DIR}/train.yaml"
"""Where the ``swarm/train`` task config lives (from the repository root):
``tools/gen_docs.py`` writes it from :func:`train_task_yaml`, and its ``--check`` (run
by the tests) fails when the file differs. The scenario tasks' configs beside it
(``<scenario>.yaml``) come from :func:`scenario_task_yaml` the same way."""


def _require_benchmarl():
    """Import benchmarl, or ImportError naming the ``marl`` extra."""
    try:
        import benchmarl  # noqa: F401
        import torchrl  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"the MARL benchmark needs benchmarl and torchrl: {MARL_EXTRA} "
                          f"({exc})") from exc


def registered_task(name: str):
    """The BenchMARL task enum member registered as ``name`` (``swarm/train``: importing
    ``swarm_env.benchmarl`` registers the swarm tasks, as BenchMARL's extension does; the
    entry points ``agents/marl_benchmark.py`` and ``bench/bench_marl.py`` import it).
    ImportError saying what to import when it is not registered."""
    from benchmarl.environments import task_config_registry

    if name not in task_config_registry:
        raise ImportError(f"BenchMARL task {name!r} is not registered: import "
                          "swarm_env.benchmarl first (it registers the swarm tasks)")
    return task_config_registry[name]


def get_task(name: str, config: dict | None = None):
    """The BenchMARL TaskClass called ``name`` (one of ``TASKS``); ``config`` overrides its
    defaults (env arguments for the swarm tasks, task fields for VMAS)."""
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; choose from {', '.join(TASKS)}")
    _require_benchmarl()
    config = dict(config or {})
    if name == "train" or name in REPAIR_TASKS:
        task = registered_task(f"swarm/{name}").get_task()
        task.config["env"].update(config)
        return task
    if name == "wrapped":  # the training distribution's env arguments, as the native task
        config = {**registered_task("swarm/train").get_task().config["env"], **config}
        from swarm_env.training.benchmarl.wrapped import WrappedSwarmClass
        return WrappedSwarmClass("WRAPPED", config)
    from benchmarl.environments import VmasTask
    task = VmasTask.NAVIGATION.get_task()
    task.config.update({"n_agents": 36, **config})
    return task


def train_task_config() -> dict:
    """The ``swarm/train`` task config (a ``TaskConfig`` of :mod:`swarm_env.benchmarl`): no
    scenario, no fixed seeds, the env of :func:`~swarm_env.training.distribution.
    train_task_env` (the training distribution's final phase)."""
    return {"scenario": None, "seeds": None, "env": train_task_env()}


def _yaml_scalar(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return ".nan" if math.isnan(value) else ("-.inf" if value < 0 else ".inf")
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str) and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_-]*", value) and \
            value.lower() not in ("null", "true", "false", "yes", "no", "on", "off"):
        return value
    return json.dumps(value)  # a quoted string, a list or {}: JSON is YAML's flow style


def _yaml_lines(mapping: Mapping, indent: int = 0) -> list[str]:
    lines = []
    for key, value in mapping.items():
        pad = " " * indent
        if isinstance(value, Mapping) and value:
            lines += [f"{pad}{key}:", *_yaml_lines(value, indent + 2)]
        else:
            lines.append(f"{pad}{key}: {_yaml_scalar(value)}")
    return lines


def train_task_yaml() -> str:
    """The text of :data:`TRAIN_TASK_YAML`: hydra's defaults list, then
    :func:`train_task_config` as YAML."""
    return "\n".join([
        "# The training distribution's final phase (swarm_env.training.distribution, the SB3",
        "# default TrainConfig's last curriculum phase). Generated by tools/gen_docs.py: edit",
        "# the Python definition, then run it.",
        "defaults:", "  - swarm_train_config", "  - _self_", "",
        *_yaml_lines(train_task_config())]) + "\n"


def repair_task_yaml(name: str) -> str:
    """The text of ``<TASK_YAML_DIR>/<name>.yaml`` for the repair rung ``name``
    (:data:`swarm_env.training.distribution.REPAIR_TASKS`)."""
    from swarm_env.training.distribution import repair_task_env

    return "\n".join([
        f"# The repair ladder's rung '{name}' (swarm_env.training.distribution.REPAIR_TASKS):",
        "# the repair roles of a training scenario, through the residual layer. Generated by",
        "# tools/gen_docs.py: edit the Python definition, then run it.",
        "defaults:", f"  - swarm_{name}_config", "  - _self_", "",
        *_yaml_lines(repair_task_env(name))]) + "\n"


def scenario_task_yaml(name: str, task: str | None = None) -> str:
    """The text of ``<TASK_YAML_DIR>/<task>.yaml``: the task ``task`` (default: ``name``)
    of scenario ``name`` on its held-out seeds."""
    task = task or name
    source = "COMM_SCENARIOS" if name in COMM_SCENARIOS else "SCENARIOS"
    return "\n".join([
        f"# The '{name}' scenario of swarm_env.scenarios on its held-out seeds (seeds: null = "
        "EVAL_SEEDS).",
        f"# Generated by tools/gen_docs.py from swarm_env.scenarios.{source}.",
        "defaults:", f"  - swarm_{task}_config", "  - _self_", "",
        f"scenario: {name}", "seeds: null", "env: {}"]) + "\n"


__all__ = ["COMM_TASKS", "MARL_EXTRA", "REPAIR_TASK_NAMES", "TASKS", "TASK_YAML_DIR",
           "TRAIN_TASK_YAML", "get_task", "registered_task", "repair_task_yaml",
           "scenario_task_yaml", "train_task_config", "train_task_yaml"]
