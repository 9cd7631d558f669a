"""RRT reconfiguration planner with the paper's goal bias 0.5 (Section IV), seeded.

The paper only says the RRT samples with probability 0.5 (we read: the goal is the sample
with probability 0.5) and re-plans until the formation is rebuilt. Ours plans every mover
in the 3-D formation frame, one after another (prioritised planning, longest move first):

- A tree grows from the mover's start by steps of at most ``step`` metres towards a sample
  that is the goal with probability ``goal_bias`` and else uniform in the workspace (the
  bounding box of all UAVs grown by ``margin``).
- Every edge is flown as a smoothstep segment (at rest at both ends) in the shortest time
  the eq. 34 speed and acceleration bounds allow, so each tree node has an arrival time.
  An edge is accepted if, along it, the mover keeps ``safe_distance`` from every UAV that
  stays (at rest in the frame) and from every mover planned before it *at the same
  times*, and stays within ``comm_distance`` of some other UAV (one that stays, an earlier
  mover at that time, or a later mover at its start; no farther than at its own start).
- When the tree reaches the goal, the mover must also be able to wait there until the
  earlier movers have finished. The path is then shortcut (random pairs of waypoints,
  seeded) and re-timed; a shortcut is kept only if the whole re-timed path stays clear.

A mover whose tree does not reach the goal in ``max_nodes`` samples gets a straight line
and the result is marked infeasible (``info["failed"]``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from swarm_env.planning.problem import PlanResult, ReconfigurationProblem, finish
from swarm_env.planning.trajectory import (
    SMOOTHSTEP_PEAK_SPEED,
    FrameTrajectories,
    smoothstep_duration,
    smoothstep_knots,
)
from swarm_env.validation import PlainFields, check_int, check_real

HOLD_CHECK_DT = 0.1  # s, sampling of the wait at the goal


@dataclass(frozen=True)
class RRTSettings(PlainFields):
    """RRT settings: the paper's goal bias and our step, budget and shortcut knobs."""

    goal_bias: float = 0.5
    step: float = 4.0  # m, longest tree edge
    max_nodes: int = 3000  # samples per mover before giving up
    margin: float = 10.0  # m, workspace = bounding box of all UAVs grown by this
    check_step: float = 0.5  # m, spacing of the collision checks along an edge
    shortcut_attempts: int = 60
    seed: int = 0

    def validate(self) -> RRTSettings:
        """Check every field; return self."""
        owner = "RRTSettings"
        check_real(owner, "goal_bias", self.goal_bias, low=0.0, high=1.0)
        for name in ("step", "margin", "check_step"):
            check_real(owner, name, getattr(self, name), low=0, low_open=True)
        for name in ("max_nodes", "shortcut_attempts", "seed"):
            check_int(owner, name, getattr(self, name), low=0)
        return self


class _Checker:
    """Collision and radio-range checks of one mover against the UAVs that stay, the movers
    planned before it (their :class:`FrameTrajectories`, or None) and, for radio range
    only, the movers planned after it (at their starts, where they are when it leaves)."""

    def __init__(self, problem: ReconfigurationProblem, start: np.ndarray,
                 earlier: FrameTrajectories | None, later: np.ndarray, check_step: float):
        self.problem = problem
        self.obstacles = problem.obstacles
        # a UAV that stays already closer than D_safe to the start may not get closer
        d0 = np.linalg.norm(self.obstacles - start, axis=-1)
        self.clearance = np.minimum(problem.safe_distance, 0.99 * d0)
        self.earlier = earlier
        self.radio = np.concatenate([self.obstacles, later])
        # radio range is required as far as the start has it (the start is not ours to fix)
        self.comm = problem.comm_distance
        if self.radio.shape[0] or earlier is not None:
            self.comm = max(self.comm, self._nearest(start[None], np.zeros(1))[0])
        else:
            self.comm = np.inf  # nobody to talk to
        self.check_step = check_step

    def _nearest(self, points: np.ndarray, times: np.ndarray) -> np.ndarray:
        """Distance (n,) m from each point to the nearest other UAV (stays, later, earlier)."""
        best = np.full(len(points), np.inf)
        if self.radio.shape[0]:
            best = np.linalg.norm(points[:, None, :] - self.radio, axis=-1).min(axis=-1)
        if self.earlier is not None:
            others, _, _ = self.earlier.evaluate(times)
            best = np.minimum(best, np.linalg.norm(others - points[:, None, :],
                                                   axis=-1).min(axis=-1))
        return best

    def duration(self, a: np.ndarray, b: np.ndarray) -> float:
        """Shortest smoothstep time (s) of the edge a -> b."""
        p = self.problem
        return float(smoothstep_duration(b - a, p.formation_velocity, p.v_max, p.a_max))

    def edge_clear(self, a: np.ndarray, b: np.ndarray, t_a: float, duration: float) -> bool:
        """Whether the smoothstep flight a -> b starting at t_a (s) keeps every constraint."""
        length = float(np.linalg.norm(b - a))
        n = int(np.ceil(SMOOTHSTEP_PEAK_SPEED * length / self.check_step)) + 2
        sigma = np.linspace(0.0, 1.0, n)
        s = 3 * sigma ** 2 - 2 * sigma ** 3
        points = a + np.outer(s, b - a)
        return self.points_clear(points, t_a + sigma * duration)

    def points_clear(self, points: np.ndarray, times: np.ndarray) -> bool:
        """Whether the mover at ``points`` (n, 3) at ``times`` (n,) keeps every constraint."""
        p = self.problem
        if self.obstacles.size:
            dist = np.linalg.norm(points[:, None, :] - self.obstacles, axis=-1)
            if np.any(dist < self.clearance):
                return False
        if self.earlier is not None:
            others, _, _ = self.earlier.evaluate(times)  # (n, E, 3)
            if np.any(np.linalg.norm(others - points[:, None, :], axis=-1) < p.safe_distance):
                return False
        return not np.any(self._nearest(points, times) > self.comm)

    def hold_clear(self, goal: np.ndarray, t_arrive: float) -> bool:
        """Whether the mover can wait at ``goal`` from t_arrive until the earlier movers end."""
        if self.earlier is None:
            return True
        end = float(self.earlier.durations.max())
        if end <= t_arrive:
            return True
        times = np.arange(t_arrive, end + HOLD_CHECK_DT, HOLD_CHECK_DT)
        return self.points_clear(np.tile(goal, (times.size, 1)), times)

    def path_clear(self, waypoints: np.ndarray) -> tuple[bool, np.ndarray]:
        """Re-time a stop-at-every-waypoint path and check it: (clear, durations (W-1,))."""
        durations = np.array([self.duration(a, b) for a, b in zip(waypoints[:-1],
                                                                  waypoints[1:])])
        t = 0.0
        for a, b, d in zip(waypoints[:-1], waypoints[1:], durations):
            if not self.edge_clear(a, b, t, d):
                return False, durations
            t += d
        return self.hold_clear(waypoints[-1], t), durations


def rrt_path(checker: _Checker, start: np.ndarray, goal: np.ndarray, bounds: np.ndarray,
             settings: RRTSettings, rng: np.random.Generator) -> np.ndarray | None:
    """Waypoints (W, 3) from start to goal grown by a goal-biased RRT; None on failure."""
    s = settings
    nodes = np.empty((s.max_nodes + 1, 3))
    parent = np.empty(s.max_nodes + 1, dtype=int)
    arrival = np.empty(s.max_nodes + 1)
    nodes[0], parent[0], arrival[0] = start, -1, 0.0
    count = 1
    for _ in range(s.max_nodes):
        sample = goal if rng.random() < s.goal_bias else rng.uniform(bounds[0], bounds[1])
        near = int(np.argmin(np.sum((nodes[:count] - sample) ** 2, axis=-1)))
        delta = sample - nodes[near]
        length = float(np.linalg.norm(delta))
        if length < 1e-9:
            continue
        new = sample if length <= s.step else nodes[near] + delta * (s.step / length)
        duration = checker.duration(nodes[near], new)
        if not checker.edge_clear(nodes[near], new, arrival[near], duration):
            continue
        nodes[count], parent[count] = new, near
        arrival[count] = arrival[near] + duration
        count += 1
        if np.array_equal(new, goal) and checker.hold_clear(goal, arrival[count - 1]):
            path = [count - 1]
            while parent[path[-1]] >= 0:
                path.append(parent[path[-1]])
            return nodes[path[::-1]].copy()
    return None


def shortcut(checker: _Checker, waypoints: np.ndarray, attempts: int,
             rng: np.random.Generator) -> np.ndarray:
    """Drop waypoints between random pairs while the re-timed path stays clear."""
    for _ in range(attempts):
        if len(waypoints) <= 2:
            break
        i, j = np.sort(rng.choice(len(waypoints), size=2, replace=False))
        if j - i < 2:
            continue
        candidate = np.concatenate([waypoints[:i + 1], waypoints[j:]])
        if checker.path_clear(candidate)[0]:
            waypoints = candidate
    return waypoints


def plan_rrt(problem: ReconfigurationProblem, settings: RRTSettings | None = None) -> PlanResult:
    """Collision-free paths for every mover by prioritised, goal-biased RRT (module doc)."""
    started = time.perf_counter()
    s = (settings or RRTSettings()).validate()
    p = problem
    if p.count == 0:
        raise ValueError("the problem has no movers")
    rng = np.random.default_rng(s.seed)
    bounds = p.workspace(s.margin)
    order = np.argsort(-np.linalg.norm(p.goals - p.starts, axis=-1), kind="stable")
    knots: list = [None] * p.count
    planned: list[int] = []
    failed, nodes_used = [], 0
    for i in order:
        earlier = FrameTrajectories.stack([knots[k] for k in planned]) if planned else None
        later = p.starts[[k for k in order if k != i and k not in planned]]
        checker = _Checker(p, p.starts[i], earlier, later.reshape(-1, 3), s.check_step)
        if np.linalg.norm(p.goals[i] - p.starts[i]) < 1e-9:
            waypoints = None
        else:
            waypoints = rrt_path(checker, p.starts[i], p.goals[i], bounds, s, rng)
        if waypoints is None:
            failed.append(int(i))
            waypoints = np.stack([p.starts[i], p.goals[i]])
        else:
            nodes_used += len(waypoints)
            waypoints = shortcut(checker, waypoints, s.shortcut_attempts, rng)
        _, durations = checker.path_clear(waypoints)
        knots[i] = smoothstep_knots(waypoints, np.maximum(durations, 1e-3))
        planned.append(int(i))
    return finish(p, FrameTrajectories.stack(knots), "rrt", started, failed=failed,
                  waypoints=[int(len(k[0])) for k in knots])
