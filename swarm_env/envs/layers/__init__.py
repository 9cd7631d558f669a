"""Action layers: what sits between a learned policy and the env, one file per layer.

=================  ===============================================================
``base.py``        the protocol (:class:`ActionLayer`), :class:`LayerSettings`, the one
                   check of learned actions
``registry.py``    every layer by name (``LAYERS``), settings from dicts and model JSON
``formation.py``   the consensus law and velocity loop the residual and shift layers share
``raw.py``         ``raw``: the learned action is the env's action
``residual.py``    ``residual``, ``residual-detach``: consensus law plus a learned residual
``shift.py``       ``shift``: guided surplus UAVs, formation UAVs step into adjacent holes
``parallel.py``    :class:`LayerParallelEnv`: any layer on the PettingZoo ParallelEnv
``vec_env.py``     ``LayerVecEnv``: any layer on the SB3 VecEnv (needs stable-baselines3)
=================  ===============================================================

The TorchRL env (:mod:`swarm_env.envs.torchrl`) and the policies that replay a trained
model take any layer through the same protocol. docs/design.md ("How to add") says how to
add one.
"""

from swarm_env.envs.layers.base import ActionLayer, LayerSettings
from swarm_env.envs.layers.parallel import LayerParallelEnv, layer_parallel_env
from swarm_env.envs.layers.raw import RawLayer, RawSettings
from swarm_env.envs.layers.registry import (
    DEFAULT_ACTION_LAYER,
    LAYERS,
    LayerEntry,
    check_layer_name,
    layer_from_json,
    layer_names,
    layer_settings,
    make_layer,
    register_layer,
)
from swarm_env.envs.layers.residual import ResidualLayer, ResidualSettings
from swarm_env.envs.layers.shift import SHIFT_FEATURES, ShiftLayer, ShiftSettings, flight_time

__all__ = ["DEFAULT_ACTION_LAYER", "LAYERS", "SHIFT_FEATURES", "ActionLayer", "LayerEntry",
           "LayerParallelEnv", "LayerSettings", "RawLayer", "RawSettings", "ResidualLayer",
           "ResidualSettings", "ShiftLayer", "ShiftSettings", "check_layer_name",
           "flight_time", "layer_from_json", "layer_names", "layer_parallel_env",
           "layer_settings", "make_layer", "register_layer"]
