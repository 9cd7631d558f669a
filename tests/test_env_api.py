"""PettingZoo API compliance plus the checks the stock tests miss (docs/design.md, section 6)."""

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


def test_pettingzoo_naming_and_the_versioned_module():
    """PettingZoo's convention for parallel-native envs: raw_env is the unwrapped AEC env,
    env() adds order enforcing, parallel_env is the ParallelEnv; swarm_v0 has all three."""
    from pettingzoo import AECEnv, ParallelEnv
    from pettingzoo.utils.wrappers import OrderEnforcingWrapper

    from swarm_env import swarm_v0

    raw, wrapped, par = swarm_v0.raw_env(), swarm_v0.env(), swarm_v0.parallel_env()
    assert isinstance(raw, AECEnv) and not isinstance(raw, OrderEnforcingWrapper)
    assert isinstance(wrapped, OrderEnforcingWrapper) and isinstance(wrapped.env, AECEnv)
    assert isinstance(par, ParallelEnv) and par.metadata["name"] == "swarm_v0"
    assert swarm_env.raw_env is swarm_v0.raw_env and swarm_env.env is swarm_v0.env


def test_aec_rejects_a_bad_action_at_its_own_turn_and_keeps_going():
    env = swarm_env.env(max_cycles=5)
    env.reset(seed=0)
    assert env.agent_selection == "uav_1"
    with pytest.raises(ValueError, match="uav_1.*not finite"):
        env.step(np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="uav_1.*real numbers"):
        env.step(np.array(["a", "b", "c"]))
    assert env.agent_selection == "uav_1"  # nothing was stored
    for _ in range(36 * 5):
        env.step(np.zeros(3) if not (env.terminations[env.agent_selection]
                                     or env.truncations[env.agent_selection]) else None)
        if not env.agents:
            break
    assert env.unwrapped.engine.steps[0] == 5


def test_setting_max_cycles_applies_everywhere():
    """PettingZoo's parallel_api_test assigns env.max_cycles: the config, the truncation
    step, the random strikes' horizon and the state's time entry all follow it."""
    env = swarm_env.parallel_env(max_cycles=50, strikes={"rate": 0.5, "start_time": 1.0})
    env.max_cycles = 120
    assert env.config.max_cycles == 120 and env.max_cycles == 120
    env.reset(seed=3)
    steps = 0
    while env.agents:
        env.step({})
        steps += 1
        assert env.decode_state(env.state())["time"] <= 1.0 + 1e-9
    assert steps == 120
    assert env.unwrapped.engine.strikes[0].horizon == pytest.approx(12.0)
    with pytest.raises(ValueError, match="max_cycles"):
        env.max_cycles = 0
    assert env.max_cycles == 120


def test_state_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        swarm_env.parallel_env().state()


def test_decode_state_keys_are_the_documented_names():
    from swarm_env.sim.observation import DECODED_STATE

    env = swarm_env.parallel_env(max_cycles=10)
    env.reset(seed=0)
    decoded = env.decode_state(env.state())
    assert list(decoded) == [key for key, _, _ in DECODED_STATE]
    assert decoded["alive_fraction"] == 1.0 and 0.0 < decoded["time"] < 1.0 + 1e-9 or \
        decoded["time"] == 0.0


def test_documented_metrics_are_the_metrics():
    from swarm_env.sim.engine import EPISODE_METRICS, STEP_METRICS

    env = swarm_env.parallel_env(max_cycles=5, strikes=[(0.2, ["uav_3"])])
    env.reset(seed=0)
    while env.agents:
        _, _, _, _, infos = env.step({})
    info = next(iter(infos.values()))
    assert list(info["metrics"]) == [k for k, _, _ in STEP_METRICS]
    assert list(info["episode"]) == [k for k, _, _ in EPISODE_METRICS]
