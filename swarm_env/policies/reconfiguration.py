"""Comparison policies of the paper's Fig. 13: re-plan the whole formation on every strike.

All of them share one execution layer, :class:`ReconfigurationPolicy`, so that they differ
from each other only in the planner:

1. On every strike (a change in the set of alive UAVs) the policy reads ``env.state()``,
   takes the env's new target shape (the grid minus the trailing slots) and assigns every
   alive UAV a slot of it with :func:`~swarm_env.planning.assignment.formation_assignment`
   (bottleneck, then total squared move). The UAVs that must move are the *movers*; the
   others stay in formation.
2. The planner solves eq. 34 for the movers in the formation frame
   (:class:`~swarm_env.planning.problem.ReconfigurationProblem`: minimum time, per-axis
   acceleration bound, ``v_max``, safety distance to every other UAV, communication
   distance); its wall time is recorded. A plan that fails the dense eq. 34 check (the
   planner's best effort) is flown anyway and the ``plan`` event says ``feasible: False``.
3. Movers track their time-parametrised references with the paper's NFTSM law (eq. 17-18);
   after a reference ends they ride on their slot until the env hands it to them and they
   have settled, then rejoin the formation. Everyone else follows the consensus law
   (eq. 13) over the sim's links without the movers, exactly as in :class:`CCCPolicy`.
   References live in the frame of the UAVs that stay: its origin is the mean of
   ``p_i - E_i`` over them (the planned frame ``origin + v_f t`` when everyone moves), so
   a whole-formation move does not drag the frame its movers fly in.

Planners: :func:`~swarm_env.planning.straight.plan_straight` (synchronised straight lines,
:class:`WholeFormationPolicy`), PSO (:class:`PSOPolicy`), RRT (:class:`RRTPolicy`) and
direct collocation (:class:`CollocationPolicy`). Only ``env.config``, ``env.state()`` and
the geometry's communication links are used. A new strike while movers fly re-plans from
where everyone is (the new references start at rest in the frame, so a flying mover brakes
into them).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from swarm_env.config import EnvConfig
from swarm_env.control.consensus import ConsensusGains
from swarm_env.control.nftsm import NFTSMGains
from swarm_env.planning.assignment import formation_assignment
from swarm_env.planning.collocation import CollocationSettings, plan_collocation
from swarm_env.planning.problem import PlanResult, ReconfigurationProblem
from swarm_env.planning.pso import PSOSettings, plan_pso
from swarm_env.planning.rrt import RRTSettings, plan_rrt
from swarm_env.planning.straight import plan_straight
from swarm_env.planning.trajectory import FrameTrajectories
from swarm_env.policies.ccc import SETTLED_POSITION, SETTLED_SPEED
from swarm_env.policies.tracking import TrackingPolicy
from swarm_env.validation import PlainFields, check_instance, check_real

Planner = Callable[[ReconfigurationProblem], PlanResult]


@dataclass(frozen=True)
class ReconfigurationSettings(PlainFields):
    """Eq. 34 bounds and tracking gains shared by every comparison policy.

    ``v_max`` the paper's 8 m/s; ``a_max`` per-axis planning bound (m/s^2), half the env's
    8 m/s^2 so NFTSM keeps headroom for drag, disturbances and tracking errors;
    ``safe_distance`` D_safe (m), twice the env's 1 m collision distance for the same
    reason; ``comm_distance`` D_comm (m), None: the env's ``comm_radius`` or else two
    spacings.
    """

    v_max: float = 8.0
    a_max: float = 4.0
    safe_distance: float = 2.0
    comm_distance: float | None = None
    consensus: ConsensusGains = field(default_factory=ConsensusGains)
    nftsm: NFTSMGains = field(default_factory=NFTSMGains)

    def validate(self) -> ReconfigurationSettings:
        """Check the bounds and the nested gains; return self."""
        owner = "ReconfigurationSettings"
        for name in ("v_max", "a_max", "safe_distance"):
            check_real(owner, name, getattr(self, name), low=0, low_open=True)
        check_real(owner, "comm_distance", self.comm_distance, low=0, low_open=True,
                   optional=True)
        check_instance(owner, "consensus", self.consensus, ConsensusGains).validate()
        check_instance(owner, "nftsm", self.nftsm, NFTSMGains).validate()
        return self


@dataclass(frozen=True)
class PlannedMove:
    """One mover's planned flight, in world coordinates through the plan's moving frame.

    ``trajectory`` holds one frame trajectory; the frame started at ``origin`` (2,) m at
    ``t_start`` (s) and moves at ``formation_velocity`` (2,) m/s at ``altitude`` (m).
    ``uav`` and ``slot`` (the goal) are 0-based. Same interface as ``RepairPlan``.
    """

    uav: int
    slot: int
    t_start: float
    origin: tuple[float, float]
    formation_velocity: tuple[float, float]
    altitude: float
    trajectory: FrameTrajectories
    method: str

    @property
    def duration(self) -> float:
        """Flight time (s) to the goal slot."""
        return float(self.trajectory.durations[0])

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired world position, velocity, acceleration (3,) each at time t (s)."""
        pos, vel, acc = self.trajectory.evaluate(t - self.t_start)
        return _to_world(pos[0], vel[0], acc[0], t - self.t_start, np.asarray(self.origin),
                         np.asarray(self.formation_velocity), self.altitude)

    def to_dict(self) -> dict:
        """JSON-friendly description of the move."""
        return {"uav": f"uav_{self.uav + 1}", "slot": self.slot + 1, "t_start": self.t_start,
                "duration": self.duration, "method": self.method,
                "path_length": float(self.trajectory.path_lengths()[0])}


def _to_world(pos, vel, acc, tau, origin, vf, altitude):
    """Frame states (..., 3) at plan time ``tau`` (s) -> world position, velocity, accel."""
    world_pos = np.array(pos, dtype=float)
    world_pos[..., :2] += origin + vf * tau
    world_pos[..., 2] += altitude
    world_vel = np.array(vel, dtype=float)
    world_vel[..., :2] += vf
    return world_pos, world_vel, np.asarray(acc, dtype=float)


class ReconfigurationPolicy(TrackingPolicy):
    """Whole-formation re-planning with a pluggable eq. 34 planner (module docstring).

    ``planner(problem) -> PlanResult``; ``method`` names it in events and reports.
    Attributes after an episode: ``history`` (every :class:`PlannedMove`), ``plans``
    (the :class:`PlanResult` of every planning call), ``events`` and ``planning_time``
    (total planner wall time, s).
    """

    method = "planned"

    def __init__(self, config: EnvConfig, planner: Planner,
                 settings: ReconfigurationSettings | None = None, method: str | None = None):
        if not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig, got {type(config).__name__}")
        if not callable(planner):
            raise TypeError("planner must be callable: problem -> PlanResult")
        self.config = config
        self.settings = (settings or ReconfigurationSettings()).validate()
        if np.hypot(*config.formation_velocity) >= self.settings.v_max:
            raise ValueError(f"formation speed {np.hypot(*config.formation_velocity):.3g} m/s "
                             f"must be below v_max = {self.settings.v_max:.3g} m/s")
        self.planner = planner
        if method is not None:
            self.method = method
        self._init_tracking(config, self.settings.consensus, self.settings.nftsm)
        comm = self.settings.comm_distance
        self.comm_distance = comm if comm is not None else (
            config.comm_radius if config.comm_radius is not None else 2.0 * config.spacing)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Forget plans and history (call at every episode start; the planners draw from
        the generators of their own settings, so ``seed`` is not used)."""
        self.history: list[PlannedMove] = []
        self.plans: list[PlanResult] = []
        self.events: list[dict] = []
        self.planning_time = 0.0
        self._alive: np.ndarray | None = None
        self._movers = np.zeros(0, dtype=int)  # UAVs of the active plan
        self._goals = np.zeros(0, dtype=int)
        self._active = np.zeros(0, dtype=bool)  # still tracking (not yet rejoined)
        self._arrived = np.zeros(0, dtype=bool)
        self._trajectories: FrameTrajectories | None = None
        self._t0 = 0.0
        self._origin0 = np.zeros(2)

    # ------------------------------------------------------------------ acting
    def __call__(self, state: np.ndarray, links: np.ndarray, heard=None) -> np.ndarray:
        """Normalised actions (N, 3) for every UAV (zero rows for dead ones) from a state
        and the sim's communication links (N, N) bool (``env.unwrapped.geometry.adjacency``);
        ``heard``: the swarm's geometry, whose heard graph the consensus flies on."""
        s, t = self._decode(state)
        if self._alive is not None and np.any(s["alive"] != self._alive):
            self._plan(t, s)
        self._alive = s["alive"].copy()
        self._retire(t, s)
        moving = self._moving()
        tracked = np.flatnonzero(moving)
        refs = self._references(t, s, moving) if tracked.size else np.zeros((3, 0, 3))
        return self.tracker.actions(s, np.asarray(links, dtype=bool), s["slot"], tracked, *refs,
                                    heard=heard)

    def _moving(self) -> np.ndarray:
        """(N,) bool: the movers still tracking their plan."""
        moving = np.zeros(self.config.num_uavs, dtype=bool)
        moving[self._movers[self._active]] = True
        return moving

    def _frame_origin(self, s: dict, exclude: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        """Formation origin (2,) m: mean of p - E over alive UAVs not in ``exclude`` (N,)."""
        keep = s["alive"] & ~exclude
        if not keep.any():
            return fallback
        rel = s["position"][keep, :2] - self.offsets[s["slot"][keep], :2]
        return rel.mean(axis=0)

    def _references(self, t: float, s: dict, moving: np.ndarray):
        """World references (A, 3) of the active movers, in the frame of the UAVs that stay;
        on their slot once their flight has ended."""
        tau = t - self._t0
        vf = s["formation_velocity"]
        origin = self._frame_origin(s, moving, self._origin0 + vf * tau)
        traj = self._trajectories
        pos, vel, acc = traj.evaluate(tau)
        done = (tau > traj.durations)[:, None]
        pos = np.where(done, self.offsets[self._goals], pos)
        vel = np.where(done, 0.0, vel)
        acc = np.where(done, 0.0, acc)
        pos, vel, acc = _to_world(pos, vel, acc, 0.0, origin, vf, self.config.altitude)
        a = self._active
        order = np.argsort(self._movers[a])  # the order of np.flatnonzero(moving)
        return pos[a][order], vel[a][order], acc[a][order]

    # ---------------------------------------------------------------- planning
    def _log(self, t: float, kind: str, **details) -> None:
        self.events.append({"time": t, "event": kind, **details})

    def _retire(self, t: float, s: dict) -> None:
        """Movers that were struck stop; movers settled on their goal slot rejoin."""
        if not self._active.any():
            return
        uavs = self._movers
        struck = self._active & ~s["alive"][uavs]
        for u in uavs[struck]:
            self._log(t, "mover_struck", uav=f"uav_{u + 1}")
        self._active &= ~struck
        owns = s["slot"][uavs] == self._goals
        newly = self._active & owns & ~self._arrived
        for u, k in zip(uavs[newly], self._goals[newly]):
            self._log(t, "arrived", uav=f"uav_{u + 1}", slot=int(k) + 1,
                      flight_time=t - self._t0)
        self._arrived |= newly
        origin = self._frame_origin(s, self._moving(), s["origin"])
        slot_xy = origin + self.offsets[self._goals, :2]
        error = np.hypot(*(s["position"][uavs, :2] - slot_xy).T)
        error = np.hypot(error, s["position"][uavs, 2] - self.config.altitude)
        rel_v = s["velocity"][uavs].copy()
        rel_v[:, :2] -= s["formation_velocity"]
        settled = self._active & owns & (error < SETTLED_POSITION) & \
            (np.abs(rel_v).max(axis=-1) < SETTLED_SPEED)
        for u, k in zip(uavs[settled], self._goals[settled]):
            self._log(t, "rejoined_formation", uav=f"uav_{u + 1}", slot=int(k) + 1)
        self._active &= ~settled

    def _plan(self, t: float, s: dict) -> None:
        """Assign every alive UAV a slot of the new target shape and plan the movers."""
        cfg = self.config
        alive, slot = s["alive"], s["slot"]
        uavs = np.flatnonzero(alive)
        slots = np.flatnonzero(s["target"])
        origin = self._frame_origin(s, self._moving(), s["origin"])
        self._active = np.zeros(0, dtype=bool)
        self._movers = np.zeros(0, dtype=int)
        if uavs.size == 0:
            return
        if slots.size != uavs.size:
            raise RuntimeError(f"target shape has {slots.size} slots for {uavs.size} alive UAVs")
        rel = s["position"].copy()
        rel[:, :2] -= origin
        rel[:, 2] -= cfg.altitude
        goal = slots[formation_assignment(rel[uavs, :2], self.offsets[slots, :2])]
        away = np.linalg.norm(rel[uavs, :2] - self.offsets[goal, :2], axis=-1) > cfg.fill_radius
        moves = away | (goal != slot[uavs])
        movers, goals = uavs[moves], goal[moves]
        if movers.size == 0:
            self._log(t, "no_moves", method=self.method)
            return
        st = self.settings
        problem = ReconfigurationProblem(
            starts=rel[movers], goals=self.offsets[goals], obstacles=rel[uavs[~moves]],
            formation_velocity=s["formation_velocity"], v_max=st.v_max, a_max=st.a_max,
            safe_distance=st.safe_distance, comm_distance=self.comm_distance)
        result = self.planner(problem)
        self.plans.append(result)
        self.planning_time += result.planning_time
        self._log(t, "plan", method=self.method, movers=int(movers.size),
                  duration=result.duration, planning_time=result.planning_time,
                  feasible=result.feasible, worst=result.worst)
        self._movers, self._goals = movers, goals
        self._active = np.ones(movers.size, dtype=bool)
        self._arrived = np.zeros(movers.size, dtype=bool)
        self._trajectories = result.trajectories
        self._t0, self._origin0 = t, origin
        vf = tuple(float(v) for v in s["formation_velocity"])
        for k, (u, g) in enumerate(zip(movers, goals)):
            self.history.append(PlannedMove(
                int(u), int(g), t, (float(origin[0]), float(origin[1])), vf, cfg.altitude,
                result.trajectories.subset([k]), self.method))


class WholeFormationPolicy(ReconfigurationPolicy):
    """Whole-formation reassignment, every mover on a synchronised straight line."""

    method = "whole-formation"

    def __init__(self, config: EnvConfig, settings: ReconfigurationSettings | None = None):
        super().__init__(config, plan_straight, settings)


class PSOPolicy(ReconfigurationPolicy):
    """Whole-formation reassignment, trajectories from the paper's PSO (seeded)."""

    method = "pso"

    def __init__(self, config: EnvConfig, pso: PSOSettings | None = None,
                 settings: ReconfigurationSettings | None = None):
        self.pso = (pso or PSOSettings()).validate()
        super().__init__(config, lambda problem: plan_pso(problem, self.pso), settings)


class RRTPolicy(ReconfigurationPolicy):
    """Whole-formation reassignment, collision-free paths from RRT with goal bias 0.5."""

    method = "rrt"

    def __init__(self, config: EnvConfig, rrt: RRTSettings | None = None,
                 settings: ReconfigurationSettings | None = None):
        self.rrt = (rrt or RRTSettings()).validate()
        super().__init__(config, lambda problem: plan_rrt(problem, self.rrt), settings)


class CollocationPolicy(ReconfigurationPolicy):
    """Whole-formation reassignment, minimum-time trajectories by direct collocation."""

    method = "collocation"

    def __init__(self, config: EnvConfig, collocation: CollocationSettings | None = None,
                 settings: ReconfigurationSettings | None = None):
        self.collocation = (collocation or CollocationSettings()).validate()
        super().__init__(config, lambda problem: plan_collocation(problem, self.collocation),
                         settings)
