"""The env faces as an outside tester drives them: PettingZoo's own test block on several
configs, PettingZoo conversions and wrappers, RLlib's env checker with early strikes and
the SB3 VecEnv contract (the slow ones run with ``-m slow``)."""

import copy
import pickle

import numpy as np
import pytest
from conftest import expect_error

import swarm_env

CONFIGS = {
    "default": {},
    "strikes": {"strikes": {"rate": 1.0, "start_time": 0.5, "uavs_per_strike": 2}},
    "scatter": {"initial": "scatter"},
    "thrust_torque": {"action_mode": "thrust_torque"},
    "numpy_backend": {"backend": "numpy"},
    "paper": {"initial": "paper", "disturbance_phase": "zero"},
    "small_grid_comm": {"rows": 2, "cols": 3, "comm_radius": 12.0},
    "cluster_strikes": {"strikes": {"rate": 0.5, "targeting": "cluster",
                                    "uavs_per_strike": 3}},
}


# ------------------------------------------------------------------- PettingZoo
@pytest.mark.slow
@pytest.mark.parametrize("name", CONFIGS)
def test_pettingzoo_test_block(name):
    from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, seed_test

    kw = CONFIGS[name]
    parallel_api_test(swarm_env.parallel_env(max_cycles=100, **kw), num_cycles=100)
    api_test(swarm_env.env(max_cycles=60, **kw), num_cycles=60)
    parallel_seed_test(lambda **k: swarm_env.parallel_env(max_cycles=50, **kw, **k))
    seed_test(lambda **k: swarm_env.env(max_cycles=50, **kw, **k))


@pytest.mark.slow
def test_pettingzoo_max_cycles_and_render_tests():
    from pettingzoo.test import max_cycles_test, render_test

    max_cycles_test(swarm_env)
    render_test(lambda render_mode=None: swarm_env.env(render_mode=render_mode))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["strikes", "scatter"])
def test_a_full_episode_is_deterministic(name):
    def run():
        env = swarm_env.parallel_env(max_cycles=300, **CONFIGS[name])
        env.reset(seed=12)
        rng, total = np.random.default_rng(3), []
        while env.agents:
            _, rew, *_ = env.step({a: rng.uniform(-1, 1, 3) for a in env.agents})
            total.append(sum(rew.values()))
        return total, env.episode_metrics()

    assert run() == run()


def test_conversions_and_wrappers_pass_the_api_tests():
    from pettingzoo.test import api_test, parallel_api_test
    from pettingzoo.utils import aec_to_parallel, parallel_to_aec
    from pettingzoo.utils.wrappers import BaseParallelWrapper, ClipOutOfBoundsWrapper

    parallel_api_test(aec_to_parallel(swarm_env.env(max_cycles=40, **CONFIGS["strikes"])),
                      num_cycles=40)
    api_test(parallel_to_aec(swarm_env.parallel_env(max_cycles=40, **CONFIGS["strikes"])),
             num_cycles=40)
    api_test(ClipOutOfBoundsWrapper(swarm_env.raw_env(max_cycles=30)), num_cycles=30)
    parallel_api_test(BaseParallelWrapper(swarm_env.parallel_env(max_cycles=30)),
                      num_cycles=30)


def test_a_pickled_env_steps_as_the_original_and_a_deep_copy_resets():
    env = swarm_env.parallel_env(max_cycles=20, **CONFIGS["strikes"])
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env))
    clone.reset(seed=0)
    a, b = env.step({})[0], clone.step({})[0]
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    obs, _ = copy.deepcopy(swarm_env.parallel_env()).reset(seed=1)
    assert len(obs) == 36


# ------------------------------------------------------------------------ RLlib
RLLIB_CASES = {
    "default": {},
    "strike_at_step_1": {"strikes": [(0.1, ["uav_3"])]},
    "rate_from_t0": {"strikes": {"rate": 5.0, "start_time": 0.0}},
    "everyone_struck": {"rows": 1, "cols": 2, "strikes": [(0.1, ["uav_1", "uav_2"])]},
    "thrust_torque": {"action_mode": "thrust_torque", "strikes": [(0.1, ["uav_7"])]},
    "time_limit_strike": {"max_cycles": 3, "strikes": [(0.3, ["uav_2"])]},
}


@pytest.mark.slow
@pytest.mark.parametrize("name", RLLIB_CASES)
def test_rllib_env_checker_with_early_strikes(name):
    pytest.importorskip("ray.rllib")
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    from swarm_env.rllib import SwarmRLlibEnv

    check_multiagent_environments(SwarmRLlibEnv(RLLIB_CASES[name]))


# ------------------------------------------------------------------------ VecEnv
def test_vec_env_keeps_the_sb3_contract_through_strikes():
    from swarm_env.envs.vec_env import SwarmVecEnv

    venv = SwarmVecEnv(num_swarms=3, seed=0, max_cycles=30, **CONFIGS["strikes"])
    obs = venv.reset()
    assert obs.shape == (108, 55) and obs.dtype == np.float32
    dones = 0
    for _ in range(40):
        obs, rew, done, infos = venv.step(np.zeros((108, 3), np.float32))
        assert obs.shape == (108, 55) and rew.shape == done.shape == (108,)
        assert len(infos) == 108 and np.isfinite(obs).all() and np.isfinite(rew).all()
        dones += int(done.sum())
    assert dones >= 108  # every slot finished an episode (30 steps) and was reset
    assert len(venv.get_attr("swarm")) == 108


def test_vec_env_under_sb3_wrappers():
    from stable_baselines3.common.vec_env import VecNormalize

    from swarm_env.envs.vec_env import SwarmVecEnv, SwarmVecMonitor

    obs = VecNormalize(SwarmVecEnv(num_swarms=2, seed=0, max_cycles=10)).reset()
    assert obs.shape == (72, 55) and np.isfinite(obs).all()
    assert SwarmVecMonitor(SwarmVecEnv(num_swarms=2, seed=0, max_cycles=10)).reset().shape \
        == (72, 55)


@pytest.mark.parametrize("bad", [True, 0, 2.5])
def test_vec_env_refuses_a_bad_swarm_count(bad):
    from swarm_env.envs.vec_env import SwarmVecEnv

    expect_error(lambda: SwarmVecEnv(num_swarms=bad), "num_swarms")


@pytest.mark.parametrize("bad", [-1, 1.5, "3", True])
def test_vec_env_refuses_a_bad_seed(bad):
    from swarm_env.envs.vec_env import SwarmVecEnv

    expect_error(lambda: SwarmVecEnv(num_swarms=2, seed=bad), "seed")


@pytest.mark.parametrize("actions", [np.full((72, 3), "x"), np.zeros((72, 2)),
                                     np.zeros((72, 3)) + 1j], ids=["text", "shape", "complex"])
def test_vec_env_refuses_odd_actions(actions):
    from swarm_env.envs.vec_env import SwarmVecEnv

    venv = SwarmVecEnv(num_swarms=2, seed=0)
    venv.reset()
    expect_error(lambda: venv.step(actions), "actions")
