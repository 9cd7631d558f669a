"""The env-agnostic reconfiguration planners of eq. 34, tested alone (no env)."""

import dataclasses
import itertools

import numpy as np
import pytest

from swarm_env.planning import (
    CollocationSettings,
    FrameTrajectories,
    PSOSettings,
    ReconfigurationProblem,
    RRTSettings,
    check_plan,
    formation_assignment,
    frame_speed_limit,
    particle_swarm,
    plan_collocation,
    plan_pso,
    plan_rrt,
    plan_straight,
    smoothstep_duration,
    straight_line_duration,
    straight_lines,
    violations,
)
from swarm_env.planning.assignment import assignment_cost
from swarm_env.planning.collocation import _Transcription, radio_partners, straight_path_pairs

SLOTS = np.array([[10.0 * (k % 6), 10.0 * (k // 6), 0.0] for k in range(36)])
VF = np.array([4.0, 4.0])


def chain_problem():
    """Single hole at slot 15 (0-based 14) in the frame: the chain 0 -> 1 -> 2 -> 8 -> 14."""
    movers, goals = [0, 1, 2, 8], [1, 2, 8, 14]
    stay = [k for k in range(36) if k not in movers and k != 14]
    return ReconfigurationProblem(SLOTS[movers], SLOTS[goals], SLOTS[stay], VF)


def blocked_problem():
    """One mover whose straight line to its goal runs through a UAV that stays."""
    return ReconfigurationProblem(SLOTS[[0]], SLOTS[[14]], SLOTS[[7, 1, 6]], VF)


# ------------------------------------------------------------------ trajectories
def test_smoothstep_straight_line_is_exact_and_tight_on_the_bounds():
    delta = np.array([[10.0, 0.0, 0.0], [-10.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    times = smoothstep_duration(delta, VF, 8.0, 4.0)
    for d, T in zip(delta, times):
        traj = straight_lines(np.zeros((1, 3)), d[None], T)
        taus = np.linspace(0, T, 401)
        pos, vel, acc = traj.evaluate(taus)
        s = taus / T
        np.testing.assert_allclose(pos[:, 0], np.outer(3 * s ** 2 - 2 * s ** 3, d), atol=1e-9)
        world = vel[:, 0].copy()
        world[:, :2] += VF
        speed_ok = np.linalg.norm(world, axis=-1).max() <= 8.0 + 1e-9
        accel_ok = np.abs(acc).max() <= 4.0 + 1e-9
        assert speed_ok and accel_ok
        # tight: one of the two bounds is met with equality
        assert max(np.linalg.norm(world, axis=-1).max() / 8.0, np.abs(acc).max() / 4.0) == \
            pytest.approx(1.0, abs=2e-3)
    # forward (along v_f) is slower than backward in the frame
    assert times[0] > times[1]


def test_frame_speed_limit_reaches_v_max():
    u = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0 / np.sqrt(2), -1.0 / np.sqrt(2), 0]])
    lam = frame_speed_limit(u, VF, 8.0)
    world = u * lam[:, None]
    world[:, :2] += VF
    np.testing.assert_allclose(np.linalg.norm(world, axis=-1), 8.0)
    with pytest.raises(ValueError, match="below v_max"):
        frame_speed_limit(u, (8.0, 0.0), 8.0)


def test_stacking_splits_segments_without_changing_a_trajectory():
    t = np.array([0.0, 1.0, 3.0])
    p = np.array([[0.0, 0, 0], [1.0, 2, 0], [4.0, 0, 1]])
    v = np.array([[0.0, 0, 0], [1.0, -1, 0.5], [0.0, 0, 0]])
    alone = FrameTrajectories(t[None], p[None], v[None])
    longer = (np.linspace(0, 2, 6), np.zeros((6, 3)), np.zeros((6, 3)))
    stacked = FrameTrajectories.stack([(t, p, v), longer])
    assert stacked.times.shape == (2, 6)
    taus = np.linspace(-0.5, 3.5, 97)
    np.testing.assert_allclose(stacked.subset([0]).evaluate(taus)[0], alone.evaluate(taus)[0],
                               atol=1e-12)
    np.testing.assert_allclose(stacked.subset([0]).evaluate(taus)[1], alone.evaluate(taus)[1],
                               atol=1e-12)
    assert stacked.durations[0] == 3.0


@pytest.mark.parametrize("times, message", [
    (np.array([[0.0, 1.0, 1.0]]), "strictly increasing"),
    (np.array([0.0, 1.0]), "shape"),
    (np.array([[0.0, np.nan, 2.0]]), "finite"),
])
def test_bad_trajectories_raise(times, message):
    k = np.atleast_2d(times).shape[-1]
    with pytest.raises(ValueError, match=message):
        FrameTrajectories(times, np.zeros((1, k, 3)), np.zeros((1, k, 3)))


def test_problem_validation():
    with pytest.raises(ValueError, match="below v_max"):
        ReconfigurationProblem(SLOTS[[0]], SLOTS[[1]], SLOTS[[2]], (6.0, 6.0))
    with pytest.raises(ValueError, match="must match"):
        ReconfigurationProblem(SLOTS[[0, 1]], SLOTS[[1]], SLOTS[[2]], VF)
    with pytest.raises(ValueError, match="safe_distance"):
        ReconfigurationProblem(SLOTS[[0]], SLOTS[[1]], SLOTS[[2]], VF, safe_distance=0.0)
    with pytest.raises(ValueError, match="finite"):
        ReconfigurationProblem(SLOTS[[0]], np.full((1, 3), np.inf), SLOTS[[2]], VF)


def test_violations_see_a_collision_and_nothing_else():
    p = chain_problem()
    taus, pos, vel, acc = plan_straight(p).trajectories.sample(50)
    assert all(float(v) == 0.0 for v in violations(p, pos, vel, acc).values())
    crash = ReconfigurationProblem(SLOTS[[0, 2]], SLOTS[[2, 0]], np.zeros((0, 3)), VF)
    result = plan_straight(crash)  # head-on along the same line
    assert not result.feasible
    assert result.worst["safety"] > 1.0 and result.worst["min_distance"] < 1.0


# ------------------------------------------------------------------ assignment
def test_formation_assignment_is_bottleneck_then_squared_total_optimal(rng):
    for _ in range(5):
        positions = rng.uniform(0, 30, (6, 2))
        slots = rng.uniform(0, 30, (6, 2))
        goal = formation_assignment(positions, slots)
        assert sorted(goal) == list(range(6))
        longest, total = assignment_cost(positions, slots, goal)
        costs = [assignment_cost(positions, slots, np.array(perm))
                 for perm in itertools.permutations(range(6))]
        best_longest = min(c[0] for c in costs)
        assert longest == pytest.approx(best_longest)
        best_total = min(c[1] for c in costs if c[0] <= best_longest + 1e-9)
        assert total == pytest.approx(best_total)


def test_formation_assignment_shifts_a_chain_into_a_hole():
    """One hole: every mover moves one slot (10 m), none flies across the formation."""
    alive = [k for k in range(36) if k != 14]
    target = list(range(1, 36))  # the trailing corner (slot 0) drops out
    goal = np.array(target)[formation_assignment(SLOTS[alive, :2], SLOTS[target, :2])]
    moved = np.array(alive)[goal != np.array(alive)]
    longest, _ = assignment_cost(SLOTS[alive], SLOTS, goal)
    assert longest == pytest.approx(10.0)
    assert len(moved) == 4  # the Manhattan distance from the corner to slot 14
    with pytest.raises(ValueError, match="same n"):
        formation_assignment(SLOTS[:3, :2], SLOTS[:4, :2])


# ------------------------------------------------------------------ planners
def test_straight_lines_fill_the_chain_safely():
    p = chain_problem()
    result = plan_straight(p)
    assert result.feasible
    assert result.duration == pytest.approx(straight_line_duration(p))
    np.testing.assert_allclose(result.trajectories.ends, p.goals)


def test_particle_swarm_minimises_a_shifted_sphere():
    """The paper's w = 0.84, c = 2.03 keep the swarm oscillating (outside the usual stability
    region), so it homes in slowly: measured best cost 1e-3 to 5e-3 after 100 iterations."""
    settings = PSOSettings(particles=30, iterations=100)
    best, cost, history = particle_swarm(
        lambda x: np.sum((x - 1.5) ** 2, axis=-1), np.full(4, -5.0), np.full(4, 5.0),
        settings, np.random.default_rng(0))
    np.testing.assert_allclose(best, 1.5, atol=0.1)
    assert cost < 0.02 and np.all(np.diff(history) <= 0) and history[0] > 10 * cost


def test_pso_has_the_papers_settings_and_is_seeded():
    s = PSOSettings()
    assert (s.particles, s.iterations, s.inertia, s.learning) == (100, 200, 0.84, 2.03)
    p = chain_problem()
    small = PSOSettings(particles=20, iterations=15, seed=3)
    a, b = plan_pso(p, small), plan_pso(p, small)
    np.testing.assert_array_equal(a.trajectories.positions, b.trajectories.positions)
    c = plan_pso(p, dataclasses.replace(small, seed=4))
    assert not np.array_equal(a.trajectories.positions, c.trajectories.positions)


def test_pso_finds_a_feasible_minimum_time_plan_for_the_chain():
    p = chain_problem()
    result = plan_pso(p, PSOSettings(particles=50, iterations=60))
    assert result.feasible
    # no faster than the physics allows, and close to the straight-line optimum of its family
    assert straight_line_duration(p) <= result.duration < 1.25 * straight_line_duration(p)
    np.testing.assert_allclose(result.trajectories.ends, p.goals, atol=1e-9)


def test_rrt_goes_around_a_uav_in_the_way_and_is_seeded():
    p = blocked_problem()
    assert not plan_straight(p).feasible  # the straight line hits UAV 8's slot
    settings = RRTSettings(seed=5)
    a, b = plan_rrt(p, settings), plan_rrt(p, settings)
    assert a.feasible and not a.info["failed"]
    assert a.worst["min_distance"] >= p.safe_distance - 1e-6
    np.testing.assert_array_equal(a.trajectories.positions, b.trajectories.positions)
    assert RRTSettings().goal_bias == 0.5


def test_rrt_movers_avoid_each_other_in_time():
    """Two movers swap across the same corridor: the second must not meet the first."""
    p = ReconfigurationProblem(SLOTS[[0, 2]], SLOTS[[2, 0]], np.zeros((0, 3)), VF)
    result = plan_rrt(p, RRTSettings(seed=0))
    assert result.feasible and result.worst["min_distance"] >= p.safe_distance - 1e-6


def test_rrt_reports_a_failure_instead_of_hanging():
    p = ReconfigurationProblem(SLOTS[[0]], SLOTS[[14]], SLOTS[[14]] + [[0.5, 0.0, 0.0]], VF)
    result = plan_rrt(p, RRTSettings(max_nodes=200))
    assert result.info["failed"] == [0] and not result.feasible


def test_collocation_beats_the_straight_lines_and_keeps_the_constraints():
    p = chain_problem()
    result = plan_collocation(p)
    assert result.feasible, result.info
    assert result.info["success"] and result.info["max_defect"] < 1e-3
    assert result.duration < straight_line_duration(p)  # uses the full acceleration bound


def test_collocation_goes_around_a_uav_in_the_way():
    p = blocked_problem()
    result = plan_collocation(p, CollocationSettings(nodes=14))
    assert result.feasible, result.worst


def test_collocation_jacobians_and_hessians_match_finite_differences(rng):
    p = chain_problem()
    settings = CollocationSettings(nodes=5)
    tr = _Transcription(p, settings, straight_path_pairs(p, 12.0))
    z = tr.initial_guess(5.0)
    tr = _Transcription(p, settings, straight_path_pairs(p, 12.0),
                        radio_partners(p, tr.unpack(z)[1]))
    z = z + rng.normal(0.0, 0.3, tr.n)
    eps = 1e-6
    for fun, hess in ((tr.defects, tr.defects_hessian),
                      (tr.inequalities, tr.inequalities_hessian)):
        value, jac = fun(z)
        weights = rng.normal(size=value.size)
        numeric_j = np.empty((value.size, tr.n))
        numeric_h = np.empty((tr.n, tr.n))
        for i in range(tr.n):
            dz = np.zeros(tr.n)
            dz[i] = eps
            numeric_j[:, i] = (fun(z + dz)[0] - fun(z - dz)[0]) / (2 * eps)
            numeric_h[:, i] = (fun(z + dz)[1].T @ weights - fun(z - dz)[1].T @ weights) / (
                2 * eps)
        np.testing.assert_allclose(jac.toarray(), numeric_j, atol=1e-5)
        np.testing.assert_allclose(hess(z, weights).toarray(), numeric_h, atol=1e-5)


def test_collocation_refuses_oversized_problems():
    with pytest.raises(ValueError, match="max_variables"):
        plan_collocation(chain_problem(), CollocationSettings(max_variables=100))


@pytest.mark.parametrize("make, field, value", [
    (PSOSettings, "particles", 1), (PSOSettings, "inertia", -1.0),
    (PSOSettings, "duration_range", (2.0, 1.0)), (RRTSettings, "goal_bias", 1.5),
    (RRTSettings, "step", 0.0), (CollocationSettings, "method", "BFGS"),
    (CollocationSettings, "nodes", 2),
])
def test_bad_planner_settings_raise(make, field, value):
    with pytest.raises(ValueError, match=field):
        make(**{field: value}).validate()


def test_check_plan_rejects_a_plan_for_other_movers():
    with pytest.raises(ValueError, match="trajectories for"):
        check_plan(blocked_problem(), plan_straight(chain_problem()).trajectories)


def test_radio_range_is_kept_as_far_as_the_start_has_it():
    """l_i of eq. 34: within D_comm (20 m) of another UAV, or no farther than at the start."""
    far = ReconfigurationProblem([[0.0, 0, 0]], [[10.0, 0, 0]], [[-25.0, 0, 0]], VF)
    np.testing.assert_allclose(far.comm_limits, [25.0])
    result = plan_straight(far)  # ends 35 m from the only other UAV
    assert not result.feasible and result.worst["comm"] == pytest.approx(10.0)
    near = ReconfigurationProblem([[0.0, 0, 0]], [[10.0, 0, 0]], [[-5.0, 0, 0]], VF)
    np.testing.assert_allclose(near.comm_limits, [20.0])
    assert plan_straight(near).feasible  # ends 15 m away
    alone = ReconfigurationProblem([[0.0, 0, 0]], [[10.0, 0, 0]], np.zeros((0, 3)), VF)
    assert np.isinf(alone.comm_limits[0]) and plan_rrt(alone).feasible
