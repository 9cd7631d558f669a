"""Repair from local information: the execution every decentralised repair policy shares.

A :class:`BeliefRepairPolicy` acts from what each UAV knows on board, read from the env's
geometry (``env.unwrapped.geometry``) row by row: UAV i uses its own state (``pos``,
``vel``, ``alive``, ``slot_of``: the slot the env handed it), the messages it heard
(``heard_*``) and its relayed knowledge table (``known_owner``), with the mission plan's
frame (``plan_origin``) and the env's config (the mission parameters). It never reads
``env.state()``, the sim's ``owner``, ``holes``, ``assigned``, ``adjacency`` or ``target``:
every hole a UAV flies to is one its own table says is open.

Per step, batch-first over the UAVs:

1. **Beliefs** (:mod:`swarm_env.sim.knowledge`) from the table's current owners
   (:func:`~swarm_env.sim.knowledge.current_owners`: a UAV listed on two slots holds only
   its newest-stamped one): believed holes, and whether the own slot lies outside the
   believed target shape (a repair candidate).
2. **Assignment**: the subclass's :meth:`BeliefRepairPolicy._assign` gives each UAV the
   hole it goes for now (-1: none): the consensus-based auction of
   :class:`~swarm_env.policies.distributed_ccc.DistributedCCCPolicy`, or the local
   matching of :class:`~swarm_env.policies.local_scripted.LocalScriptedPolicy`.
3. **Plans**: a UAV whose hole changed gets CCC's flight (eq. 15-16: straight at ``v_max``
   to intercept the moving slot, a parabolic leap whose height grows with the number of
   earlier arrivals it knows of, capped so the climb rate stays within ``v_max``); one
   whose hole was dropped before it arrived abandons its flight and bids again, or, no
   longer surplus, flies home (item 4).
4. **Execution** exactly as CCC's (:class:`~swarm_env.policies.tracking.FormationTracker`):
   the consensus of eq. 13 over the heard graph on the heard estimates for UAVs in
   formation, NFTSM (eq. 17-18) on the plan for UAVs flying one; once the flight's time is
   up the UAV tracks the hole where *its heard neighbours* place the formation
   (:meth:`BeliefRepairPolicy.frame_origins`: the formation drifts from the mission plan
   while many UAVs are away, by 0.9 m on ``overload`` seed 10007, more than the fill
   radius, and a UAV holding the plan's slot position would never be handed the slot),
   and one still not handed the slot 3 s later searches on a spiral around it
   (:func:`search_spiral`: the fill rule handing it the slot is its feedback; a UAV
   whose heard neighbours all fly repairs too has no estimate but the plan);
   on arrival the env hands the UAV the slot, it tracks the slot until settled (CCC's
   ``SETTLED_*``) and rejoins. A UAV that lost its hole and is not surplus (its beliefs
   changed while it flew) flies back to its own slot the same way (no leap) and rejoins.

Plans are kept as arrays over the UAVs (:class:`Flights`), their references computed for
all at once (:func:`flight_reference`, the same numbers as ``RepairPlan.reference``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from swarm_env.config import EnvConfig
from swarm_env.control.repair import RepairPlan, intercept_time
from swarm_env.policies.ccc import SETTLED_POSITION, SETTLED_SPEED, CCCSettings
from swarm_env.policies.tracking import TrackingPolicy
from swarm_env.sim.coverage import heading_of, trailing_order
from swarm_env.sim.knowledge import believed_holes, believed_target, current_owners
from swarm_env.sim.topology import grid_neighbours


class Flights(NamedTuple):
    """The repair flights of N UAVs (slot -1: none), eq. 15-16 per row."""

    slot: np.ndarray  # (N,) int, the hole flown to
    t_start: np.ndarray  # (N,) s
    duration: np.ndarray  # (N,) s, t_b
    start: np.ndarray  # (N, 3) m, xy where it left, z the altitude
    velocity: np.ndarray  # (N, 2) m/s, horizontal
    leap: np.ndarray  # (N,) m, leap height


def no_flights(n: int) -> Flights:
    """N UAVs flying nothing."""
    return Flights(np.full(n, -1), np.zeros(n), np.zeros(n), np.zeros((n, 3)),
                   np.zeros((n, 2)), np.zeros(n))


def flight_reference(f: Flights, t: float, formation_velocity: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Desired positions, velocities, accelerations (N, 3) of the flights at ``t`` s (eq.
    16; after the arrival the reference rides with the slot): ``RepairPlan.reference``
    for every row at once."""
    tau = np.clip(t - f.t_start, 0.0, f.duration)
    after = np.maximum(t - f.t_start - f.duration, 0.0)
    safe = np.where(f.duration > 0, f.duration, 1.0)
    b = np.where(f.duration > 0, 4.0 * f.leap / safe, 0.0)
    a = b / safe
    vf = np.asarray(formation_velocity, dtype=float)
    pos = np.empty(f.start.shape)
    pos[:, :2] = f.start[:, :2] + f.velocity * tau[:, None] + vf * after[:, None]
    pos[:, 2] = f.start[:, 2] + b * tau - a * tau * tau
    flying = (t - f.t_start) < f.duration
    vel = np.zeros(pos.shape)
    acc = np.zeros(pos.shape)
    vel[:, :2] = np.where(flying[:, None], f.velocity, vf)
    vel[:, 2] = np.where(flying, b - 2 * a * tau, 0.0)
    acc[:, 2] = np.where(flying, -2 * a, 0.0)
    return pos, vel, acc


SEARCH_AFTER = 3.0  # s after a flight's time: a UAV not yet handed its hole searches
SEARCH_PITCH = 0.8  # m between the spiral's turns: below 2 x fill_radius (1 m), so it
# passes within the fill radius of every point it encircles
SEARCH_RATE = 1.0  # rad/s, the spiral's turn rate
SEARCH_RADIUS = 3.0  # m, the widest turn; then it starts again from the centre


def search_spiral(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Offsets (K, 2) m, their velocities (K, 2) m/s and accelerations (K, 2) m/s^2 of an
    Archimedean spiral ``r = b theta``, ``theta = SEARCH_RATE tau`` (``b`` from
    :data:`SEARCH_PITCH`), ``tau`` (K,) s since the search began, restarting at
    :data:`SEARCH_RADIUS`: the search of a repair UAV whose frame estimate misses its
    hole by more than the fill radius."""
    b = SEARCH_PITCH / (2 * np.pi)
    w = SEARCH_RATE
    theta = np.mod(w * np.asarray(tau, dtype=float), SEARCH_RADIUS / b)
    c, s = np.cos(theta), np.sin(theta)
    pos = b * theta[:, None] * np.column_stack([c, s])
    vel = b * w * np.column_stack([c - theta * s, s + theta * c])
    acc = b * w * w * np.column_stack([-2 * s - theta * c, 2 * c - theta * s])
    return pos, vel, acc


class BeliefRepairPolicy(TrackingPolicy):
    """Base of the repair policies that act on local information (module docstring).

    Build with the env's config (it must keep the knowledge tables:
    ``observation="local"`` or ``comm={"knowledge": True}``); ``reset`` every episode,
    ``act(observations, env)`` every step. ``flights`` holds the current flights,
    ``history`` every flight started (a ``RepairPlan``), ``events`` what was decided.
    """

    name = "belief-repair"

    def __init__(self, config: EnvConfig, settings: CCCSettings | None = None):
        self.settings = (settings or CCCSettings()).validate()
        self._init_tracking(config, self.settings.consensus, self.settings.nftsm)
        if not config.tracks_knowledge:
            raise ValueError(
                f"{self.name} reads each UAV's relayed knowledge table: build the env with "
                "observation='local' or comm={'knowledge': True} (comm.knowledge is "
                "False and observation is " + repr(config.observation) + ")")
        offsets = self.offsets[:, :2]
        order = trailing_order(offsets, heading_of(config.formation_velocity))
        self.rank = np.empty(len(offsets), dtype=np.int64)
        self.rank[order] = np.arange(len(offsets))
        self.formation_velocity = np.asarray(config.formation_velocity, dtype=float)
        self.neighbours = grid_neighbours(config.rows, config.cols)  # (S, 4), as heard_uav
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Forget the flights and the history (deterministic: ``seed`` is not used)."""
        n = self.config.num_uavs
        self.flights = no_flights(n)
        self.arrived = np.zeros(n, dtype=bool)
        self.history: list[dict] = []
        self.events: list[dict] = []

    # ------------------------------------------------------------------ acting
    def act(self, observations, env) -> dict[str, np.ndarray]:
        """Actions for the env's live agents from the local information in
        ``env.unwrapped.geometry`` (module docstring)."""
        return self.tracker.for_agents(self.step(env.unwrapped.geometry), env.agents)

    def step(self, g) -> np.ndarray:
        """Normalised actions (N, 3) from one swarm's geometry ``g`` (zero rows for the
        dead)."""
        if g.known_owner.shape[-1] != self.config.num_uavs:
            raise ValueError(f"{self.name}: the geometry carries no knowledge tables "
                             "(known_owner has no slot axis): the env must keep them")
        now = float(g.time)
        alive, pos = np.asarray(g.alive), np.asarray(g.pos)
        owner = current_owners(g.known_owner, g.known_time)
        holes = believed_holes(owner, self.rank)
        surplus = ~np.take_along_axis(believed_target(owner, self.rank),
                                      g.slot_of[:, None], axis=1)[:, 0]
        plan_world = self._plan_world(g)
        origins = self.frame_origins(g)
        self._retire(now, g, origins)
        f = self.flights
        going = np.where(self.arrived, -1, f.slot)
        candidate = alive & surplus & ((f.slot < 0) | self.arrived)
        want = self._assign(now, g, owner, holes, candidate, going, plan_world)
        dropped = (going >= 0) & (want != going)
        if dropped.any():
            self._log(now, "abandoned", uavs=_names(dropped), slots=(going[dropped] + 1).tolist())
            self._set(dropped, slot=-1)
        new = (want >= 0) & (want != going)
        if new.any():
            self._start(now, new, want, pos, plan_world)
        home = dropped & ~new & alive & ~surplus
        if home.any():
            self._return(now, home, g, origins)
        return self._track(now, g, origins)

    def _assign(self, now, g, owner, holes, candidate, going, plan_world) -> np.ndarray:
        """The hole (N,) each UAV goes for now (-1: none); ``owner`` (N, S) the current
        owners of each UAV's table, ``holes`` (N, S) its believed holes, ``going`` (N,) the
        hole it flies to (-1: none), ``candidate`` (N,) the UAVs free to take one."""
        raise NotImplementedError

    # ---------------------------------------------------------------- helpers
    def _plan_world(self, g) -> np.ndarray:
        """Slot positions (S, 3) m in the mission plan (``plan_origin + E``, altitude)."""
        out = self.offsets.copy()
        out[:, :2] += np.asarray(g.plan_origin)
        out[:, 2] = self.config.altitude
        return out

    def frame_origins(self, g) -> np.ndarray:
        """Each UAV's estimate (N, 2) m of the formation frame's origin: the mean over its
        heard neighbours of their (estimated) position minus their slot's offset, among
        those within half a spacing of the plan (a neighbour flying a repair is not on its
        slot); the plan's origin where none is."""
        plan = np.asarray(g.plan_origin, dtype=float)
        nbr = self.neighbours[np.asarray(g.slot_of)]  # (N, 4) slots of the grid neighbours
        guess = np.asarray(g.heard_pos)[..., :2] - self.offsets[np.maximum(nbr, 0), :2]
        near = np.sum((guess - plan) ** 2, axis=-1) < (0.5 * self.config.spacing) ** 2
        use = (np.asarray(g.heard_uav) >= 0) & (nbr >= 0) & near
        count = use.sum(axis=1)
        mean = np.einsum("nk,nkd->nd", use.astype(float), guess) / np.maximum(count, 1)[:, None]
        return np.where((count > 0)[:, None], mean, plan)

    def _slot_world(self, origins: np.ndarray, slots: np.ndarray) -> np.ndarray:
        """World positions (K, 3) m of ``slots`` (K,) in the frames ``origins`` (K, 2)."""
        out = self.offsets[np.maximum(slots, 0)].copy()
        out[:, :2] += origins
        out[:, 2] = self.config.altitude
        return out

    def arrival_times(self, now: float, pos: np.ndarray, plan_world: np.ndarray) -> np.ndarray:
        """Arrival times (N, S) s of a straight flight at ``v_max`` from each UAV to each
        moving slot (eq. 15's intercept; inf: none)."""
        r0 = plan_world[None, :, :2] - pos[:, None, :2]
        return now + intercept_time(r0, self.formation_velocity, self.settings.v_max)

    def _log(self, t: float, kind: str, **details) -> None:
        self.events.append({"time": t, "event": kind, **details})

    def _set(self, mask: np.ndarray, **values) -> None:
        """Overwrite the flights' fields of the UAVs ``mask`` with ``values``."""
        fields = self.flights._asdict()
        for name, value in values.items():
            fields[name] = fields[name].copy()
            fields[name][mask] = value[mask] if np.ndim(value) else value
        self.flights = Flights(**fields)
        self.arrived = self.arrived & ~mask

    def _leap_rank(self, now: float, new: np.ndarray, eta: np.ndarray) -> np.ndarray:
        """How many flights each new flier knows to arrive before its own (N,): flights of
        others started and not yet arrived, by arrival time (leap heights)."""
        f = self.flights
        flying = (f.slot >= 0) & ~self.arrived
        other_eta = np.where(flying, f.t_start + f.duration, np.inf)
        earlier = other_eta[None, :] < eta[:, None]
        both_new = new[None, :] & (eta[None, :] == eta[:, None]) & \
            (np.arange(len(eta))[None, :] < np.arange(len(eta))[:, None])
        return (earlier | both_new).sum(axis=1)

    def _start(self, now: float, new: np.ndarray, want: np.ndarray, pos: np.ndarray,
               plan_world: np.ndarray) -> None:
        """Flights of the UAVs ``new`` to the holes ``want`` (eq. 15-16)."""
        s = self.settings
        hole = plan_world[np.maximum(want, 0)]
        r0 = hole[:, :2] - pos[:, :2]
        t_b = intercept_time(r0, self.formation_velocity, s.v_max)
        ok = new & np.isfinite(t_b) & (t_b > 0)
        if not ok.any():
            return
        safe = np.where(ok, t_b, 1.0)
        eta = np.where(ok, now + t_b, np.inf)
        rank = self._leap_rank(now, ok, eta)
        leap = np.minimum(s.leap_height + s.leap_step * rank, s.v_max * safe / 4.0)
        start = np.column_stack([pos[:, :2], np.full(len(pos), self.config.altitude)])
        velocity = (r0 + self.formation_velocity * safe[:, None]) / safe[:, None]
        self._set(ok, slot=want, t_start=np.full(len(pos), now), duration=safe, start=start,
                  velocity=velocity, leap=leap)
        vf = (float(self.formation_velocity[0]), float(self.formation_velocity[1]))
        for i in np.flatnonzero(ok):  # one record per flight (events, not the hot path)
            self.history.append(RepairPlan(
                uav=int(i), slot=int(want[i]), t_start=now, duration=float(safe[i]),
                start=tuple(float(x) for x in start[i]),
                velocity=(float(velocity[i, 0]), float(velocity[i, 1])), slot_velocity=vf,
                leap_height=float(leap[i])))
        self._log(now, "repair", uavs=_names(ok), slots=(want[ok] + 1).tolist())

    def _return(self, now: float, home: np.ndarray, g, origins: np.ndarray) -> None:
        """The UAVs ``home`` (N,) bool lost their hole and are needed on their own slot:
        a straight flight back at ``v_max`` at the formation's altitude, no leap (the
        consensus' vertical channel, ``b1`` = 0.05 1/s, would take some 20 s to bring down
        a UAV that abandoned a leap, and its slot is a hole until it is back)."""
        pos = np.asarray(g.pos)
        slot = np.asarray(g.slot_of)
        r0 = self._slot_world(origins, slot)[:, :2] - pos[:, :2]
        t_b = intercept_time(r0, self.formation_velocity, self.settings.v_max)
        ok = home & np.isfinite(t_b) & (t_b > 0)
        if not ok.any():
            return
        safe = np.where(ok, t_b, 1.0)
        start = np.column_stack([pos[:, :2], np.full(len(pos), self.config.altitude)])
        velocity = (r0 + self.formation_velocity * safe[:, None]) / safe[:, None]
        self._set(ok, slot=slot, t_start=np.full(len(pos), now), duration=safe, start=start,
                  velocity=velocity, leap=np.zeros(len(pos)))
        self.arrived = self.arrived | ok  # on its own slot already: settles, then rejoins
        self._log(now, "return", uavs=_names(ok))

    def _retire(self, now: float, g, origins: np.ndarray) -> None:
        """Flights of struck UAVs end; a UAV the env handed its hole has arrived, and its
        flight ends once it has settled on the slot (CCC's rule) in its own estimate of
        the frame (``origins`` (N, 2) m, :meth:`frame_origins`)."""
        f = self.flights
        on = f.slot >= 0
        struck = on & ~np.asarray(g.alive)
        handed = on & ~struck & (np.asarray(g.slot_of) == f.slot)
        if (handed & ~self.arrived).any():
            self._log(now, "arrived", uavs=_names(handed & ~self.arrived))
        self.arrived = self.arrived | handed
        slot_pos = self._slot_world(origins, f.slot)
        error = np.linalg.norm(np.asarray(g.pos) - slot_pos, axis=1)
        vel = np.asarray(g.vel)
        speed = np.hypot(*(vel[:, :2] - self.formation_velocity).T)
        settled = handed & (error < SETTLED_POSITION) & (speed < SETTLED_SPEED) & \
            (np.abs(vel[:, 2]) < SETTLED_SPEED)
        done = struck | settled
        if done.any():
            self._set(done, slot=-1)

    def _track(self, now: float, g, origins: np.ndarray) -> np.ndarray:
        """Consensus over the heard graph, NFTSM on the flights (CCC's execution); after
        its flight's time a UAV tracks its hole in its own frame estimate ``origins``."""
        f = self.flights
        tracked = np.flatnonzero(f.slot >= 0)
        pos, vel, acc = flight_reference(f, now, self.formation_velocity)
        after = (now > f.t_start + f.duration)[tracked]
        pos = pos[tracked]
        late = tracked[after]
        pos[after] = self._slot_world(origins[late], f.slot[late])
        searching = (now - (f.t_start + f.duration) > SEARCH_AFTER)[late] & ~self.arrived[late]
        if searching.any():
            k = late[searching]
            ds, dv, da = search_spiral(now - (f.t_start[k] + f.duration[k]) - SEARCH_AFTER)
            sel = np.flatnonzero(after)[searching]
            pos[sel, :2] += ds
            vel[k, :2] += dv
            acc[k, :2] += da
        s = {"alive": np.asarray(g.alive), "position": np.asarray(g.pos),
             "velocity": np.asarray(g.vel), "slot": np.asarray(g.slot_of),
             "formation_velocity": self.formation_velocity}
        return self.tracker.actions(s, None, s["slot"], tracked, pos, vel[tracked],
                                    acc[tracked], heard=g)


def _names(mask: np.ndarray) -> list[str]:
    return [f"uav_{i + 1}" for i in np.flatnonzero(mask)]


__all__ = ["BeliefRepairPolicy", "Flights", "flight_reference", "no_flights"]
