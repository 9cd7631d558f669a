"""The eq. 34 reconfiguration problem in the formation frame, and how to check a plan.

The paper's eq. 34::

    min_{u, T} T   s.t.  u_min <= u <= u_max,  T > 0,  x' = v,  v' = u,
                         h_i = |x_i(T) - x_m(T) - x_(i,m)|^2 = 0        (reconfigured formation)
                         g_i = d(x_i(t), x_j(t)) - D_safe >= 0          (safety distance)
                         l_i = d(x_i(t), x_j(t)) - D_comm >= 0          (communication distance)

Our reading, shared by every planner (docs/design.md, section 5: the formation frame moves at v_f):

- The movers' goals are fixed slots of the reconfigured formation (the env's target shape,
  assigned by :func:`swarm_env.planning.assignment.formation_assignment`), so ``h_i = 0``
  is a boundary condition: mover i ends at rest on ``goals[i]`` at T.
- ``u`` is the frame (= world) acceleration with a box bound ``|u_j| <= a_max`` per axis; the
  world speed ``|v_f + v|`` stays within the paper's ``v_max``.
- ``g``: every pair of movers, and every mover and every UAV that stays (``obstacles``, at
  rest in the frame), keeps ``safe_distance``.
- ``l``: printed as ``d - D_comm >= 0``, which would push UAVs *apart*; the sensible reading
  (a UAV must stay in radio range) is that every mover stays within ``D_comm`` of at least
  one other UAV (one that stays, or another mover at the same time), which is what we
  check, with each mover's limit raised to its distance at the start if that is already
  larger (a plan cannot fix where a UAV starts; ``comm_limits``). In a 10 m grid with
  D_comm = 20 m it only binds for high leaps or long detours.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from swarm_env.planning.trajectory import FrameTrajectories

CHECK_SAMPLES = 121  # time samples used to verify a plan's constraints
CONSTRAINT_TOLERANCE = 1e-3  # m, m/s, m/s^2: violations below this count as satisfied


class PlanningError(ValueError):
    """A planner could not produce any trajectory for the problem it was given."""


@dataclass(frozen=True)
class ReconfigurationProblem:
    """Eq. 34 for M movers in the formation frame (module docstring for the reading).

    ``starts``, ``goals`` (M, 3) frame positions (m; z relative to z0); ``obstacles``
    (K, 3) frame positions of the UAVs that stay; ``formation_velocity`` (2,) m/s;
    ``v_max`` world speed bound (m/s); ``a_max`` per-axis acceleration bound (m/s^2);
    ``safe_distance`` D_safe (m); ``comm_distance`` D_comm (m).
    """

    starts: np.ndarray
    goals: np.ndarray
    obstacles: np.ndarray
    formation_velocity: np.ndarray
    v_max: float = 8.0
    a_max: float = 4.0
    safe_distance: float = 2.0
    comm_distance: float = 20.0

    def __post_init__(self):
        starts = np.asarray(self.starts, dtype=float).reshape(-1, 3)
        goals = np.asarray(self.goals, dtype=float).reshape(-1, 3)
        obstacles = np.asarray(self.obstacles, dtype=float).reshape(-1, 3)
        vf = np.asarray(self.formation_velocity, dtype=float).reshape(-1)
        if starts.shape != goals.shape:
            raise ValueError(f"starts {starts.shape} and goals {goals.shape} must match")
        if vf.shape != (2,):
            raise ValueError(f"formation_velocity must have 2 entries, got {vf.shape}")
        for name, value in (("starts", starts), ("goals", goals), ("obstacles", obstacles),
                            ("formation_velocity", vf)):
            if not np.isfinite(value).all():
                raise ValueError(f"ReconfigurationProblem.{name} must be finite")
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        for name in ("v_max", "a_max", "safe_distance", "comm_distance"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"ReconfigurationProblem.{name} must be a finite number > 0 "
                                 f"(got {value!r})")
        if not vf @ vf < self.v_max ** 2:
            raise ValueError(f"the formation speed {np.hypot(*vf):.3g} m/s must be below "
                             f"v_max = {self.v_max:.3g} m/s")

    @property
    def count(self) -> int:
        """Number of movers M."""
        return self.starts.shape[0]

    @property
    def comm_limits(self) -> np.ndarray:
        """Per-mover radio range (M,) m: D_comm, or the start's distance to the nearest
        other UAV (mover or obstacle) where that is larger; inf for a lone UAV."""
        others = np.concatenate([self.starts, self.obstacles])
        dist = np.linalg.norm(self.starts[:, None, :] - others[None, :, :], axis=-1)
        dist[np.arange(self.count), np.arange(self.count)] = np.inf
        nearest = dist.min(axis=-1) if others.shape[0] > 1 else np.full(self.count, np.inf)
        return np.maximum(self.comm_distance, nearest)

    def workspace(self, margin: float) -> np.ndarray:
        """Bounding box (2, 3) of starts, goals and obstacles grown by ``margin`` (m)."""
        points = np.concatenate([self.starts, self.goals, self.obstacles])
        return np.stack([points.min(axis=0) - margin, points.max(axis=0) + margin])


def violations(problem: ReconfigurationProblem, pos: np.ndarray, vel: np.ndarray,
               acc: np.ndarray) -> dict[str, np.ndarray]:
    """Positive constraint violations of sampled states, summed over samples and pairs.

    ``pos``, ``vel``, ``acc`` (..., S, M, 3) frame states at S sample times (any leading
    batch, e.g. PSO particles). Returns name -> (...) arrays: ``speed`` (m/s over
    v_max), ``accel`` (m/s^2 over a_max per axis), ``safety`` (m under D_safe, mover pairs
    and movers vs obstacles), ``comm`` (m beyond D_comm to the nearest UAV that stays).
    """
    p = problem
    world_v = vel.copy()
    world_v[..., :2] += p.formation_velocity
    speed = np.maximum(np.linalg.norm(world_v, axis=-1) - p.v_max, 0.0).sum(axis=(-1, -2))
    accel = np.maximum(np.abs(acc) - p.a_max, 0.0).sum(axis=(-1, -2, -3))
    d2 = p.safe_distance ** 2
    safety = np.zeros(pos.shape[:-3])
    nearest2 = np.full(pos.shape[:-1], np.inf)  # (..., S, M) squared distance to the nearest
    m = pos.shape[-2]
    blocks = []
    # squared distances as |a|^2 + |b|^2 - 2 a.b (one matrix product, no (..., M, K, 3) array)
    sq = np.einsum("...k,...k->...", pos, pos)
    if m > 1:
        mm = sq[..., :, None] + sq[..., None, :] - 2.0 * pos @ np.swapaxes(pos, -1, -2)
        mm = np.maximum(mm, 0.0)
        mm[..., np.arange(m), np.arange(m)] = np.inf
        blocks.append((mm, 0.5))  # each mover pair appears twice
    if p.obstacles.shape[0]:
        obs = p.obstacles
        mk = sq[..., :, None] + np.sum(obs * obs, axis=-1) - 2.0 * pos @ obs.T
        blocks.append((np.maximum(mk, 0.0), 1.0))
    for block, weight in blocks:
        close = block < d2
        if close.any():
            gap = p.safe_distance - np.sqrt(block, where=close, out=np.full(block.shape, 0.0))
            safety = safety + weight * np.where(close, gap, 0.0).sum(axis=(-1, -2, -3))
        nearest2 = np.minimum(nearest2, block.min(axis=-1))
    comm = np.zeros_like(safety)
    if blocks:
        comm = np.maximum(np.sqrt(nearest2) - p.comm_limits, 0.0).sum(axis=(-1, -2))
    return {"speed": speed, "accel": accel, "safety": safety, "comm": comm}


def _distances_to_others(problem: ReconfigurationProblem, pos: np.ndarray) -> np.ndarray:
    """Distances (..., S, M, M + K) m from every mover to every mover (inf to itself) and
    to every UAV that stays, from sampled positions (..., S, M, 3)."""
    others = np.concatenate([pos, np.broadcast_to(problem.obstacles, (*pos.shape[:-2],
                                                                      *problem.obstacles.shape))],
                            axis=-2)
    diff = pos[..., :, None, :] - others[..., None, :, :]
    dist = np.sqrt(np.einsum("...k,...k->...", diff, diff))
    m = pos.shape[-2]
    dist[..., np.arange(m), np.arange(m)] = np.inf
    return dist


@dataclass
class PlanResult:
    """A planner's answer: trajectories of the movers and how good they are.

    ``duration`` T (s, the longest trajectory); ``planning_time`` wall time (s);
    ``feasible``: every eq. 34 constraint holds on :data:`CHECK_SAMPLES` samples;
    ``worst`` per constraint the largest single violation (m, m/s or m/s^2) and the
    smallest distance ``min_distance`` (m) between a mover and any other UAV; ``info``
    planner-specific details (iterations, solver status, ...).
    """

    trajectories: FrameTrajectories
    duration: float
    planning_time: float
    feasible: bool
    worst: dict[str, float]
    method: str
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-friendly summary (no trajectories)."""
        return {"method": self.method, "duration": self.duration,
                "planning_time": self.planning_time, "feasible": self.feasible,
                "worst": self.worst, "movers": self.trajectories.count, "info": self.info}


def check_plan(problem: ReconfigurationProblem, trajectories: FrameTrajectories,
               samples: int = CHECK_SAMPLES) -> tuple[bool, dict[str, float]]:
    """Verify a plan on dense samples: (feasible, worst violation per constraint).

    Also checks the goal condition h_i (``goal``: largest end-point error, m) and reports
    ``min_distance`` (m) between a mover and any other UAV over the plan.
    """
    if trajectories.count != problem.count:
        raise ValueError(f"plan has {trajectories.count} trajectories for {problem.count} movers")
    _, pos, vel, acc = trajectories.sample(samples)
    worst = {}
    for name, value in _worst_violations(problem, pos, vel, acc).items():
        worst[name] = float(value)
    worst["goal"] = float(np.linalg.norm(trajectories.ends - problem.goals, axis=-1).max())
    worst["start"] = float(np.linalg.norm(trajectories.starts - problem.starts, axis=-1).max())
    feasible = all(v <= CONSTRAINT_TOLERANCE for v in worst.values())
    worst["min_distance"] = float(min_distance(problem, pos))
    return feasible, worst


def _worst_violations(problem, pos, vel, acc) -> dict[str, float]:
    """Largest single violation per constraint over samples (S, M, 3)."""
    p = problem
    world_v = vel.copy()
    world_v[..., :2] += p.formation_velocity
    dist = _distances_to_others(p, pos)
    nearest = dist.min(axis=-1)
    comm = 0.0 if dist.shape[-1] == 1 else max(float((nearest - p.comm_limits).max()), 0.0)
    return {"speed": max(float(np.linalg.norm(world_v, axis=-1).max()) - p.v_max, 0.0),
            "accel": max(float(np.abs(acc).max()) - p.a_max, 0.0),
            "safety": max(p.safe_distance - float(nearest.min()), 0.0),
            "comm": comm}


def min_distance(problem: ReconfigurationProblem, pos: np.ndarray) -> float:
    """Smallest distance (m) between two movers or a mover and an obstacle in samples (S, M, 3)."""
    return float(_distances_to_others(problem, pos).min())


def finish(problem: ReconfigurationProblem, trajectories: FrameTrajectories, method: str,
           started: float, **info) -> PlanResult:
    """Check ``trajectories`` and wrap them in a :class:`PlanResult` (``started``: perf_counter)."""
    elapsed = time.perf_counter() - started
    feasible, worst = check_plan(problem, trajectories)
    return PlanResult(trajectories, float(trajectories.durations.max()), elapsed, feasible,
                      worst, method, info)
