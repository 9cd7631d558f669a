"""Bad input gets a clear exception and leaves the env unchanged (docs/errors.md)."""

import copy

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import swarm_env


def snapshot(env):
    """Every array the engine's backend keeps between steps, plus agents, log and RNG."""
    e = env.unwrapped.engine
    k = e.backend
    arrays = [x.copy() for group in (k.arrays, k.metrics, k.caches, k.geometry) for x in group]
    return (*arrays, list(env.agents), copy.deepcopy(e.strike_log),
            copy.deepcopy(e._rngs[0].bit_generator.state))


def assert_unchanged(before, after):
    for a, b in zip(before, after):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        else:
            assert a == b


@pytest.fixture
def env():
    env = swarm_env.parallel_env(strikes=[(0.1, ["uav_26"])])
    env.reset(seed=0)
    env.step({a: np.zeros(3) for a in env.agents})  # uav_26 is dead from here on
    return env


@pytest.mark.parametrize("action, message", [
    (np.array([np.nan, 0, 0]), "not finite"),
    (np.array([0, np.inf, 0]), "not finite"),
    (np.zeros(2), "shape"),
    (np.zeros((3, 1)), "shape"),
    (0.0, "shape"),
])
def test_bad_actions_raise_and_change_nothing(env, action, message):
    before = snapshot(env)
    actions = {a: np.zeros(3) for a in env.agents}
    actions["uav_7"] = action
    with pytest.raises(ValueError, match=message):
        env.step(actions)
    assert_unchanged(before, snapshot(env))


@pytest.mark.parametrize("agent, message", [
    ("uav_26", "dead"), ("uav_37", "unknown agent"), ("drone_1", "unknown agent"),
    (3, "unknown agent"),
])
def test_actions_for_dead_or_unknown_agents_raise(env, agent, message):
    before = snapshot(env)
    actions = {a: np.zeros(3) for a in env.agents}
    actions[agent] = np.zeros(3)
    with pytest.raises(ValueError, match=message):
        env.step(actions)
    assert_unchanged(before, snapshot(env))


def test_non_dict_actions_and_stepping_a_finished_episode(env):
    with pytest.raises(TypeError, match="dict"):
        env.step(np.zeros((35, 3)))
    short = swarm_env.parallel_env(max_cycles=1)
    short.reset(seed=0)
    short.step({})
    with pytest.raises(RuntimeError, match="reset"):
        short.step({})


def test_engine_rejects_bad_batches():
    from swarm_env.config import make_config
    from swarm_env.sim.engine import SwarmEngine
    engine = SwarmEngine(make_config(), 2)
    with pytest.raises(RuntimeError, match="reset"):
        engine.step(np.zeros((2, 36, 3)))
    engine.reset(seeds=[1, 2])
    with pytest.raises(ValueError, match="shape"):
        engine.step(np.zeros((1, 36, 3)))
    bad = np.zeros((2, 36, 3))
    bad[1, 4, 2] = np.nan
    with pytest.raises(ValueError, match="uav_5 in swarm 1"):
        engine.step(bad)
    with pytest.raises(ValueError, match="seeds"):
        engine.reset(seeds=[1])


@pytest.mark.parametrize("kwargs, message", [
    ({"sim_dt": -0.01}, "sim_dt"),
    ({"sim_dt": 0.03}, "whole multiple"),
    ({"sim_dt": 0.1}, "sim_dt"),
    ({"rows": 0}, "rows"),
    ({"rows": 2.5}, "rows"),
    ({"spacing": float("nan")}, "spacing"),
    ({"initial": "random"}, "initial"),
    ({"initial": "paper", "rows": 5}, "6 x 6"),
    ({"action_mode": "velocity"}, "action_mode"),
    ({"comm_radius": 5.0}, "comm_radius"),
    ({"fill_radius": 6.0}, "fill_radius"),
    ({"accel_limit_z": 12.0}, "gravity"),
    ({"formation_velocity": (4.0,)}, "formation_velocity"),
    ({"strikes": [(1.0, ["uav_40"])]}, "uav_40"),
    ({"strikes": [(-1.0, ["uav_4"])]}, r"StrikeConfig.schedule\[0\].time"),
    ({"strikes": {"rate": -1}}, "rate"),
    ({"strikes": {"targeting": "leaders"}}, "targeting"),
    ({"strikes": {"targeting": "region"}}, "region"),
    ({"reward_weights": {"coverage": float("inf")}}, "coverage"),
    ({"quadrotor": {"mass": 0}}, "mass"),
    ({"attitude_gains": {"h": -1}}, "h"),
    ({"backend": "cuda"}, "backend"),
    ({"render_mode": "ansi"}, "render_mode"),
])
def test_bad_config_values_raise_value_error_naming_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        swarm_env.parallel_env(**kwargs)


@pytest.mark.parametrize("kwargs, message", [
    ({"spacng": 10.0}, "did you mean 'spacing'"),
    ({"n_agents": 9}, "unknown swarm_env argument"),
    ({"strikes": {"rates": 1.0}}, "did you mean 'rate'"),
    ({"reward_weights": {"hole": 1.0}}, "did you mean 'holes'"),
    ({"strikes": "uav_26"}, "strikes must be"),
])
def test_unknown_arguments_raise_type_error(kwargs, message):
    with pytest.raises(TypeError, match=message):
        swarm_env.parallel_env(**kwargs)


def test_bad_seed():
    with pytest.raises(ValueError, match="seed"):
        swarm_env.parallel_env().reset(seed="abc")


FINITE = st.floats(-1e9, 1e9, allow_nan=False, allow_infinity=False, width=32)


@given(mode=st.sampled_from(["acceleration", "thrust_torque"]),
       pool=st.integers(1, 4).flatmap(lambda k: arrays(np.float64, (k, 36, 4), elements=FINITE)),
       order=st.lists(st.integers(0, 3), min_size=1, max_size=20),
       seed=st.integers(0, 2**16))
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_long_episodes_with_arbitrary_finite_actions_stay_finite(mode, pool, order, seed):
    """300 steps (30 s) of arbitrary finite actions, random strikes: every state finite."""
    env = swarm_env.parallel_env(action_mode=mode, max_cycles=300, initial="scatter",
                                 strikes={"rate": 0.2})
    env.reset(seed=seed)
    dim = env.action_space("uav_1").shape[0]
    step = 0
    while env.agents:
        a = pool[order[step % len(order)] % len(pool)]
        obs, rew, *_ = env.step({ag: a[env.possible_agents.index(ag), :dim]
                                 for ag in env.agents})
        step += 1
        assert np.isfinite(env.engine.state).all()
        assert all(np.isfinite(o).all() for o in obs.values())
        assert all(np.isfinite(r) for r in rew.values())
    assert np.isfinite(env.state()).all()
