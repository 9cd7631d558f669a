"""The tuned recipe of the repair ladder: one set of BenchMARL settings for every rung.

MAPPO, IPPO and MASAC learn the repair tasks (``swarm/repair_*``,
:data:`swarm_env.training.distribution.REPAIR_TASKS`) with these settings; docs/learning.md
says how they were found and what they give. They are BenchMARL configs: the experiment
(budget, batch sizes, optimiser), each algorithm's loss settings and the MLP of actors and
critics. This module is their one definition: ``tools/gen_docs.py`` writes them as the
package's hydra configs (``conf/experiment/swarm_repair.yaml``,
``conf/algorithm/{mappo,ippo,masac}.yaml``, ``conf/model/layers/swarm_mlp.yaml``), which
``python -m swarm_env.benchmarl algorithm=ippo task=swarm/repair_suite`` uses by default,
and :func:`swarm_env.benchmarl.tuned_configs` loads the same files for the ``Experiment``
API. Imports no learning library.

Why these values (measured on ``repair_suite``, docs/learning.md): per-agent rewards and
roles make the problem a short-horizon navigation task, so BenchMARL's default learning
rate (5e-5) is 6x too slow; 6,000 frames per iteration from 30 swarms keep every rung's
rare strikes in each batch; 8 passes of 1,000-frame minibatches; GAE lambda 0.95.
"""

from __future__ import annotations

from collections.abc import Mapping

from swarm_env.scenarios import VALIDATION_SEEDS
from swarm_env.training.benchmarl.scoring import LOCAL_REFERENCES

EXPERIMENT = {
    "sampling_device": "cpu",
    "train_device": "cpu",
    "buffer_device": "cpu",
    "share_policy_params": True,
    "prefer_continuous_actions": True,
    "collect_with_grad": False,
    "parallel_collection": False,
    "gamma": 0.99,
    "lr": 0.0003,
    "adam_eps": 0.000001,
    "adam_extra_kwargs": {},
    "clip_grad_norm": True,
    "clip_grad_val": 5,
    "soft_target_update": True,
    "polyak_tau": 0.005,
    "hard_target_update_frequency": 5,
    "exploration_eps_init": 0.8,
    "exploration_eps_end": 0.01,
    "exploration_anneal_frames": None,
    "max_n_iters": None,
    "max_n_frames": 3_000_000,
    "on_policy_collected_frames_per_batch": 6000,
    "on_policy_n_envs_per_worker": 30,
    "on_policy_n_minibatch_iters": 8,
    "on_policy_minibatch_size": 1000,
    "off_policy_collected_frames_per_batch": 6000,
    "off_policy_n_envs_per_worker": 30,
    "off_policy_n_optimizer_steps": 100,
    "off_policy_train_batch_size": 512,
    "off_policy_memory_size": 300_000,
    "off_policy_init_random_frames": 0,
    "off_policy_use_prioritized_replay_buffer": False,
    "off_policy_prb_alpha": 0.6,
    "off_policy_prb_beta": 0.4,
    "evaluation": False,
    "render": False,
    "evaluation_interval": 120_000,
    "evaluation_episodes": 10,
    "evaluation_deterministic_actions": True,
    "evaluation_static": False,
    "loggers": ["csv"],
    "project_name": "benchmarl",
    "wandb_extra_kwargs": {},
    "create_json": False,
    "save_folder": None,
    "restore_file": None,
    "restore_map_location": None,
    "checkpoint_interval": 300_000,
    "checkpoint_at_end": True,
    "keep_checkpoints_num": 2,
    "exclude_buffer_from_checkpoint": True,
}
"""BenchMARL ``ExperimentConfig`` fields of the recipe (BenchMARL's evaluation off: the
benchmark scores policies through the project's episode runner)."""

_PPO = {"share_param_critic": True, "clip_epsilon": 0.2, "entropy_coef": 0.0,
        "critic_coef": 1.0, "loss_critic_type": "l2", "lmbda": 0.95,
        "scale_mapping": "biased_softplus_1.0", "use_tanh_normal": True,
        "minibatch_advantage": False}
ALGORITHMS = {
    # MAPPO's centralised critic with shared parameters gives every role the same value (one
    # output for the team's concatenated observations), a poor baseline for per-role rewards:
    # with it MAPPO did not repair at all in 300k frames (docs/benchmark.md); one critic per
    # role, each on the team's observations
    "mappo": {**_PPO, "share_param_critic": False},
    # BenchMARL's IPPO (ActiveIppo with active_only false). active_only=true, the update on
    # the active roles' steps only, is a 2.0-2.5x faster update but learned worse: on 5
    # seeds its policies collided about 6x as often; at lr 1e-4 they did not, but restored
    # fewer strikes at 300k frames (docs/benchmark.md)
    "ippo": dict(_PPO),
    # the same per-role critic for MASAC: BenchMARL's shared centralised Q gives every role
    # one value of the team's observations and actions. Entropy weight 0.01, not 1: a
    # role's rewards are a few hundredths per step, so at alpha 1 the entropy bonus outweighed
    # them 100 to 1 and the policy stayed at maximal entropy for 150k frames (docs/benchmark.md)
    "masac": {"share_param_critic": False, "num_qvalue_nets": 2, "loss_function": "l2",
              "delay_qvalue": True, "target_entropy": "auto", "discrete_target_entropy_weight":
              0.2, "alpha_init": 0.01, "min_alpha": None, "max_alpha": None,
              "fixed_alpha": False, "scale_mapping": "biased_softplus_1.0",
              "use_tanh_normal": True, "coupled_discrete_values": True},
}
"""Each algorithm's BenchMARL config fields (``MappoConfig``, ``IppoConfig``, ``MasacConfig``)."""

MODEL = {"name": "mlp", "num_cells": [128, 128], "layer_class": "torch.nn.Linear",
         "activation_class": "torch.nn.Tanh", "activation_kwargs": None, "norm_class": None,
         "norm_kwargs": None, "num_feature_dims": 1}
"""The MLP of actors and critics (BenchMARL ``MlpConfig``)."""

GRAPH_MODEL = {"name": "deepsets", "aggr": "sum", "local_nn_num_cells": [64],
               "local_nn_activation_class": "torch.nn.Tanh", "out_features_local_nn": 64,
               "global_nn_num_cells": [128, 128],
               "global_nn_activation_class": "torch.nn.Tanh"}
"""The graph network of the local-information rung (``repair_local``; BenchMARL
``DeepsetsConfig``): each heard neighbour's message (flag, position, velocity, age)
through a shared [64] encoder to 64 features, summed over the four links (a neighbour not
heard sends zeros), then a [128, 128] MLP on the sum and the UAV's own entries: one round
of message passing over the sim's links per control step."""

CONFIG_FILES = {"experiment": "experiment/swarm_repair.yaml",
                **{name: f"algorithm/{name}.yaml" for name in ALGORITHMS},
                "model": "model/layers/swarm_mlp.yaml",
                "graph_model": "model/layers/swarm_graph.yaml"}
"""Recipe part -> its hydra config file, relative to the package's ``conf`` folder."""
_SCHEMAS = {"experiment": "experiment_config", "mappo": "mappo_config",
            "ippo": "swarm_ippo_config", "masac": "masac_config"}  # the model has none


LOCAL_TASK = {"model": "graph", "scenarios": ("lossy", "delayed", "jammed", "partitioned"),
              "references": LOCAL_REFERENCES}
"""What the local-information rung ``repair_local`` changes in the recipe: the graph
network (:data:`GRAPH_MODEL`), scored on the four degraded-link scenarios next to the
oracle CCC, the distributed CCC, the scripted local rule and no repair."""
TASK_SETTINGS = {"repair_local": LOCAL_TASK}
"""Task -> the recipe fields it changes (the other rungs take the recipe as it is)."""


def tuned_settings(task: str = "repair_suite") -> dict:
    """The recipe as :class:`~swarm_env.training.benchmarl.benchmark.BenchmarkSettings`
    fields: the same numbers the config files hold, on ``task`` (its
    :data:`TASK_SETTINGS` applied), with the evaluation protocol of docs/benchmark.md
    (curve and selection on validation seeds)."""
    exp, ppo = EXPERIMENT, ALGORITHMS["ippo"]
    return {
        "task": task, "frames": exp["max_n_frames"],
        "n_envs": exp["on_policy_n_envs_per_worker"],
        "frames_per_batch": exp["on_policy_collected_frames_per_batch"],
        "minibatch_size": exp["on_policy_minibatch_size"],
        "epochs": exp["on_policy_n_minibatch_iters"],
        "off_policy_steps": exp["off_policy_n_optimizer_steps"],
        "off_policy_batch": exp["off_policy_train_batch_size"],
        "off_policy_memory": exp["off_policy_memory_size"],
        "lr": exp["lr"], "gamma": exp["gamma"], "lmbda": ppo["lmbda"],
        "hidden": tuple(MODEL["num_cells"]),
        "checkpoint_every": exp["checkpoint_interval"]
        // exp["on_policy_collected_frames_per_batch"],
        "episodes": 20, "curve_points": 10, "curve_episodes": 1,
        "curve_seed": VALIDATION_SEEDS[0], "validation_episodes": 4,
        "algorithm_fields": {name: dict(fields) for name, fields in ALGORITHMS.items()},
        **TASK_SETTINGS.get(task, {}),
    }


def _yaml_value(value) -> str:
    """A YAML flow scalar, list or mapping of the recipe's plain values."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k}: {_yaml_value(v)}" for k, v in value.items()) + "}"
    return "[" + ", ".join(_yaml_value(v) for v in value) + "]"


def config_yaml(part: str) -> str:
    """The text of the hydra config file of ``part`` (``experiment``, an algorithm name,
    ``model`` or ``graph_model``): BenchMARL's schema in the defaults list, then the
    recipe's fields."""
    fields = {"experiment": EXPERIMENT, "model": MODEL, "graph_model": GRAPH_MODEL,
              **ALGORITHMS}[part]
    defaults = ["defaults:", f"  - {_SCHEMAS[part]}", "  - _self_", ""] \
        if part in _SCHEMAS else []  # BenchMARL's model files have no defaults list
    return "\n".join([
        "# The repair ladder's tuned recipe (swarm_env.training.benchmarl.recipe). Generated",
        "# by tools/gen_docs.py: edit the Python definition, then run it.", *defaults,
        *(f"{key}: {_yaml_value(value)}" for key, value in fields.items())]) + "\n"


__all__ = ["ALGORITHMS", "CONFIG_FILES", "EXPERIMENT", "GRAPH_MODEL", "LOCAL_TASK", "MODEL",
           "TASK_SETTINGS", "config_yaml", "tuned_settings"]
