"""The networks of the MARL benchmark's actors and critics, by name (BenchMARL model
configs; :data:`MODELS`, ``BenchmarkSettings.model``). Needs the ``marl`` extra when a
config is built, not on import."""

from __future__ import annotations

from swarm_env.training.benchmarl.recipe import GRAPH_MODEL


def _mlp(settings):
    from benchmarl.models.mlp import MlpConfig

    model = MlpConfig.get_from_yaml()
    model.num_cells = list(settings.hidden)
    return model


def _graph(settings):
    import torch
    from benchmarl.models.deepsets import DeepsetsConfig

    fields = {k: v for k, v in GRAPH_MODEL.items() if k != "name"}
    for key in ("local_nn_activation_class", "global_nn_activation_class"):
        fields[key] = getattr(torch.nn, fields[key].rpartition(".")[2])
    return DeepsetsConfig(**{**fields, "global_nn_num_cells": list(settings.hidden)})


MODELS = {"mlp": _mlp, "graph": _graph}
"""``BenchmarkSettings.model`` -> the BenchMARL model config of actors and critics:
``mlp``, an MLP of ``hidden`` cells (tanh) on the observation; ``graph``, a one-hop graph
network over the heard links (BenchMARL's Deepsets on a task with ``neighbour_sets``: a
shared encoder of each heard neighbour's message, summed, then an MLP of ``hidden`` cells
on the sum and the UAV's own entries; recipe ``GRAPH_MODEL``)."""


def model_config(settings):
    """The BenchMARL model config of actors and critics (:data:`MODELS`)."""
    return MODELS[settings.model](settings)


__all__ = ["MODELS", "model_config"]
