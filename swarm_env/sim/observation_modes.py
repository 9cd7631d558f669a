"""The observation modes (``EnvConfig.observation``): name -> layout and numpy builder.

``global`` (:mod:`swarm_env.sim.observation`, the default) reads the sim's geometry;
``local`` (:mod:`swarm_env.sim.local_observation`) only what reached each UAV over the
links. Every face takes its observation size from the mode (``SwarmEngine.obs_dim``); the
numba backend compiles a kernel per mode, the torch backend has ``global`` only. A new mode
is a layout, a builder here, its name in ``parameters.OBSERVATIONS`` and a kernel in each
fast backend (docs/design.md, section 8).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from swarm_env.parameters import OBSERVATIONS
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.local_observation import LOCAL_OBSERVATION_LAYOUT, build_local_observations
from swarm_env.sim.observation import OBSERVATION_LAYOUT, build_observations, layout_size


class ObservationMode(NamedTuple):
    """One observation mode: its layout table and its numpy builder
    ``build(geometry, grid, config) -> (B, N, dim) float32``."""

    layout: tuple[tuple[str, int, str], ...]
    build: Callable[[Geometry, object, object], np.ndarray]

    @property
    def dim(self) -> int:
        """Length of one UAV's observation."""
        return layout_size(self.layout)


def _global(g: Geometry, grid, config) -> np.ndarray:
    return build_observations(g, grid.rank_fraction, grid.neighbours,
                              np.asarray(config.formation_velocity, dtype=float),
                              config.spacing, config.obs_clip)


def _local(g: Geometry, grid, config) -> np.ndarray:
    return build_local_observations(g, grid.rank, grid.rank_fraction, grid.offsets,
                                    np.asarray(config.formation_velocity, dtype=float),
                                    config.spacing, config.altitude, config.control_dt,
                                    config.obs_clip)


OBSERVATION_MODES: dict[str, ObservationMode] = {
    "global": ObservationMode(OBSERVATION_LAYOUT, _global),
    "local": ObservationMode(LOCAL_OBSERVATION_LAYOUT, _local),
}
"""``EnvConfig.observation`` -> :class:`ObservationMode`."""

if set(OBSERVATION_MODES) != set(OBSERVATIONS):
    raise RuntimeError("OBSERVATION_MODES and swarm_env.parameters.OBSERVATIONS disagree")


__all__ = ["OBSERVATION_MODES", "ObservationMode"]
