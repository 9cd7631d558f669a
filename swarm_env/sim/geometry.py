"""The per-step geometry of B swarms: a typed, read-only view for policies, wrappers, renderers.

After every reset and step the engine's backend recomputes one :class:`Geometry`: where
every UAV is, which slot it owns, the target shape and its holes, coverage, the
communication graph and pair distances. ``SwarmEngine.geometry`` (and the faces built on
it: ``parallel_env().geometry``, ``SwarmVecEnv.geometry``) hands out the same arrays as a
*read-only live view*: they change in place at the next step (copy what you keep) and
writing to them raises. Shapes: B swarms, N UAVs, S = N grid slots; world frame, SI units.

``GEOMETRY_FIELDS`` is the one table of the fields (name, shape, dtype, meaning); the
allocation, the read-only view, the compiled kernels' argument order and the docs come
from it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# (name, shape in terms of B, N, S, dtype, meaning)
GEOMETRY_FIELDS: tuple[tuple[str, tuple[str, ...], type, str], ...] = (
    ("pos", ("B", "N", "3"), float, "UAV positions (m), world frame"),
    ("vel", ("B", "N", "3"), float, "UAV velocities (m/s)"),
    ("att", ("B", "N", "3"), float, "roll, pitch, yaw (rad)"),
    ("rate", ("B", "N", "3"), float, "Euler angle rates (rad/s)"),
    ("alive", ("B", "N"), bool, "UAV alive"),
    ("slot_of", ("B", "N"), np.int64, "slot each UAV owns (0-based; the last one when dead)"),
    ("target", ("B", "S"), bool, "slot is in the target shape"),
    ("holes", ("B", "S"), bool, "target slot with no alive UAV within the fill tolerances"),
    ("coverage", ("B",), float, "coverage fraction of the target shape"),
    ("best_overlap", ("B", "S"), float, "best footprint overlap of any UAV with each slot"),
    ("near", ("B", "N", "N"), bool, "pairs closer than safe_distance"),
    ("near_count", ("B", "N"), np.int64, "other UAVs closer than safe_distance"),
    ("min_distance", ("B",), float, "smallest distance between two alive UAVs (m)"),
    ("adjacency", ("B", "N", "N"), bool,
     "communication links between UAVs (eq. 7; the rule of swarm_env.sim.links), symmetric"),
    ("connected", ("B",), bool, "communication graph of the alive UAVs is connected"),
    ("cut", ("B", "N"), bool, "UAV whose departure would split the graph"),
    ("owner", ("B", "S"), np.int64, "alive UAV owning each slot, -1 for none"),
    ("slot_world", ("B", "S", "3"), float, "slot positions in the world (m), z = altitude"),
    ("slot_distance", ("B", "N"), float, "3-D distance of each alive UAV to its slot (m)"),
    ("slot_distance_xy", ("B", "N"), float, "horizontal distance to its slot (m)"),
    ("formation_error_pct", ("B",), float,
     "mean horizontal slot distance of UAVs in target slots, % of spacing"),
    ("origin", ("B", "2"), float, "formation frame origin in the world (m)"),
    ("time", ("B",), float, "episode time (s)"),
    ("assigned", ("B", "N"), np.int64,
     "vacant target slot matched to each surplus UAV (greedy, closest first), -1 for none"),
)


class Geometry(NamedTuple):
    """Geometry of B swarms after the last reset or step (fields: ``GEOMETRY_FIELDS``)."""

    pos: np.ndarray
    vel: np.ndarray
    att: np.ndarray
    rate: np.ndarray
    alive: np.ndarray
    slot_of: np.ndarray
    target: np.ndarray
    holes: np.ndarray
    coverage: np.ndarray
    best_overlap: np.ndarray
    near: np.ndarray
    near_count: np.ndarray
    min_distance: np.ndarray
    adjacency: np.ndarray
    connected: np.ndarray
    cut: np.ndarray
    owner: np.ndarray
    slot_world: np.ndarray
    slot_distance: np.ndarray
    slot_distance_xy: np.ndarray
    formation_error_pct: np.ndarray
    origin: np.ndarray
    time: np.ndarray
    assigned: np.ndarray

    def swarm(self, b: int) -> Geometry:
        """The geometry of swarm ``b`` alone (every array without its swarm axis)."""
        return Geometry(*(field[b, ...] for field in self))  # 0-d views, not copies

    def select(self, indices) -> Geometry:
        """The geometry of the swarms ``indices`` (copies, batch axis kept)."""
        return Geometry(*(field[indices] for field in self))

    def batched(self) -> Geometry:
        """This geometry with a swarm axis of length 1 added (for one swarm's view)."""
        return Geometry(*(field[None] for field in self))


if tuple(name for name, *_ in GEOMETRY_FIELDS) != Geometry._fields:
    raise RuntimeError("GEOMETRY_FIELDS and Geometry disagree")


def allocate_geometry(num_swarms: int, num_uavs: int) -> Geometry:
    """Zeroed, writable geometry arrays for ``num_swarms`` swarms of ``num_uavs`` UAVs."""
    sizes = {"B": num_swarms, "N": num_uavs, "S": num_uavs, "2": 2, "3": 3}
    return Geometry(*(np.zeros(tuple(sizes[d] for d in shape), dtype=dtype)
                      for _, shape, dtype, _ in GEOMETRY_FIELDS))


def read_only(geometry: Geometry) -> Geometry:
    """Views of the same arrays that raise on writing (they still follow the engine)."""
    views = []
    for field in geometry:
        view = field.view()
        view.flags.writeable = False
        views.append(view)
    return Geometry(*views)


__all__ = ["GEOMETRY_FIELDS", "Geometry", "allocate_geometry", "read_only"]
