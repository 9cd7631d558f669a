"""The communication model: what arrives, when, and what a UAV can know.

Physical and information facts: the loss frequency of the packet-loss model, the exact
latency of a message and of a relayed fact, jammed links carrying nothing, causality of
the local observation, partitions, and that perfect links change nothing.
"""

import numpy as np
import pytest

import swarm_env
from swarm_env.config import make_config
from swarm_env.control.consensus import consensus_acceleration
from swarm_env.envs.layers import ResidualLayer
from swarm_env.sim import comm, knowledge, links, topology
from swarm_env.sim.engine import SwarmEngine
from swarm_env.sim.local_observation import LOCAL_OBS_DIM, LOCAL_OBS_SLICES

N, DT = 36, 0.1


def _engine(swarms=1, seed=0, backend="numpy", **kwargs):
    engine = SwarmEngine(make_config(backend=backend, **kwargs), swarms)
    engine.reset(seeds=seed)
    return engine


def _hops(adjacency, sources):
    """Hop counts (N,) from the ``sources`` (N,) bool over ``adjacency`` (N, N); -1 beyond."""
    hops = np.where(sources, 0, -1)
    frontier = sources.copy()
    for h in range(1, len(sources)):
        frontier = (adjacency[frontier].any(axis=0)) & (hops < 0)
        if not frontier.any():
            break
        hops[frontier] = h
    return hops


def test_packet_loss_frequency_lies_in_its_binomial_interval_and_the_seed_fixes_it():
    """Over 8 swarms x 60 steps x 120 directed links the share of carried messages that
    were lost is within the 99.9 % interval of Binomial(n, 0.3); the same seed loses the
    same messages, another seed others."""
    p = 0.3
    engine = _engine(8, seed=4, comm={"packet_loss": p})
    lost_steps = []
    for _ in range(60):
        engine.step(np.zeros((8, N, 3)))
        lost_steps.append(engine.backend.comm.ring_from[:, 0].copy())
    m = [engine.episode_metrics(b) for b in range(8)]
    dropped = sum(e["messages_dropped"] for e in m)
    carried = dropped + sum(e["messages_delivered"] for e in m)
    assert sum(e["messages_blocked"] for e in m) == 0 and carried > 50_000
    half_width = 3.29 * np.sqrt(p * (1 - p) / carried)  # z of the two-sided 99.9 % interval
    assert abs(dropped / carried - p) < half_width
    again = _engine(8, seed=4, comm={"packet_loss": p})
    other = _engine(8, seed=5, comm={"packet_loss": p})
    same, different = [], []
    for t in range(5):
        for e in (again, other):
            e.step(np.zeros((8, N, 3)))
        same.append(np.array_equal(again.backend.comm.ring_from, lost_steps[t][:, None]))
        different.append(np.array_equal(other.backend.comm.ring_from, lost_steps[t][:, None]))
    assert all(same) and not any(different)


def test_loss_draws_are_uniform_and_independent_of_the_counter_order():
    key = np.uint64(12345)
    counter = np.arange(200_000, dtype=np.uint64)
    draws = comm.unit_draw(key, counter)
    assert draws.min() >= 0.0 and draws.max() < 1.0
    hist, _ = np.histogram(draws, bins=10, range=(0, 1))
    assert np.all(np.abs(hist - 20_000) < 3.29 * np.sqrt(20_000 * 0.9))
    assert abs(np.corrcoef(draws[:-1], draws[1:])[0, 1]) < 0.01  # neighbours uncorrelated
    # the counter of a directed link and step is unique
    c = comm.link_counter(np.arange(3)[:, None, None], np.arange(N)[None, :, None],
                          np.arange(4)[None, None, :], N)
    assert np.unique(c).size == 3 * N * 4


@pytest.mark.parametrize("latency", [1, 3])
def test_a_heard_position_is_the_neighbours_position_latency_steps_ago_dead_reckoned(latency):
    engine = _engine(1, seed=2, comm={"latency": latency}, initial="scatter")
    rng = np.random.default_rng(0)
    history = []
    for t in range(12):
        engine.step(rng.uniform(-0.3, 0.3, (1, N, 3)))
        g = engine.geometry.swarm(0)
        history.append((np.array(g.pos), np.array(g.vel), np.array(g.heard_uav)))
        if t + 1 < latency:
            assert not g.heard.any()  # nothing sent before the episode arrives
            continue
        assert g.heard.sum() > 50 and np.all(g.heard_age[g.heard] == latency)
        sent_pos, sent_vel, _ = history[t - latency] if t >= latency else (None, None, None)
        if sent_pos is None:
            continue
        i, k = np.nonzero(g.heard)
        j = g.heard_uav[i, k]
        expected = sent_pos[j] + sent_vel[j] * (latency * DT)
        np.testing.assert_allclose(g.heard_pos[i, k], expected, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(g.heard_vel[i, k], sent_vel[j])
        assert np.abs(g.heard_pos[i, k] - g.pos[j]).max() > 1e-4  # stale, not the truth


def test_hold_keeps_a_lost_message_for_hold_steps_and_ages_it():
    engine = _engine(2, seed=1, comm={"packet_loss": 0.5, "hold": 2})
    for t in range(1, 30):
        engine.step(np.zeros((2, N, 3)))
        g = engine.geometry
        assert np.all(g.heard_age[g.heard] <= 2)
        assert t < 2 or np.any(g.heard_age[g.heard] == 2)  # kept through two lost messages
        meant = links.grid_pairs(g.slot_of, g.alive, 6, 6).sum()
        assert g.heard.sum() < meant  # three losses in a row happen


def test_a_sensed_fact_reaches_hop_h_at_exactly_t0_plus_h_latency():
    """UAV 15 is struck at step 5; its grid neighbours sense the empty slot at once (hop 0)
    and every other UAV learns it exactly ``hops x latency`` steps later."""
    latency, strike_step = 2, 5
    engine = _engine(1, seed=0, comm={"latency": latency, "knowledge": True},
                     strikes=[(strike_step * DT, ["uav_15"])])
    slot = 14
    learned = np.full(N, -1)
    for t in range(1, 40):
        engine.step(np.zeros((1, N, 3)))
        g = engine.geometry.swarm(0)
        if t == strike_step:
            sensors = g.alive & (g.known_owner[:, slot] == -1)
            assert sensors.sum() == 4  # the 4 grid neighbours, not the diagonals
            hops = _hops(np.array(g.adjacency), sensors)
        knows = (g.known_owner[:, slot] == -1) & (learned < 0)
        learned[knows] = t
        assert np.all(g.known_time[g.alive & (g.known_owner[:, slot] == -1), slot]
                      >= strike_step * DT - 1e-9)
    alive = np.arange(N) != slot
    assert hops[alive].max() >= 5
    np.testing.assert_array_equal(learned[alive], strike_step + latency * hops[alive])


def test_latency_zero_floods_the_linked_part_of_the_swarm_within_the_step():
    engine = _engine(1, seed=0, comm={"knowledge": True}, strikes=[(0.5, ["uav_15"])])
    for _ in range(5):
        engine.step(np.zeros((1, N, 3)))
    g = engine.geometry.swarm(0)
    alive = np.array(g.alive)
    assert np.all(g.known_owner[alive, 14] == -1)
    assert np.all(g.known_time[alive] == pytest.approx(0.5))  # everyone's table is fresh
    np.testing.assert_array_equal(g.known_owner[alive], np.broadcast_to(g.owner, (35, N)))


def test_a_jammed_link_carries_nothing_and_the_consensus_ignores_it_once_it_aged_out():
    """A zone over UAV 15 from 1 s to 3 s, moving with the formation: no message from or to
    it arrives while it is active, its heard entries age out after ``hold`` steps, and the
    residual layer's consensus then ignores its velocity; afterwards it is heard again."""
    jam = {"time": 1.0, "duration": 2.0, "centre": (24.0, 24.0), "radius": 4.0,
           "velocity": (4.0, 4.0)}  # over slot 15 (20, 20) m, which flew 1 s at (4, 4) m/s
    hold = 3
    engine = _engine(1, seed=0, comm={"hold": hold}, strikes={"jamming": [jam]})
    layer = ResidualLayer(engine.config)
    u15, u16 = 14, 15
    zero = np.zeros((1, N, 3))
    for t in range(1, 45):
        engine.step(zero)
        g = engine.geometry
        jammed = 10 <= t < 30
        touching = (g.heard_uav[0, u15] >= 0).sum() + (g.heard_uav[0] == u15).sum()
        assert bool(g.adjacency[0, u15].any()) == (not jammed)
        if jammed:
            assert g.messages_blocked[0] == 8  # 4 links, both ways
            arrived = engine.backend.comm.next_arrived[0]
            to_or_from = (engine.backend.comm.next_uav[0] == u15)
            to_or_from[u15] = engine.backend.comm.next_uav[0, u15] >= 0
            assert np.all(arrived[to_or_from] < 10)  # nothing arrived since it began
        if t >= 10 + hold:
            assert (touching == 0) == jammed
        if jammed and t >= 10 + hold:
            kicked = g._replace(vel=np.array(g.vel))
            kicked.vel[0, u15, 0] += 3.0
            np.testing.assert_array_equal(layer(kicked, zero)[0, u16], layer(g, zero)[0, u16])
        if t == 35:
            kicked = g._replace(vel=np.array(g.vel))
            kicked.vel[0, u15, 0] += 3.0
            assert np.abs(layer(kicked, zero)[0, u16] - layer(g, zero)[0, u16]).max() > 1e-3


def test_a_jamming_zone_fixed_in_the_world_lets_the_formation_fly_out_of_it():
    fixed = {"time": 0.0, "duration": 100.0, "centre": (0.0, 0.0), "radius": 6.0}  # UAV 1
    moving = {**fixed, "velocity": (4.0, 4.0)}
    jammed = {}
    for name, zone in (("fixed", fixed), ("moving", moving)):
        engine = _engine(1, seed=0, strikes={"jamming": [zone]})
        counts = []
        for _ in range(30):
            engine.step(np.zeros((1, N, 3)))
            counts.append(int(engine.geometry.messages_blocked[0]))
        jammed[name] = counts
    assert jammed["moving"][0] > 0 and len(set(jammed["moving"])) == 1
    assert jammed["fixed"][0] > 0 and jammed["fixed"][-1] == 0


def test_the_local_observation_never_reacts_to_a_strike_before_hops_x_latency():
    """Two episodes with the same seed and actions, one with UAV 15 struck at step 5: each
    UAV's local observation is the same in both until the news can have reached it
    (its hop count from the sensors x latency), and changes exactly then."""
    latency, strike = 2, 5
    kwargs = dict(observation="local", comm={"latency": latency}, initial="formed")
    quiet = _engine(1, seed=3, **kwargs)
    struck = _engine(1, seed=3, strikes=[(strike * DT, ["uav_15"])], **kwargs)
    rng = np.random.default_rng(1)
    first = np.full(N, -1)
    for t in range(1, 40):
        actions = rng.uniform(-0.2, 0.2, (1, N, 3))
        quiet.step(actions)
        struck.step(actions)
        if t == strike:
            g = struck.geometry.swarm(0)
            sensors = g.alive & (g.known_owner[:, 14] == -1)
            hops = _hops(np.array(g.adjacency), sensors)
        a, b = quiet.observations()[0], struck.observations()[0]
        differs = np.any(a != b, axis=-1) & (first < 0)
        first[differs] = t
    alive = np.arange(N) != 14
    np.testing.assert_array_equal(first[alive], strike + latency * hops[alive])
    # the global observation of the same episodes reacts everywhere at once
    g_quiet = _engine(1, seed=3, comm={"latency": latency})
    g_struck = _engine(1, seed=3, comm={"latency": latency},
                       strikes=[(strike * DT, ["uav_15"])])
    for _ in range(strike):
        g_quiet.step(np.zeros((1, N, 3)))
        g_struck.step(np.zeros((1, N, 3)))
    assert np.all(np.any(g_quiet.observations()[0] != g_struck.observations()[0], axis=-1))


def test_the_local_observation_holds_no_truth_the_uav_could_not_know():
    """With the knowledge frozen by a long latency, the believed hole count stays 0 far
    from a strike although the sim has a hole, and the frame is the mission plan."""
    engine = _engine(1, seed=0, observation="local", comm={"latency": 50},
                     strikes=[(0.2, ["uav_15"])])
    for _ in range(10):
        engine.step(np.zeros((1, N, 3)))
    obs = engine.observations()[0]
    assert obs.shape == (N, LOCAL_OBS_DIM) and engine.obs_dim == LOCAL_OBS_DIM
    assert engine.geometry.holes[0].sum() >= 1
    fraction = obs[:, LOCAL_OBS_SLICES["believed_hole_fraction"]][:, 0]
    g = engine.geometry.swarm(0)
    near = g.alive & (g.known_owner[:, 14] == -1)
    assert np.all(fraction[near] > 0) and np.all(fraction[g.alive & ~near] == 0)
    np.testing.assert_allclose(g.plan_origin, engine.backend.comm.plan_start[0]
                               + np.array([4.0, 4.0]) * float(g.time), atol=1e-12)


def test_relays_struck_across_the_grid_split_it_into_partitions():
    column = [f"uav_{6 * r + 4}" for r in range(6)]  # the fourth column of the 6 x 6 grid
    engine = _engine(1, seed=0, strikes=[(0.5, column)], max_cycles=20)
    for _ in range(20):
        engine.step(np.zeros((1, N, 3)))
    metrics = engine.step_metrics(0)
    assert metrics["partitions"] == 2 and not metrics["connected"]
    episode = engine.episode_metrics(0)
    assert episode["partitions_max"] == 2
    assert episode["connected_fraction"] == pytest.approx(4 / 20)  # struck at step 5
    assert episode["partitions_mean"] == pytest.approx((4 * 1 + 16 * 2) / 20)
    assert topology.components(np.zeros((N, N), bool), np.ones(N, bool)) == N


def test_perfect_links_are_the_sims_links_and_states_exactly():
    """The defaults: heard == adjacency per direction with age 0 and the true states, and
    the layers' consensus is the Laplacian law on the adjacency, bit for bit."""
    engine = _engine(2, seed=5, initial="scatter", comm_radius=12.0,
                     strikes={"rate": 1.0, "uavs_per_strike": 2})
    layer = ResidualLayer(engine.config)
    rng = np.random.default_rng(0)
    for _ in range(20):
        engine.step(rng.uniform(-0.5, 0.5, (2, N, 3)))
        g = engine.geometry
        np.testing.assert_array_equal(links.heard_links(g.heard_uav, g.alive), g.adjacency)
        assert np.all(g.heard_age == 0)
        i = np.nonzero(g.heard)
        np.testing.assert_array_equal(g.heard_pos[i], g.pos[i[0], g.heard_uav[i]])
        attached = g.alive
        law = consensus_acceleration(
            g.pos, g.vel, layer.offsets[g.slot_of],
            topology.laplacian(links.member_links(g.adjacency, attached)), layer.w,
            engine.config.altitude, layer.settings.consensus, layer.drag) / layer.limits
        np.testing.assert_array_equal(layer.consensus(g, attached), law)
        assert g.messages_sent.sum() == g.messages_delivered.sum() + g.messages_blocked.sum()


def test_the_consensus_on_heard_estimates_is_eq_13_on_the_estimates():
    engine = _engine(1, seed=1, comm={"latency": 3, "packet_loss": 0.2, "hold": 2})
    for _ in range(15):
        engine.step(np.zeros((1, N, 3)))
    g = engine.geometry.swarm(0)
    members = np.array(g.alive)
    graph = links.heard_links(g.heard_uav, members)
    cfg = engine.config
    ref = np.array([*cfg.formation_velocity, 0.0])
    stale = links.staleness(graph, g.heard_uav, g.heard_pos, g.heard_vel, g.heard_age,
                            g.pos, g.vel, cfg.formation_velocity, cfg.control_dt)
    assert stale is not None
    offsets = np.zeros((N, 3))
    offsets[:, :2] = topology.slot_offsets(6, 6, 10.0)[g.slot_of]
    lap_e = topology.laplacian(graph) @ (g.pos - offsets) + stale[0]
    lap_v = topology.laplacian(graph) @ g.vel + stale[1]
    direct_e, direct_v = np.zeros((N, 3)), np.zeros((N, 3))
    for i in range(N):
        for k in range(4):
            j = g.heard_uav[i, k]
            if j >= 0 and members[i] and members[j]:
                # the sent position predicted over its age with the reference velocity
                sent = g.heard_pos[i, k] - g.heard_vel[i, k] * g.heard_age[i, k] * cfg.control_dt
                x_hat = sent + ref * g.heard_age[i, k] * cfg.control_dt
                direct_e[i] += (g.pos[i] - offsets[i]) - (x_hat - offsets[j])
                direct_v[i] += g.vel[i] - g.heard_vel[i, k]
    np.testing.assert_allclose(lap_e, direct_e, atol=1e-10)
    np.testing.assert_allclose(lap_v, direct_v, atol=1e-10)


def test_belief_helpers_on_the_truth_match_the_sims_target_holes_and_matching():
    engine = _engine(1, seed=0, strikes=[(0.1, ["uav_15", "uav_22"])])
    engine.step(np.zeros((1, N, 3)))
    g = engine.geometry.swarm(0)
    grid = engine.grid
    truth = np.broadcast_to(g.owner, (N, N))  # every UAV knowing the sim's slot table
    assert np.all(knowledge.believed_dead(truth) == 2)
    np.testing.assert_array_equal(knowledge.believed_target(truth, grid.rank)[0], g.target)
    holes = knowledge.believed_holes(truth, grid.rank)[0]
    np.testing.assert_array_equal(holes, g.target & (g.owner < 0))
    surplus = knowledge.believed_surplus(truth, grid.rank)[0]
    assert set(g.owner[surplus]) == set(np.flatnonzero(g.assigned >= 0))
    own = knowledge.own_hole(truth, g.slot_of, grid.rank, grid.offsets)
    np.testing.assert_array_equal(own[g.alive], g.assigned[g.alive])  # UAVs on their slots
    matched = knowledge.local_matching(truth, grid.rank, grid.offsets)
    assert (matched[0] >= 0).sum() == 2 and np.all(matched[:, ~surplus] == -1)


def test_local_matching_is_greedy_closest_pair_first():
    offsets = topology.slot_offsets(1, 5, 10.0)  # one row of 5 slots, trailing at x = 0
    rank = np.arange(5)
    # two believed lost: the target is slots 2-4, holes 2 and 4, surplus slots 0 and 1;
    # the closest pair (1, 2) first, then (0, 4), not the total-distance optimum
    table = np.array([[0, 1, -1, 3, -1]])
    assert knowledge.local_matching(table, rank, offsets).tolist() == [[4, 2, -1, -1, -1]]
    assert knowledge.own_hole(table, np.array([0]), rank, offsets).tolist() == [4]
    assert knowledge.believed_dead(table).tolist() == [2]


def test_bad_comm_input_names_the_field():
    with pytest.raises(ValueError, match=r"CommConfig.latency must be an integer in \[0, 50\]"):
        make_config(comm={"latency": 51})
    with pytest.raises(ValueError, match=r"EnvConfig.rows\*cols must be at most 1024"):
        make_config(rows=33, cols=32, comm={"knowledge": True})
    with pytest.raises(ValueError, match="EnvConfig.observation must be one of"):
        swarm_env.parallel_env(observation="nearby")
    with pytest.raises(TypeError, match="did you mean 'packet_loss'"):
        make_config(comm={"packetloss": 0.1})
    with pytest.raises(ValueError, match=r"StrikeConfig.jamming\[1\].radius"):
        make_config(strikes={"jamming": [(0, 1, (0, 0), 5), (0, 1, (0, 0), -5)]})
    with pytest.raises(ValueError, match="knowledge tables of 4000 swarms"):  # within the
        # engine's UAV bound (4096 swarms of 1024), beyond the knowledge tables' memory
        SwarmEngine(make_config(rows=32, cols=32, backend="numba", comm={"knowledge": True}),
                    4000)
    with pytest.raises(ValueError, match=r"EnvConfig.comm.packet_loss must be 0.0 on the "
                                         "torch backend"):
        make_config(backend="torch", comm={"packet_loss": 0.1})
    with pytest.raises(ValueError, match="EnvConfig.observation must be 'global' on the torch"):
        make_config(backend="torch", observation="local")


def test_pettingzoo_checks_pass_with_local_observations():
    from pettingzoo.test import api_test, parallel_api_test
    kwargs = dict(observation="local", comm={"latency": 2, "packet_loss": 0.2, "hold": 1},
                  strikes={"rate": 1.0, "start_time": 0.5}, max_cycles=60)
    parallel_api_test(swarm_env.parallel_env(**kwargs), num_cycles=60)
    api_test(swarm_env.env(**kwargs), num_cycles=30)


def test_every_face_takes_the_local_observation():
    env = swarm_env.parallel_env(observation="local", comm={"latency": 1})
    assert env.observation_space("uav_1").shape == (LOCAL_OBS_DIM,)
    obs, _ = env.reset(seed=0)
    assert obs["uav_1"].shape == (LOCAL_OBS_DIM,)
    assert env.observation_space("uav_1").contains(obs["uav_1"])
    from swarm_env.envs.vec_env import SwarmVecEnv
    venv = SwarmVecEnv(num_swarms=2, observation="local")
    assert venv.observation_space.shape == (LOCAL_OBS_DIM,)
    assert venv.reset().shape == (2 * N, LOCAL_OBS_DIM)
