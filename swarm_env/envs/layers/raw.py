"""The raw layer (``raw``): the learned action is the env's action, unchanged.

A registered layer like the others, so no face or policy special-cases "no layer": its
learned action has the env's ``act_dim`` components (3 accelerations, or thrust and three
torques in ``thrust_torque`` mode), it adds no observation features, costs nothing and
leaves no UAV passive. ``identity`` is True, so the TorchRL env on the torch backend
hands the action tensors to the engine as they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarm_env.envs.layers.base import ActionLayer, LayerSettings
from swarm_env.sim.geometry import Geometry


@dataclass(frozen=True)
class RawSettings(LayerSettings):
    """The raw layer has no settings."""


class RawLayer(ActionLayer):
    """The identity action layer (module docstring)."""

    settings_class = RawSettings
    identity = True

    def learned_dim(self) -> int:
        """The env's action components (``EnvConfig.act_dim``)."""
        return self.config.act_dim

    def map_actions(self, geo: Geometry, learned: np.ndarray, cand=None) -> np.ndarray:
        """The learned actions themselves."""
        return learned


__all__ = ["RawLayer", "RawSettings"]
