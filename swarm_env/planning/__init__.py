"""Env-agnostic reconfiguration planners of the paper's Fig. 13 comparison (eq. 34).

Every planner takes a :class:`ReconfigurationProblem` (movers' starts and goals in the
moving formation frame, the UAVs that stay, speed / acceleration / safety / communication
bounds) and returns a :class:`PlanResult` with time-parametrised :class:`FrameTrajectories`
and its wall time. ``formation_assignment`` picks the goals (whole-formation reassignment).
"""

from swarm_env.planning.assignment import assignment_cost, formation_assignment
from swarm_env.planning.collocation import CollocationSettings, plan_collocation
from swarm_env.planning.problem import (
    PlanningError,
    PlanResult,
    ReconfigurationProblem,
    check_plan,
    violations,
)
from swarm_env.planning.pso import PSOSettings, particle_swarm, plan_pso
from swarm_env.planning.rrt import RRTSettings, plan_rrt
from swarm_env.planning.straight import plan_straight, straight_line_duration
from swarm_env.planning.trajectory import (
    FrameTrajectories,
    frame_speed_limit,
    smoothstep_duration,
    straight_lines,
)

__all__ = [
    "CollocationSettings",
    "FrameTrajectories",
    "PSOSettings",
    "PlanResult",
    "PlanningError",
    "RRTSettings",
    "ReconfigurationProblem",
    "assignment_cost",
    "check_plan",
    "formation_assignment",
    "frame_speed_limit",
    "particle_swarm",
    "plan_collocation",
    "plan_pso",
    "plan_rrt",
    "plan_straight",
    "smoothstep_duration",
    "straight_line_duration",
    "straight_lines",
    "violations",
]
