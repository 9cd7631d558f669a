"""Who the learner's agents are: every UAV, or a fixed-size team of repair roles per swarm.

A *learner view* maps the engine's per-UAV arrays (B, N, ...) to the agents a learning
library sees (B, K, ...) and back; :data:`LEARNERS` holds the two views (``uav``: the N
UAVs themselves; ``repair``: :class:`RepairRoles`), which the TorchRL env
(:class:`swarm_env.envs.torchrl.SwarmTorchRLEnv`, ``learners=``) and the policies that play
its actors use.

Repair roles.
After a strike only the *surplus* UAVs (alive, their slot left the target shape) have a
repair to fly; through the residual action layer every other UAV flies the formation law
and its action has no effect. A learner that sees all N UAVs spends most of its samples
on actions without effect (32 of 36 after a strike of four). The role view gives it a
team of ``team_size`` roles instead: a surplus UAV takes the first free role when it
becomes surplus and holds it until it has *settled* on a target slot of its own (it
arrived, took the slot over, sits within the fill tolerances, so the ``unfilled`` reward
term stops, and moves with the formation within :data:`SETTLED_SPEED`) or dies; then the
role is free for the next surplus UAV. The role outlives the arrival by the few steps the
formation law takes to brake the UAV, so a hole that an arrival too fast opens again is
charged to the flight that caused it. A role without a UAV is *idle*: zero observation,
zero reward, its action ignored.

A role's trajectory *continues* from one step to the next only while the same UAV holds
it; every other step ends it (``done``): the step a UAV arrives or dies (terminated), the
steps a role is idle, and the step before a new UAV takes it. So an advantage estimate
never runs from one UAV's flight into another's.

Batch-first over the geometry arrays ``(B, N, ...)``; the host-side loop runs only over
the swarms in which a UAV became surplus this step (strikes are rare events).
"""

from __future__ import annotations

import numpy as np

from swarm_env.sim.backends.base import Grid
from swarm_env.sim.geometry import Geometry
from swarm_env.sim.observation_modes import OBSERVATION_MODES, true_candidates

SETTLED_SPEED = 0.5
"""m/s: a UAV on its slot moving slower than this relative to the formation has settled
(the formation frame's own 'holding' speed, :mod:`swarm_env.sim.coverage`)."""


surplus_uavs = true_candidates
"""Alive UAVs whose slot is outside the target shape (the repair candidates), (B, N)."""


def candidates_of(config, charged: bool = False):
    """Who knows itself a repair candidate under ``config``'s observation mode, as a
    function ``(geometry) -> (B, N) bool`` (:class:`RepairRoles`' ``candidates``); with
    ``charged``, also every UAV that *is* surplus (the sim's truth): the roles a training
    env pays, so that a UAV is charged for its slot from its strike on, before the news
    reaches it, and a UAV that wrongly believes itself surplus pays for the hole its
    departure opens (under global information both are the truth)."""
    grid, mode = Grid.of(config), OBSERVATION_MODES[config.observation]
    if charged:
        return lambda geo: mode.candidates(geo, grid) | true_candidates(geo)
    return lambda geo: mode.candidates(geo, grid)


def unfilled_uavs(geo: Geometry) -> np.ndarray:
    """Alive UAVs that fill no target slot of their own, (B, N): surplus, or their slot is
    a hole (the UAVs the ``unfilled`` reward term charges)."""
    own_hole = np.take_along_axis(geo.holes, geo.slot_of, axis=-1)
    return surplus_uavs(geo) | (geo.alive & own_hole)


def unsettled_uavs(geo: Geometry, formation_velocity) -> np.ndarray:
    """Alive UAVs that are unfilled, or faster than :data:`SETTLED_SPEED` relative to the
    formation (``formation_velocity`` (2,) m/s), (B, N)."""
    rel = geo.vel.copy()
    rel[..., :2] -= np.asarray(formation_velocity, dtype=float)
    moving = np.einsum("...k,...k->...", rel, rel) > SETTLED_SPEED ** 2
    return unfilled_uavs(geo) | (geo.alive & moving)


class AllUAVs:
    """The learner view in which every UAV is an agent (group ``uav``, ``uav_1`` .. ``uav_N``):
    an agent's trajectory continues while its UAV is alive."""

    group = "uav"

    def __init__(self, num_swarms: int, num_uavs: int, team_size: int | None = None,
                 formation_velocity=(0.0, 0.0), candidates=None):
        if team_size is not None:
            raise ValueError("team_size is for learners='repair' only")
        self.size = num_uavs
        self.agent_names = [f"uav_{k + 1}" for k in range(num_uavs)]
        self._alive = np.zeros((num_swarms, num_uavs), dtype=bool)

    def reset(self, indices: np.ndarray, geo: Geometry) -> None:
        """Start the swarms ``indices``."""
        self._alive[indices] = geo.alive[indices]

    def update(self, geo: Geometry) -> np.ndarray:
        """Follow the geometry after a step; return the alive mask before it (B, N)."""
        before = self._alive.copy()
        self._alive[:] = geo.alive
        return before

    def continuing(self, before: np.ndarray) -> np.ndarray:
        """Agents alive after the step (a dead UAV's trajectory ends), (B, N) bool."""
        return self._alive.copy()

    def active(self) -> np.ndarray:
        """Agents with a UAV to act for: the alive ones, (B, N) bool."""
        return self._alive.copy()

    def gather(self, values: np.ndarray, fill=0.0) -> np.ndarray:
        """Per-UAV values (B, N, ...) as the agents' values: the same array."""
        return values

    def scatter(self, agent_values: np.ndarray, num_uavs: int) -> np.ndarray:
        """Agent values (B, N, k) as per-UAV values: the same array."""
        return agent_values


class RepairRoles:
    """The role table of B swarms: ``member`` (B, K), the UAV holding each role, -1 idle
    (group ``repair``, agents ``repair_1`` .. ``repair_K``; module docstring);
    ``formation_velocity`` (m/s) is the env's, for the settling test; ``candidates``
    ``(geometry) -> (B, N) bool``: who takes a role (default :func:`surplus_uavs`, the
    sim's truth; a training env: :func:`candidates_of` with ``charged``; a policy playing
    under local information gives roles to the UAVs that *believe* themselves surplus,
    :func:`roles_for`, so it reads nothing a UAV has not been told)."""

    group = "repair"

    def __init__(self, num_swarms: int, num_uavs: int, team_size: int | None = None,
                 formation_velocity=(4.0, 4.0), candidates=None):
        if team_size is None:
            raise ValueError("learners='repair' needs a team_size (roles per swarm)")
        if isinstance(team_size, bool) or not isinstance(team_size, (int, np.integer)) \
                or not 1 <= team_size <= num_uavs:
            raise ValueError(f"team_size must be an integer in [1, {num_uavs}] (the UAVs), "
                             f"got {team_size!r}")
        self.team_size = self.size = int(team_size)
        self.agent_names = [f"repair_{k + 1}" for k in range(self.size)]
        self.member = np.full((num_swarms, self.team_size), -1, dtype=np.int64)
        self.formation_velocity = np.asarray(formation_velocity, dtype=float)
        self.candidates = surplus_uavs if candidates is None else candidates

    def reset(self, indices: np.ndarray, geo: Geometry) -> None:
        """Empty the roles of swarms ``indices``, then fill them from ``geo``."""
        self.member[indices] = -1
        self.update(geo)

    def update(self, geo: Geometry) -> np.ndarray:
        """Release the roles of UAVs that settled on a target slot (and no longer believe
        themselves candidates) or died, give free roles to new candidates (lowest UAV
        number first); return the table before the update (B, K)."""
        before = self.member.copy()
        surplus = self.candidates(geo)
        m = self.member
        held = m >= 0
        b_idx = np.arange(m.shape[0])[:, None]
        holding = unsettled_uavs(geo, self.formation_velocity) | surplus
        m[held & ~holding[b_idx, np.maximum(m, 0)]] = -1
        placed = np.zeros_like(surplus)
        bb, kk = np.nonzero(m >= 0)
        placed[bb, m[bb, kk]] = True
        new = surplus & ~placed
        for b in np.flatnonzero(new.any(-1)):
            free = np.flatnonzero(m[b] < 0)
            uavs = np.flatnonzero(new[b])[:free.size]
            m[b, free[:uavs.size]] = uavs
        return before

    def continuing(self, before: np.ndarray) -> np.ndarray:
        """Roles held by the same UAV before and after the last update, (B, K) bool."""
        return (self.member >= 0) & (before == self.member)

    def active(self) -> np.ndarray:
        """Roles held by a UAV, (B, K) bool."""
        return self.member >= 0

    def gather(self, values: np.ndarray, fill=0.0) -> np.ndarray:
        """Per-UAV values (B, N, ...) of the role holders, (B, K, ...); ``fill`` when idle."""
        m = self.member
        b_idx = np.arange(m.shape[0])[:, None]
        out = values[b_idx, np.maximum(m, 0)]
        idle = (m < 0).reshape(m.shape + (1,) * (out.ndim - 2))
        return np.where(idle, fill, out)

    def scatter(self, role_values: np.ndarray, num_uavs: int) -> np.ndarray:
        """Role values (B, K, k) placed at their UAVs, (B, N, k); zeros elsewhere."""
        m = self.member
        out = np.zeros((m.shape[0], num_uavs) + role_values.shape[2:], role_values.dtype)
        bb, kk = np.nonzero(m >= 0)
        out[bb, m[bb, kk]] = role_values[bb, kk]
        return out


LEARNERS = {"uav": AllUAVs, "repair": RepairRoles}
"""Learner view name -> class ``(num_swarms, num_uavs, team_size)`` (module docstring)."""


def roles_for(config, num_swarms: int, team_size: int) -> RepairRoles:
    """The repair roles of ``num_swarms`` swarms of ``config`` (its formation velocity;
    the candidates its observation mode lets know themselves surplus: :func:`candidates_of`)."""
    return RepairRoles(num_swarms, config.rows * config.cols, team_size,
                       config.formation_velocity, candidates_of(config))


def make_learners(name: str, num_swarms: int, num_uavs: int, team_size: int | None = None,
                  formation_velocity=(4.0, 4.0), candidates=None):
    """The learner view ``name`` of :data:`LEARNERS` (``candidates``: who takes a repair
    role, :class:`RepairRoles`); ValueError naming the valid ones."""
    if name not in LEARNERS:
        raise ValueError(f"unknown learners {name!r}; choose from {', '.join(LEARNERS)}")
    return LEARNERS[name](num_swarms, num_uavs, team_size, formation_velocity, candidates)


__all__ = ["LEARNERS", "SETTLED_SPEED", "AllUAVs", "RepairRoles", "candidates_of",
           "make_learners", "roles_for",
           "surplus_uavs", "unfilled_uavs", "unsettled_uavs"]
