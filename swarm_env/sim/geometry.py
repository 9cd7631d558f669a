"""The per-step geometry of B swarms: a typed, read-only view for policies, wrappers, renderers.

After every reset and step the engine's backend recomputes one :class:`Geometry`: where
every UAV is, which slot it owns, the target shape and its holes, coverage, the
communication graph and pair distances. ``SwarmEngine.geometry`` (and the faces built on
it: ``parallel_env().geometry``, ``SwarmVecEnv.geometry``) hands out the same arrays as a
*read-only live view*: they change in place at the next step (copy what you keep) and
writing to them raises. Shapes: B swarms, N UAVs, S = N grid slots, 4 grid directions
(+x, -x, +y, -y), K = S slots of the knowledge tables when they are kept
(``EnvConfig.tracks_knowledge``) and K = 0 otherwise; world frame, SI units.

The ``heard_*`` fields are what each UAV received over the links (the communication model
of :mod:`swarm_env.sim.comm`): per grid direction, the last message from the UAV that
owns that neighbour slot, if it arrived at most ``CommConfig.hold`` steps ago. With the
default perfect links ``heard`` is exactly the ``adjacency`` per direction, ``heard_age``
0 and ``heard_pos`` the true position.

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
    ("partitions", ("B",), np.int64,
     "connected components of the alive UAVs' communication graph (0: none alive)"),
    ("heard", ("B", "N", "4"), bool,
     "UAV i uses a message from the owner of its neighbour slot in direction k (+x, -x, "
     "+y, -y): one arrived at most CommConfig.hold steps ago"),
    ("heard_uav", ("B", "N", "4"), np.int64, "the UAV that message came from, -1 for none"),
    ("heard_pos", ("B", "N", "4", "3"), float,
     "its position (m), dead-reckoned to now: sent position + sent velocity x heard_age x "
     "control_dt; 0 where not heard"),
    ("heard_vel", ("B", "N", "4", "3"), float, "its velocity when sent (m/s); 0 where not heard"),
    ("heard_age", ("B", "N", "4"), np.int64,
     "control steps since that message was sent (latency plus the hold); 0 where not heard"),
    ("messages_sent", ("B",), np.int64,
     "messages this step: directed grid pairs meant to talk (both alive, neighbour slots)"),
    ("messages_delivered", ("B",), np.int64,
     "... of them carried and not lost (they arrive after CommConfig.latency steps)"),
    ("messages_dropped", ("B",), np.int64, "... carried but lost (CommConfig.packet_loss)"),
    ("messages_blocked", ("B",), np.int64,
     "... whose channel did not carry (comm_radius or a jamming zone)"),
    ("known_owner", ("B", "N", "K"), np.int64,
     "UAV i's belief of slot s's owner (-1: unowned), relayed knowledge (swarm_env.sim."
     "knowledge); K = 0 unless the knowledge is kept"),
    ("known_time", ("B", "N", "K"), float,
     "time (s) that belief was sensed (0: the mission plan at reset)"),
    ("plan_origin", ("B", "2"), float,
     "the mission plan's formation origin (m): the origin at reset advanced at the "
     "commanded velocity (the local observation's frame)"),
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
    partitions: np.ndarray
    heard: np.ndarray
    heard_uav: np.ndarray
    heard_pos: np.ndarray
    heard_vel: np.ndarray
    heard_age: np.ndarray
    messages_sent: np.ndarray
    messages_delivered: np.ndarray
    messages_dropped: np.ndarray
    messages_blocked: np.ndarray
    known_owner: np.ndarray
    known_time: np.ndarray
    plan_origin: np.ndarray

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


def field_sizes(num_swarms: int, num_uavs: int, knowledge: bool = False) -> dict[str, int]:
    """The length of each dimension name of ``GEOMETRY_FIELDS``."""
    return {"B": num_swarms, "N": num_uavs, "S": num_uavs, "K": num_uavs if knowledge else 0,
            "2": 2, "3": 3, "4": 4}


def allocate_geometry(num_swarms: int, num_uavs: int, knowledge: bool = False) -> Geometry:
    """Zeroed, writable geometry arrays for ``num_swarms`` swarms of ``num_uavs`` UAVs
    (``knowledge``: with the knowledge tables, K = S)."""
    sizes = field_sizes(num_swarms, num_uavs, knowledge)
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


__all__ = ["GEOMETRY_FIELDS", "Geometry", "allocate_geometry", "field_sizes", "read_only"]
