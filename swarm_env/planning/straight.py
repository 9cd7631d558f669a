"""Synchronised straight-line flights: the whole-formation reassignment's planner.

Every mover flies a smoothstep straight line in the formation frame and all arrive together
at T, the shortest time in which the slowest of them stays within the speed and per-axis
acceleration bounds of eq. 34. With the CAPT assignment of
:func:`swarm_env.planning.assignment.formation_assignment` such flights do not cross; the
check in :func:`swarm_env.planning.problem.check_plan` says whether they keep D_safe.
"""

from __future__ import annotations

import time

from swarm_env.planning.problem import PlanResult, ReconfigurationProblem, finish
from swarm_env.planning.trajectory import smoothstep_duration, straight_lines


def straight_line_duration(problem: ReconfigurationProblem) -> float:
    """Shortest common time T (s) of synchronised smoothstep straight lines (> 0)."""
    if problem.count == 0:
        raise ValueError("the problem has no movers")
    times = smoothstep_duration(problem.goals - problem.starts, problem.formation_velocity,
                                problem.v_max, problem.a_max)
    return max(float(times.max()), 1e-3)


def plan_straight(problem: ReconfigurationProblem) -> PlanResult:
    """All movers on straight lines, arriving together in the shortest feasible time T."""
    started = time.perf_counter()
    duration = straight_line_duration(problem)
    trajectories = straight_lines(problem.starts, problem.goals, duration)
    return finish(problem, trajectories, "straight", started)
