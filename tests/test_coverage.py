"""Target shape, holes, footprint coverage and the formation frame (docs/design.md, section 5)."""

import numpy as np
import pytest
from conftest import make_engine, zero_actions

from swarm_env.sim import coverage as cov
from swarm_env.sim.topology import slot_offsets

OFFSETS = slot_offsets(6, 6, 10.0)


def formed_positions():
    pos = np.zeros((1, 36, 3))
    pos[0, :, :2] = OFFSETS
    pos[0, :, 2] = 100.0
    return pos


def test_trailing_order_starts_at_the_corner_opposite_the_heading():
    order = cov.trailing_order(OFFSETS, cov.heading_of((4.0, 4.0)))
    assert order[0] == 0 and order[-1] == 35  # UAV 1 trails, UAV 36 leads
    order_x = cov.trailing_order(OFFSETS, cov.heading_of((4.0, 0.0)))
    assert set(order_x[:6]) == set(np.arange(6) * 6)  # the x = 0 column trails
    assert order_x[0] in (0, 30)  # corners of that column go first
    order_back = cov.trailing_order(OFFSETS, cov.heading_of((-4.0, -4.0)))
    assert order_back[0] == 35


def test_target_shape_drops_trailing_slots():
    rank = np.empty(36, int)
    rank[cov.trailing_order(OFFSETS, cov.heading_of((4.0, 4.0)))] = np.arange(36)
    target = cov.target_mask(np.array([36, 35, 33]), rank)
    assert target[0].all()
    assert not target[1, 0] and target[1, 1:].all()
    assert target[2].sum() == 33 and not target[2, 0]


def test_perfect_formation_has_full_coverage_and_no_holes():
    pos = formed_positions()
    alive = np.ones((1, 36), bool)
    target = np.ones((1, 36), bool)
    coverage, best = cov.footprint_coverage(pos, alive, OFFSETS, target, 10.0, 100.0, True)
    assert coverage[0] == pytest.approx(1.0)
    filled, _, on_slot = cov.filled_slots(pos, alive, 6, 6, 10.0, 100.0, 0.5, 2.0)
    assert filled.all() and on_slot.all()


def test_shifted_uav_covers_half_its_slot_and_leaves_a_hole():
    pos = formed_positions()
    pos[0, 14, 0] += 5.0  # half a spacing towards its neighbour
    alive = np.ones((1, 36), bool)
    target = np.ones((1, 36), bool)
    _, best = cov.footprint_coverage(pos, alive, OFFSETS, target, 10.0, 100.0, False)
    assert best[0, 14] == pytest.approx(0.5)
    filled, _, _ = cov.filled_slots(pos, alive, 6, 6, 10.0, 100.0, 0.5, 2.0)
    assert not filled[0, 14] and filled[0].sum() == 35


def test_footprint_grows_with_altitude():
    pos = formed_positions()
    pos[0, 14, 2] = 150.0
    alive = np.zeros((1, 36), bool)
    alive[0, 14] = True
    target = np.ones((1, 36), bool)
    _, best = cov.footprint_coverage(pos, alive, OFFSETS, target, 10.0, 100.0, True)
    # 15 m footprint centred on slot 14 covers that slot and a quarter of each neighbour
    assert best[0, 14] == pytest.approx(1.0)
    assert best[0, 13] == pytest.approx(0.25)
    assert best[0, 7] == pytest.approx(0.0625)


def test_formation_frame_ignores_a_uav_flying_away():
    pos = formed_positions() + np.array([3.0, 2.0, 0.0])
    alive = np.ones((1, 36), bool)
    pos[0, 0, :2] += (40.0, 30.0)
    origin = cov.update_origin(np.array([[3.0, 2.0]]), np.zeros((1, 2)), pos,
                               OFFSETS[None], alive, 10.0)
    np.testing.assert_allclose(origin, [[3.0, 2.0]])


def test_arriving_uav_takes_over_the_vacant_slot_and_its_links():
    """Topology reconstruction: UAV 1 placed on struck UAV 26's slot takes slot 26."""
    engine = make_engine(strikes=[(0.1, ["uav_26"])], disturbance_phase="zero",
                         quadrotor={"disturbance_amplitude": 0.0})
    engine.step(zero_actions(engine))
    assert engine.geometry.holes[0].sum() == 1 and engine.geometry.holes[0, 25]
    engine.state[0, 0, :2] = engine.geometry.slot_world[0, 25, :2]  # moves with the frame
    engine.state[0, 0, 2] = 100.0
    engine.step(zero_actions(engine))
    assert engine.slot_of[0, 0] == 25
    assert engine.geometry.holes[0].sum() == 0
    assert engine.geometry.coverage[0] == pytest.approx(1.0, abs=1e-3)
    assert set(np.flatnonzero(engine.geometry.adjacency[0, 0]) + 1) == {20, 25, 27, 32}
    assert engine.geometry.connected[0]


def test_assigned_hole_matches_surplus_uavs_to_distinct_vacancies():
    """Three struck UAVs: the three surplus UAVs each see a different vacant slot."""
    engine = make_engine(strikes=[(0.1, ["uav_15", "uav_22", "uav_29"])])
    engine.step(zero_actions(engine))
    g = engine.geometry
    surplus = np.flatnonzero(~g.target[0, engine.slot_of[0]] & engine.alive[0])
    assert sorted(surplus + 1) == [1, 2, 7]
    picks = g.assigned[0, surplus]
    assert sorted(picks + 1) == [15, 22, 29]
    assert (g.assigned[0][~np.isin(np.arange(36), surplus)] == -1).all()
    obs = engine.observations()[0]
    from swarm_env.sim.observation import OBS_SLICES
    block = obs[:, OBS_SLICES["assigned_hole"]]
    assert (block[surplus, 0] == 1).all() and (block[np.setdiff1d(np.arange(36), surplus), 0]
                                                == 0).all()
    for i, s in zip(surplus, picks):
        np.testing.assert_allclose(block[i, 1:] * 10.0, g.slot_world[0, s] - g.pos[0, i],
                                   atol=1e-4)
    # the greedy match is the closest pair first
    d = np.linalg.norm(g.slot_world[0, picks, :2] - g.pos[0, surplus, :2], axis=1)
    holes_xy = g.slot_world[0][[14, 21, 28], :2]
    uavs_xy = g.pos[0][surplus, :2]
    all_pairs = np.linalg.norm(holes_xy[:, None, :] - uavs_xy[None, :, :], axis=-1)
    assert d.min() == pytest.approx(all_pairs.min())


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_repair_reward_is_the_progress_towards_the_assigned_hole(backend):
    """Potential-based: Phi(d) = d / 10 + 0.5 log(1 + d / 0.5) falls as it flies in."""
    engine = make_engine(backend=backend, strikes=[(0.1, ["uav_26"])], max_speed=None,
                         quadrotor={"disturbance_amplitude": 0.0})
    first = engine.step(zero_actions(engine))
    assert not first.terms["repair"].any()  # nobody was assigned at the start of the step
    g = engine.geometry
    to_hole = g.slot_world[0, 25] - g.pos[0, 0]
    engine.state[0, 0, 3:6] = [4.0, 4.0, 0.0] + 5.0 * to_hole / np.linalg.norm(to_hole)
    before = np.linalg.norm(to_hole)
    result = engine.step(zero_actions(engine))
    after = np.linalg.norm(engine.geometry.slot_world[0, 25] - engine.geometry.pos[0, 0])
    repair = result.terms["repair"][0]
    phi = lambda d: d / 10.0 + 0.5 * np.log1p(d / 0.5)  # noqa: E731
    assert repair[0] == pytest.approx(phi(before) - phi(after), rel=1e-9)
    assert after == pytest.approx(before - 0.5, abs=0.05)  # 5 m/s for 0.1 s
    assert np.count_nonzero(repair) == 1


@pytest.mark.parametrize("shift", [0.3, 2.0, 8.0])
def test_locked_frame_keeps_following_the_uavs_that_hold_their_slots(shift):
    """A whole-formation move of 20 of 36 UAVs (same direction, 3 m/s, still owning their
    old slots) must not drag a locked frame, however far into their flight they are; an
    unlocked frame (a scattered start) behaves as before: the inliers' mean if they are at
    least half, else every UAV's mean."""
    pos = formed_positions() + np.array([3.0, 2.0, 0.0])
    alive = np.ones((1, 36), bool)
    pos[0, :20, :2] += (shift, 0.0)
    frame_v = np.zeros((1, 36, 2))
    frame_v[0, :20, 0] = 3.0
    prev = np.array([[3.0, 2.0]])
    args = (prev, np.zeros((1, 2)), pos, OFFSETS[None], alive, 10.0)
    origin, locked = cov.follow_origin(*args, np.array([True]), frame_v)
    np.testing.assert_allclose(origin, prev)
    assert locked[0]
    origin, locked = cov.follow_origin(*args, np.array([False]), frame_v)
    expected = 3.0 + shift * 20 / 36  # all inliers, or fewer than half: all UAVs
    np.testing.assert_allclose(origin, [[expected, 2.0]])
    assert not locked[0]  # 16 of 36 hold: not enough to lock
    np.testing.assert_allclose(cov.update_origin(*args), origin)


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_unfilled_reward_is_each_uavs_share_of_the_holes(backend):
    """Summed over the swarm, ``unfilled`` is minus the number of holes at every step of a
    repair, and only a UAV without a filled target slot of its own pays it."""
    import swarm_env
    from swarm_env.policies import CCCPolicy

    env = swarm_env.parallel_env(strikes=[(1.0, ["uav_15", "uav_22"])], max_cycles=250,
                                 backend=backend, reward_weights={"unfilled": 2.0})
    policy = CCCPolicy.for_env(env)
    observations, _ = env.reset(seed=4)
    policy.reset(4)
    payers, steps_with_holes = set(), 0
    while env.agents:
        observations, _, _, _, infos = env.step(policy.act(observations, env))
        g = env.geometry
        paid = {a: i["reward_terms"]["unfilled"] for a, i in infos.items()}
        assert sum(paid.values()) == pytest.approx(-2.0 * g.holes.sum())
        payers |= {a for a, v in paid.items() if v}
        steps_with_holes += bool(g.holes.any())
    assert steps_with_holes > 50  # the repair took a while, and then ended
    assert not env.geometry.holes.any()
    # the two surplus UAVs of the trailing corner (heading (4, 4)) paid it, nobody else
    assert payers == {"uav_1", "uav_2"} or payers == {"uav_1", "uav_7"}


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_rematch_pays_the_potential_left_so_the_shaping_is_policy_invariant(backend):
    """With ``repair`` and ``rematch`` of equal weight, a repair UAV's shaping sums to the
    potential of its hole distance at the strike, whichever way it flies there: CCC's leap
    and the scripted flight earn the same shaping on the same strike."""
    import swarm_env
    from swarm_env.policies import CCCPolicy
    from swarm_env.policies.scripted import ScriptedRepairPolicy
    from swarm_env.sim.reward import repair_potential

    weights = {name: 0.0 for name in ("coverage", "holes", "formation", "collision",
                                      "connectivity", "effort")}
    weights.update(repair=1.0, rematch=1.0)
    shaping = {}
    for name, make in (("ccc", CCCPolicy.for_env), ("scripted", ScriptedRepairPolicy.for_env)):
        env = swarm_env.parallel_env(strikes=[(1.0, ["uav_15"])], max_cycles=300,
                                     backend=backend, reward_weights=weights)
        policy = make(env)
        observations, _ = env.reset(seed=2)
        policy.reset(2)
        total, start, settled, uav = 0.0, None, 0, None
        while env.agents:
            observations, _, _, _, infos = env.step(policy.act(observations, env))
            g = env.geometry
            if uav is None and (g.assigned >= 0).any():  # the strike step: the repair UAV
                uav = int(np.flatnonzero(g.assigned >= 0)[0])
                start = float(np.linalg.norm(g.slot_world[g.assigned[uav]] - g.pos[uav]))
            if uav is not None:
                terms = infos[f"uav_{uav + 1}"]["reward_terms"]
                total += terms["repair"] + terms["rematch"]
                settled += terms["rematch"] > 0
        assert settled == 1 and not env.geometry.holes.any()  # paid once, at the arrival
        shaping[name] = total
        # the strike step's progress is paid from the distance at the step's start
        assert total == pytest.approx(float(repair_potential(start, 10.0, 0.5)), abs=0.3)
    assert shaping["ccc"] == pytest.approx(shaping["scripted"], abs=1e-6)
