"""Controllers alone: repair planner (eq. 14-16), NFTSM (eq. 17-18), consensus (eq. 13)."""

import itertools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from swarm_env.control import (
    ConsensusGains,
    NFTSMGains,
    NoInterceptError,
    assign_repairs,
    consensus_acceleration,
    intercept_time,
    nftsm_acceleration,
    plan_repair,
    sig,
)
from swarm_env.control.repair import bottleneck_assignment
from swarm_env.sim.links import uav_links
from swarm_env.sim.topology import laplacian, slot_offsets


def test_planner_reproduces_eq_33():
    """UAV 26 struck at slot (10, 40), UAV 1 at (0, 0): xd = 4.628 t, yd = 6.526 t,
    zd = -0.3184 t^2 + 5.0473 t + 100, each coefficient within 0.5%."""
    plan = plan_repair(0, 25, 0.0, np.array([0.0, 0.0, 100.0]), np.array([10.0, 40.0, 100.0]),
                       np.array([4.0, 4.0]), v_max=8.0, leap_height=20.0)
    d = plan.to_dict()
    assert d["xd"][0] == pytest.approx(4.628, rel=5e-3)
    assert d["yd"][0] == pytest.approx(6.526, rel=5e-3)
    assert d["zd"][0] == pytest.approx(-0.3184, rel=5e-3)
    assert d["zd"][1] == pytest.approx(5.0473, rel=5e-3)
    assert d["zd"][2] == pytest.approx(100.0, rel=5e-3)
    assert d["xd"][1] == d["yd"][1] == 0.0
    assert plan.duration == pytest.approx(15.85, abs=0.01)
    pos, _, _ = plan.reference(plan.duration)  # lands on the slot, which moved on
    np.testing.assert_allclose(pos, [10 + 4 * plan.duration, 40 + 4 * plan.duration, 100.0])
    assert np.hypot(*plan.reference(0.5 * plan.duration)[1][:2]) == pytest.approx(8.0)
    np.testing.assert_allclose(plan.reference(plan.duration + 1.0)[1], [4.0, 4.0, 0.0])
    assert plan.reference(plan.duration / 2)[0][2] == pytest.approx(120.0)  # 20 m leap


COORD = st.floats(-200, 200, allow_nan=False)


@given(COORD, COORD, st.floats(-7.5, 7.5), st.floats(-7.5, 7.5), st.floats(8.0, 12.0))
@settings(max_examples=300, deadline=None)
def test_intercept_time_is_the_smallest_positive_root(x, y, vx, vy, v_max):
    assume(np.hypot(vx, vy) < v_max - 0.05 and np.hypot(x, y) > 1e-3)
    r0, vf = np.array([x, y]), np.array([vx, vy])
    t = float(intercept_time(r0, vf, v_max))
    assert np.isfinite(t) and t > 0
    assert np.linalg.norm(r0 + vf * t) == pytest.approx(v_max * t, rel=1e-9, abs=1e-9)
    earlier = np.linspace(0, t, 200, endpoint=False)[1:]
    assert np.all(np.linalg.norm(r0 + vf * earlier[:, None], axis=1) > v_max * earlier)


@given(st.floats(1, 100), st.floats(-100, 100), st.floats(8.5, 20))
@settings(max_examples=100, deadline=None)
def test_no_intercept_when_the_formation_outruns_v_max(ahead, side, speed):
    """A slot ahead of a UAV in a formation faster than v_max can never be caught."""
    vf = np.array([speed, 0.0])
    r0 = np.array([ahead, side])
    assert np.isinf(intercept_time(r0, vf, 8.0))
    with pytest.raises(NoInterceptError, match="cannot reach"):
        plan_repair(0, 5, 0.0, np.zeros(3), np.array([ahead, side, 100.0]), vf, 8.0, 20.0)


def test_formation_faster_than_v_max_can_still_catch_slots_coming_back():
    t = float(intercept_time(np.array([-50.0, 0.0]), np.array([10.0, 0.0]), 8.0))
    assert t == pytest.approx(50.0 / 18.0)


@pytest.mark.parametrize("seed", range(30))
def test_bottleneck_assignment_is_optimal_by_brute_force(seed):
    rng = np.random.default_rng(seed)
    rows, cols = rng.integers(2, 6), None
    cols = int(rng.integers(1, rows + 1))
    cost = rng.uniform(1, 20, (rows, cols)).round(1)
    cost[rng.uniform(size=cost.shape) < 0.15] = np.inf
    best = None
    for perm in itertools.permutations(range(rows), cols):
        c = cost[list(perm), range(cols)]
        key = (c.max(), c.sum())
        if np.isfinite(key[0]) and (best is None or key < best):
            best = key
    if best is None:
        with pytest.raises(NoInterceptError):
            bottleneck_assignment(cost)
        return
    r, c = bottleneck_assignment(cost)
    got = cost[r, c]
    assert len(set(r)) == cols and sorted(c) == list(range(cols))
    assert got.max() == pytest.approx(best[0])
    assert got.sum() == pytest.approx(best[1])


def test_several_holes_get_distinct_leaps_and_minimal_longest_time():
    offsets = slot_offsets(6, 6, 10.0)
    world = np.column_stack([offsets, np.full(36, 100.0)])
    uavs, holes = np.array([0, 1, 6]), np.array([14, 21, 27])
    plans = assign_repairs(uavs, world[uavs], holes, world[holes], np.array([4.0, 4.0]), 0.0,
                           8.0, 20.0, 5.0)
    assert sorted(p.slot for p in plans) == sorted(holes)
    assert len({p.leap_height for p in plans}) == 3
    longest = max(p.duration for p in plans)
    for perm in itertools.permutations(uavs):
        r0 = world[holes, :2] - world[list(perm), :2]
        assert intercept_time(r0, np.array([4.0, 4.0]), 8.0).max() >= longest - 1e-9


def test_short_flights_get_lower_leaps_with_a_climb_rate_cap():
    plan = plan_repair(0, 1, 0.0, np.array([0.0, 0.0, 100.0]), np.array([10.0, 0.0, 100.0]),
                       np.array([4.0, 4.0]), 8.0, 20.0, max_climb_rate=8.0)
    assert plan.leap_height == pytest.approx(8.0 * plan.duration / 4.0)
    assert plan.leap_coefficients[1] == pytest.approx(8.0)


def test_sig_keeps_the_sign_where_plain_powers_give_nan():
    x = np.array([-8.0, -1.0, 0.0, 2.0])
    with np.errstate(invalid="ignore"):
        assert np.isnan(x ** (5 / 3)).any()
    np.testing.assert_allclose(sig(x, 5 / 3), [-32.0, -1.0, 0.0, 2 ** (5 / 3)])


@pytest.mark.parametrize("kwargs, message", [
    ({"p": 4}, "NFTSMGains.p must be a positive odd integer"),
    ({"q": -3}, "NFTSMGains.q must be a positive odd integer"),
    ({"p": 7, "q": 3}, r"NFTSMGains.p/q must be in \(1, 2\) \(got '7/3'\)"),
    ({"d": 3}, r"NFTSMGains.d/b must be >= p/q"), ({"r": 3}, "NFTSMGains.r/u must be >= 1"),
    ({"alpha": 0.0}, "NFTSMGains.alpha"), ({"p": 5.0}, "NFTSMGains.p must be an integer"),
])
def test_nftsm_gains_are_validated(kwargs, message):
    with pytest.raises(ValueError, match=message):
        NFTSMGains(**kwargs).validate()


@pytest.mark.parametrize("e0, v0", [(5.0, 0.0), (-3.0, 2.0), (0.2, -4.0)])
def test_nftsm_drives_a_double_integrator_to_the_reference(e0, v0):
    """From metres off, eq. 18 brings the error within the 0.5 m fill radius in 3 s, below
    0.15 m by 20 s, and it keeps shrinking.

    Near the origin the boundary layer and the sig(e')^(1/3) term leave a slow tail
    (a few mm/s at 0.1 m), which is why CCC hands a repair UAV back to the consensus
    law once it is within 0.25 m of its slot.
    """
    gains = NFTSMGains()
    e, v, dt = e0, v0, 1e-3
    history = []
    for _ in range(20_000):
        a = float(nftsm_acceleration(np.array(e), np.array(v), np.array(0.0), np.array(v),
                                     gains))
        v += dt * a
        e += dt * v
        history.append(abs(e))
    history = np.array(history)
    assert history[3_000:].max() < 0.5
    assert history[-1] < 0.15 and np.all(np.diff(history[10_000:]) <= 1e-12)


def test_consensus_is_at_rest_on_a_moving_formation():
    """Perfect formation at the formation velocity and altitude: zero command."""
    offsets = np.column_stack([slot_offsets(6, 6, 10.0), np.zeros(36)])
    pos = offsets + [3.0, 4.0, 100.0]
    vel = np.tile([4.0, 4.0, 0.0], (36, 1))
    lap = laplacian(uav_links(np.arange(36), np.ones(36, bool), 6, 6))
    acc = consensus_acceleration(pos, vel, offsets, lap, np.array([4.0, 4.0]), 100.0,
                                 ConsensusGains())
    np.testing.assert_allclose(acc, 0.0, atol=1e-12)
    pos[14, 0] += 1.0  # one UAV 1 m off: it is pulled back, its 4 neighbours towards it
    acc = consensus_acceleration(pos, vel, offsets, lap, np.array([4.0, 4.0]), 100.0,
                                 ConsensusGains())
    assert acc[14, 0] == pytest.approx(-4.0)
    assert all(acc[k, 0] == pytest.approx(1.0) for k in (8, 13, 15, 20))
    batched = consensus_acceleration(np.stack([pos, pos]), np.stack([vel, vel]), offsets, lap,
                                     np.array([4.0, 4.0]), 100.0, ConsensusGains())
    np.testing.assert_allclose(batched[1], acc)
