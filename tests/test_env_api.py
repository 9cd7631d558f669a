"""PettingZoo API compliance plus the checks the stock tests miss (DESIGN.md section 5)."""

import pickle
import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, max_cycles_test, parallel_api_test, render_test

import swarm_env

STRIKES = {"rate": 1.0, "start_time": 0.5}


def test_parallel_api_with_strikes_inside_the_tested_cycles():
    env = swarm_env.parallel_env(strikes=STRIKES, max_cycles=100)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        parallel_api_test(env, num_cycles=100)
    assert not [w for w in caught if "given" in str(w.message)]
    assert len(env.agents) < 36 or env.engine.steps[0] == 100


def test_aec_api():
    api_test(swarm_env.env(strikes=STRIKES, max_cycles=60), num_cycles=60)


def test_max_cycles():
    max_cycles_test(swarm_env)


def test_render_modes():
    render_test(lambda render_mode=None: swarm_env.env(render_mode=render_mode))


def test_rgb_frame_shows_holes_and_strikes():
    env = swarm_env.parallel_env(render_mode="rgb_array", strikes=[(0.1, ["uav_15"])])
    env.reset(seed=0)
    before = env.render()
    env.step({a: np.zeros(3) for a in env.agents})
    after = env.render()
    assert before.shape == (512, 512, 3) and before.dtype == np.uint8
    red = (after[..., 0] > 200) & (after[..., 1] < 120) & (after[..., 2] < 120)
    assert red.sum() > 100 and not ((before[..., 0] > 200) & (before[..., 1] < 120)
                                    & (before[..., 2] < 120)).sum() > 100
    assert ((after < 40).all(axis=-1)).sum() > 10  # the strike cross


def test_spaces_are_cached_identical_and_consistent():
    env = swarm_env.parallel_env()
    obs, _ = env.reset(seed=0)
    spaces = {id(env.observation_space(a)) for a in env.possible_agents}
    assert len(spaces) == 1
    assert env.possible_agents[0] == "uav_1" and env.possible_agents[25] == "uav_26"
    for a, o in obs.items():
        assert env.observation_space(a).contains(o)
    assert env.state_space.contains(env.state())
    assert env.action_space("uav_1").shape == (3,)
    assert swarm_env.parallel_env(action_mode="thrust_torque").action_space("uav_1").shape == (4,)


def _episode(seed, **kwargs):
    env = swarm_env.parallel_env(strikes={"rate": 0.5, "uavs_per_strike": 2}, max_cycles=120,
                                 initial="scatter", **kwargs)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    log = [{a: o.copy() for a, o in obs.items()}]
    while env.agents:
        actions = {a: rng.uniform(-1, 1, env.action_space(a).shape) for a in env.agents}
        obs, rew, term, trunc, info = env.step(actions)
        log.append((obs, rew, term, trunc, [info[a]["reward_terms"] for a in sorted(info)],
                    env.state()))
    return log, env.episode_metrics()


def _same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    return a == b or (a != a and b != b)


def test_full_episode_determinism_with_random_strikes():
    """Same seed: identical observations, rewards, terms, dones and states every step.

    PettingZoo's seed tests compare one step (parallel) or stop at the first death (AEC).
    """
    first, m1 = _episode(21)
    second, m2 = _episode(21)
    other, _ = _episode(22)
    assert len(first) == 121
    assert _same(first, second) and _same(m1, m2)
    assert not _same(first, other)
    assert m1["uavs_lost"] > 0


def test_reset_without_seed_continues_the_generator():
    env = swarm_env.parallel_env(initial="scatter")
    a, _ = env.reset(seed=5)
    b, _ = env.reset()
    c, _ = env.reset(seed=5)
    assert not np.array_equal(a["uav_1"], b["uav_1"])
    assert np.array_equal(a["uav_1"], c["uav_1"])


def test_pickle_round_trip_keeps_config():
    env = swarm_env.parallel_env(rows=4, cols=5, strikes=[(1.0, ["uav_3"])])
    clone = pickle.loads(pickle.dumps(env))
    assert clone.config == env.config
    clone.reset(seed=0)
    assert len(clone.agents) == 20


def test_infos_carry_reward_breakdown_and_metrics():
    env = swarm_env.parallel_env(max_cycles=3)
    env.reset(seed=0)
    for _ in range(3):
        _, rew, _, _, info = env.step({a: np.full(3, 0.5) for a in env.agents})
    for a, r in rew.items():
        assert sum(info[a]["reward_terms"].values()) == pytest.approx(r)
    assert info["uav_1"]["reward_terms"]["effort"] == pytest.approx(-0.01 * 0.75)
    episode = info["uav_1"]["episode"]
    for key in ("hole_seconds", "min_distance", "formation_error_pct", "energy",
                "reconfiguration_time_mean", "strikes", "collision_events"):
        assert key in episode


def test_decode_state_round_trips_positions():
    env = swarm_env.parallel_env(initial="paper")
    env.reset(seed=0)
    decoded = env.decode_state(env.state())
    np.testing.assert_allclose(decoded["position"], env.engine.state[0, :, :3], atol=1e-3)
    np.testing.assert_array_equal(decoded["slot"], np.arange(36))
    assert decoded["alive"].all()
    np.testing.assert_array_equal(decoded["holes"], env.engine.geometry.holes[0])
    assert decoded["holes"].all()  # the eq. 31 scatter starts far below 100 m


def test_paper_initial_condition_is_eq_31():
    env = swarm_env.parallel_env(initial="paper")
    env.reset(seed=0)
    pos = env.engine.state[0, :, :3]
    np.testing.assert_array_equal(pos[0], [6, 1, 34])
    np.testing.assert_array_equal(pos[25], [7, 42, 7])
    np.testing.assert_array_equal(pos[35], [55, 53, 32])
    assert np.allclose(env.engine.state[0, :, 3:], 0.0)
