"""The observation modes (``EnvConfig.observation``): name -> layout and numpy builder.

``global`` (:mod:`swarm_env.sim.observation`, the default) reads the sim's geometry;
``local`` (:mod:`swarm_env.sim.local_observation`) only what reached each UAV over the
links. Each mode also says who knows itself a repair candidate (its slot outside the
target shape): the sim's truth under ``global``, each UAV's own beliefs under ``local``;
the formation layers detach by it and a playing policy's repair roles follow it. Every
face takes its observation size from the mode (``SwarmEngine.obs_dim``); the numba
backend compiles a kernel per mode, the torch backend has ``global`` only. A new mode is a
layout, a builder here, its name in ``parameters.OBSERVATIONS`` and a kernel in each
fast backend (docs/design.md, section 8).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from swarm_env.parameters import OBSERVATIONS
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.knowledge import believed_target
from swarm_env.sim.local_observation import LOCAL_OBSERVATION_LAYOUT, build_local_observations
from swarm_env.sim.observation import OBSERVATION_LAYOUT, build_observations, layout_size


class ObservationMode(NamedTuple):
    """One observation mode: its layout table, its numpy builder
    ``build(geometry, grid, config) -> (B, N, dim) float32`` and who may know itself a
    repair candidate, ``candidates(geometry, grid) -> (B, N) bool``."""

    layout: tuple[tuple[str, int, str], ...]
    build: Callable[[Geometry, object, object], np.ndarray]
    candidates: Callable[[Geometry, object], np.ndarray]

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


def true_candidates(g: Geometry, grid=None) -> np.ndarray:
    """Alive UAVs whose slot is outside the sim's target shape, (B, N) bool: the repair
    candidates as the sim knows them (global information)."""
    return g.alive & ~np.take_along_axis(g.target, g.slot_of, axis=-1)


def believed_candidates(g: Geometry, grid) -> np.ndarray:
    """Alive UAVs whose own slot is outside the target shape *they believe in*, (B, N)
    bool (``knowledge.believed_target`` of their own relayed table: a UAV becomes a
    candidate only once the news of the strikes has reached it)."""
    target = believed_target(g.known_owner, grid.rank)  # (B, N, S)
    return g.alive & ~np.take_along_axis(target, g.slot_of[..., None], axis=-1)[..., 0]


OBSERVATION_MODES: dict[str, ObservationMode] = {
    "global": ObservationMode(OBSERVATION_LAYOUT, _global, true_candidates),
    "local": ObservationMode(LOCAL_OBSERVATION_LAYOUT, _local, believed_candidates),
}
"""``EnvConfig.observation`` -> :class:`ObservationMode`."""

if set(OBSERVATION_MODES) != set(OBSERVATIONS):
    raise RuntimeError("OBSERVATION_MODES and swarm_env.parameters.OBSERVATIONS disagree")


__all__ = ["OBSERVATION_MODES", "ObservationMode", "believed_candidates", "true_candidates"]
