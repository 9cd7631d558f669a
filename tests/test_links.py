"""The communication links are a sim output: one rule, and every consumer reads the
geometry's links, so a link absent there is absent for all of them."""

import numpy as np
import pytest

import swarm_env
from swarm_env.config import make_config
from swarm_env.envs.layers import ResidualLayer, ShiftLayer
from swarm_env.policies import CCCPolicy
from swarm_env.sim import links, topology
from swarm_env.sim.engine import SwarmEngine
from swarm_env.sim.observation import STATE_UAV_DIM, STATE_UAV_SLICES

SPACING = 10.0  # m, the default grid spacing
UAV_1, UAV_2, UAV_7 = 0, 1, 6  # UAV 1's neighbours on the grid: UAV 2 (+x) and UAV 7 (+y)


def _geometry(comm_radius=None, shift_uav_1=0.0):
    """One formed swarm (a live engine geometry view, B = 1) with UAV 1 moved
    ``shift_uav_1`` m along -x."""
    engine = SwarmEngine(make_config(initial="formed", comm_radius=comm_radius,
                                     backend="numpy"), 1)
    engine.reset(seeds=0)
    engine.state[0, UAV_1, 0] -= shift_uav_1
    engine.backend.refresh(np.arange(1))
    return engine, engine.geometry


def _without_link(geo, i, j):
    """The geometry with link i-j dropped, and the messages over it unheard (what a jammed
    link looks like)."""
    adjacency = np.array(geo.adjacency)
    adjacency[..., i, j] = adjacency[..., j, i] = False
    heard, heard_uav = np.array(geo.heard), np.array(geo.heard_uav)
    for a, b in ((i, j), (j, i)):
        lost = heard_uav[..., a, :] == b
        heard[..., a, :][lost] = False
        heard_uav[..., a, :][lost] = -1
    return geo._replace(adjacency=adjacency, heard=heard, heard_uav=heard_uav)


def _kick(geo, uav, dv=3.0):
    """The geometry with ``uav``'s velocity changed by ``dv`` m/s along x (links kept)."""
    vel = np.array(geo.vel)
    vel[..., uav, 0] += dv
    return geo._replace(vel=vel)


def test_the_sim_cuts_a_link_beyond_the_comm_radius():
    """UAV 1 2 m off its slot: 12 m from UAV 2 (beyond 10.5 m), 10.2 m from UAV 7."""
    _, geo = _geometry(comm_radius=10.5, shift_uav_1=2.0)
    assert not geo.adjacency[0, UAV_1, UAV_2] and not geo.adjacency[0, UAV_2, UAV_1]
    assert geo.adjacency[0, UAV_1, UAV_7]
    _, full = _geometry()
    assert full.adjacency[0, UAV_1, UAV_2]


@pytest.mark.parametrize("backend", ["numpy", "numba", "torch"])
def test_every_backend_computes_the_links_by_the_one_rule(backend):
    if backend == "torch":
        pytest.importorskip("torch")
    engine = SwarmEngine(make_config(backend=backend, comm_radius=12.0, initial="scatter",
                                     strikes={"rate": 1.0, "uavs_per_strike": 2},
                                     max_cycles=40), 2)
    engine.reset(seeds=3)
    rng = np.random.default_rng(1)
    cut = 0
    for _ in range(30):
        engine.step(rng.uniform(-0.5, 0.5, (2, 36, 3)))
        g = engine.geometry
        rule = links.uav_links(g.slot_of, g.alive, 6, 6, g.pos, 12.0)
        np.testing.assert_array_equal(g.adjacency, rule)
        cut += int((links.grid_pairs(g.slot_of, g.alive, 6, 6) & ~rule).sum())
    assert cut > 0  # the radius did cut links along the way


@pytest.mark.parametrize("how", ["comm_radius", "dropped"])
def test_a_link_absent_from_the_geometry_is_absent_for_every_consumer(how):
    """UAV 1's consensus command reacts to UAV 2's velocity only through a link between
    them: with the link cut by the sim's radius, or dropped from the geometry with its
    messages (as a jammer does), the residual layer, the shift layer and CCC ignore UAV 2,
    and they still hear UAV 7; with the link, they all react to UAV 2."""
    if how == "comm_radius":
        engine, geo = _geometry(comm_radius=10.5, shift_uav_1=2.0)
    else:
        engine, geo = _geometry()
        geo = _without_link(geo, UAV_1, UAV_2)
    _, linked = _geometry()
    config = engine.config
    learned = {3: np.zeros((1, 36, 3)), 4: np.zeros((1, 36, 4))}
    for layer in (ResidualLayer(config), ShiftLayer(config)):
        def command(g, layer=layer):
            return layer(g, learned[layer.action_dim])[0, UAV_1]
        np.testing.assert_array_equal(command(_kick(geo, UAV_2)), command(geo))
        assert np.abs(command(_kick(geo, UAV_7)) - command(geo)).max() > 1e-3
        assert np.abs(command(_kick(linked, UAV_2)) - command(linked)).max() > 1e-3

    def ccc_command(g, kicked=None):
        """CCC's action of UAV 1 from the state of ``g`` (``kicked``'s velocity changed)."""
        state = engine.global_state()[0].copy()
        if kicked is not None:
            start = kicked * STATE_UAV_DIM + STATE_UAV_SLICES["velocity"].start
            state[start] += 0.3  # + 3 m/s (velocities are stored / 10 m/s)
        policy = CCCPolicy(config)
        return policy(state, g.adjacency[0], heard=g.swarm(0))[UAV_1]

    np.testing.assert_array_equal(ccc_command(geo, UAV_2), ccc_command(geo))
    assert np.abs(ccc_command(geo, UAV_7) - ccc_command(geo)).max() > 1e-3
    assert np.abs(ccc_command(linked, UAV_2) - ccc_command(linked)).max() > 1e-3


def test_ccc_plans_on_the_links_it_is_given():
    """After a strike CCC repairs over the sim's links, and over links that split the
    formation it falls back to the overload re-plan: its graph is the links, not a copy."""
    env = swarm_env.parallel_env(strikes=[(0.1, ["uav_15"])], max_cycles=50)
    env.reset(seed=0)
    env.step({a: np.zeros(3) for a in env.agents})
    links_now = np.array(env.unwrapped.geometry.adjacency)
    split = links_now.copy()
    split[:, :18] = split[:18, :] = False  # nobody in the first three rows hears anyone
    reasons = {}
    for name, graph in (("sim", links_now), ("split", split)):
        policy = CCCPolicy.for_env(env)
        policy(env.state(), graph)
        reasons[name] = [e.get("reason") for e in policy.events if e["event"] == "overload"]
        if name == "sim":
            assert any(e["event"] == "repair" for e in policy.events)
    assert reasons == {"sim": [], "split": ["the communication graph is split"]}


def test_member_links_keep_only_links_between_members():
    full = links.uav_links(np.arange(36), np.ones(36, bool), 6, 6)
    members = np.ones(36, bool)
    members[UAV_2] = False
    kept = links.member_links(full, members)
    assert not kept[UAV_2].any() and not kept[:, UAV_2].any()
    assert kept[UAV_1, UAV_7] and (kept == (full & members[:, None] & members)).all()


def test_planned_links_move_only_the_re_slotted_uavs_links():
    """UAV 36 planned into slot 15 (0-based 14) takes slot 15's neighbours; the pairs that
    keep their slots keep the sim's links, a dropped one included."""
    slots = np.arange(36)
    alive = np.ones(36, bool)
    alive[14] = False  # uav_15 struck: its slot is the hole
    sim = links.uav_links(slots, alive, 6, 6)
    sim[UAV_1, UAV_2] = sim[UAV_2, UAV_1] = False  # a link the sim lost
    planned = slots.copy()
    planned[35] = 14
    out = links.planned_links(sim, slots, planned, alive, 6, 6)
    assert set(np.flatnonzero(out[35])) == {13, 15, 8, 20}  # slot 15's neighbours' owners
    assert not out[UAV_1, UAV_2]
    assert (out == out.T).all()
    keep = np.ones(36, bool)
    keep[35] = False
    np.testing.assert_array_equal(out[np.ix_(keep, keep)], sim[np.ix_(keep, keep)])
    # nobody re-slotted: the sim's links among the members, exactly
    np.testing.assert_array_equal(links.planned_links(sim, slots, slots, alive, 6, 6),
                                  links.member_links(sim, alive))


def test_the_laplacian_of_the_links_is_the_rule_of_eq_8():
    full = links.uav_links(np.arange(36), np.ones(36, bool), 6, 6)
    lap = topology.laplacian(full)
    assert lap[UAV_1, UAV_1] == 2 and lap[UAV_1, UAV_2] == -1 and lap[UAV_1, 2] == 0
    np.testing.assert_array_equal(lap.sum(axis=1), np.zeros(36))


def test_the_links_need_positions_with_a_comm_radius():
    with pytest.raises(ValueError, match="positions"):
        links.uav_links(np.arange(36), np.ones(36, bool), 6, 6, comm_radius=SPACING)


FILL_BOUND_PCT = 1.0
"""% of the spacing: the no-strike formation error stays below this under latency (the fill
radius is 5 %). The sender's own dead reckoning broke it from 4 steps on (seed 10000, 20 s:
6.1 % at latency 5, 16.6 % at 8, with holes); the reference prediction keeps 0.21 %."""


@pytest.mark.parametrize("latency, backend", [(5, "numpy"), (5, "numba"), (8, "numpy")])
def test_the_consensus_holds_the_formation_under_latency(latency, backend):
    from swarm_env.evaluation.runner import run_episode
    from swarm_env.scenarios import get_scenario
    kwargs = get_scenario("delayed").env_kwargs(10_000, strikes=[], max_cycles=200,
                                                comm={"latency": latency}, backend=backend)
    result = run_episode(CCCPolicy.for_env(swarm_env.parallel_env(**kwargs)), kwargs,
                         10_000, record=True)
    error = np.asarray(result.trace.formation_error_pct)
    assert error[50:].max() < FILL_BOUND_PCT
    assert result.metrics["hole_seconds"] == 0.0


def test_the_consensus_predicts_a_heard_neighbour_with_the_reference_velocity():
    # one heard neighbour, 5 steps old, flying 1 m/s faster than the reference in x
    heard_uav = np.array([[1, -1, -1, -1], [-1, -1, -1, -1]])
    sent = np.array([10.0, 0.0, 100.0])
    v_sent = np.array([3.0, 2.0, 0.0])
    age, dt, ref = 5, 0.1, np.array([2.0, 2.0])
    heard_vel = np.zeros((2, 4, 3))
    heard_vel[0, 0] = v_sent
    heard_pos = np.zeros((2, 4, 3))
    heard_pos[0, 0] = sent + v_sent * age * dt  # the sim's estimate: its own dead reckoning
    heard_age = np.array([[age, 0, 0, 0], [0, 0, 0, 0]])
    pos = np.array([[0.0, 0.0, 100.0], [12.0, 1.0, 100.0]])
    vel = np.array([[2.0, 2.0, 0.0], [3.0, 2.0, 0.0]])
    both = np.array([[False, True], [True, False]])
    dx, dv = links.staleness(both, heard_uav, heard_pos, heard_vel, heard_age, pos, vel, ref,
                             dt)
    predicted = sent + np.array([*ref, 0.0]) * age * dt
    np.testing.assert_allclose(dx[0], pos[1] - predicted)
    np.testing.assert_allclose(dv[0], vel[1] - v_sent)
    assert not dx[1].any() and not dv[1].any()
