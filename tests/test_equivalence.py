"""One swarm, four front ends: the B = 1 engine, slot k of a B = 8 engine, parallel_env()
and the SwarmVecEnv slots of swarm k follow the same trajectory for the same seed, strikes
and actions."""

import numpy as np
import pytest

import swarm_env
from swarm_env.config import make_config
from swarm_env.sim.engine import SwarmEngine
from swarm_env.sim.reward import REWARD_TERMS

SEED, K, STEPS = 40, 5, 90
SETTINGS = [
    {"strikes": [(1.0, ["uav_26"]), (2.5, ["uav_8", "uav_9"])], "initial": "scatter"},
    {"strikes": {"rate": 1.0, "uavs_per_strike": 2, "targeting": "interior"}},
    # random thrusts and torques tumble every UAV within seconds: without the envelope
    # they keep flying (tests/test_kernels.py compares envelope deaths across backends)
    {"strikes": {"rate": 0.5, "targeting": "cluster", "uavs_per_strike": 3},
     "action_mode": "thrust_torque", "comm_radius": 15.0, "ground_level": None,
     "envelope_radius": None},
]


def _actions(act_dim, swarms=8):
    """Seeded random actions (STEPS, swarms, 36, act_dim); swarm K's are the shared ones."""
    return np.random.default_rng(7).uniform(-1, 1, (STEPS, swarms, 36, act_dim))


def _engine_run(num_swarms, seed, actions, kwargs):
    engine = SwarmEngine(make_config(max_cycles=STEPS, **kwargs), num_swarms)
    engine.reset(seeds=seed)
    k = K if num_swarms > 1 else 0
    obs, log = engine.observations()[k], []
    for a in actions:
        result = engine.step(a if num_swarms > 1 else a[K:K + 1])
        log.append({"state": engine.state[k].copy(), "obs": obs, "alive": engine.alive[k].copy(),
                    "reward": result.rewards[k], "died": result.died[k],
                    "terms": {n: result.terms[n][k] for n in REWARD_TERMS},
                    "global": engine.global_state()[k]})
        obs = engine.observations()[k]
    return log, engine.episode_metrics(k)


def _parallel_env_run(seed, actions, kwargs):
    env = swarm_env.parallel_env(max_cycles=STEPS, **kwargs)
    obs, _ = env.reset(seed=seed)
    index = {a: i for i, a in enumerate(env.possible_agents)}
    log, prev = [], obs
    for a in actions:
        alive = list(env.agents)
        obs, rew, term, trunc, info = env.step({ag: a[K, index[ag]] for ag in alive})
        full = np.zeros((36, env.observation_space("uav_1").shape[0]), np.float32)
        for ag, o in prev.items():
            full[index[ag]] = o
        reward, died, truncated = np.zeros(36), np.zeros(36, bool), np.zeros(36, bool)
        terms = {n: np.zeros(36) for n in REWARD_TERMS}
        for ag in alive:
            reward[index[ag]] = rew[ag]
            died[index[ag]] = term[ag]
            truncated[index[ag]] = trunc[ag]
            for n in REWARD_TERMS:
                terms[n][index[ag]] = info[ag]["reward_terms"][n]
        log.append({"state": env.engine.state[0].copy(), "obs": full, "reward": reward,
                    "died": died, "terms": terms, "global": env.state(),
                    "live": [index[ag] for ag in alive], "truncated": truncated})
        prev = obs
    return log, env.episode_metrics()


def _same(a, b):
    np.testing.assert_allclose(a["state"], b["state"], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(a["died"], b["died"])
    np.testing.assert_allclose(a["reward"], b["reward"], rtol=1e-12, atol=1e-14)
    for n in REWARD_TERMS:
        np.testing.assert_allclose(a["terms"][n], b["terms"][n], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(a["global"], b["global"], rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("kwargs", SETTINGS, ids=["schedule", "random", "cluster-thrust"])
def test_engine_b1_slot_k_of_b8_and_parallel_env_agree(kwargs):
    act_dim = 4 if kwargs.get("action_mode") == "thrust_torque" else 3
    actions = _actions(act_dim)
    single, m1 = _engine_run(1, SEED + K, actions, kwargs)
    batched, m8 = _engine_run(8, SEED, actions, kwargs)
    par, mp = _parallel_env_run(SEED + K, actions, kwargs)
    assert sum(step["died"].sum() for step in single) >= 3, "the scenario must strike"
    for t, (a, b, c) in enumerate(zip(single, batched, par)):
        _same(a, b)
        _same(a, c)
        np.testing.assert_allclose(a["obs"], b["obs"], rtol=1e-6, atol=1e-6)
        live = c["live"]
        np.testing.assert_allclose(a["obs"][live], c["obs"][live], rtol=1e-6, atol=1e-6,
                                   err_msg=f"step {t}")
    for key in ("hole_seconds", "energy", "coverage_mean", "collision_events", "uavs_lost"):
        assert m1[key] == pytest.approx(m8[key], rel=1e-12)
        assert m1[key] == pytest.approx(mp[key], rel=1e-12)
    assert m1["strikes"] == m8["strikes"] == mp["strikes"]


def test_vec_env_slots_of_swarm_k_match_parallel_env():
    """SwarmVecEnv swarm K (seed + K) gives parallel_env's observations, rewards and dones
    to every live slot; a struck slot is done once and then masked with zeros."""
    pytest.importorskip("stable_baselines3")
    from swarm_env.envs.vec_env import SwarmVecEnv
    kwargs = SETTINGS[1]
    actions = _actions(3, swarms=6)
    venv = SwarmVecEnv(num_swarms=6, seed=SEED, max_cycles=STEPS, **kwargs)
    first = venv.reset()
    par, _ = _parallel_env_run(SEED + K, actions, kwargs)
    rows = slice(K * 36, (K + 1) * 36)
    masked = np.zeros(36, bool)
    np.testing.assert_allclose(first[rows], par[0]["obs"], rtol=1e-6, atol=1e-6)
    for t, a in enumerate(actions):
        obs, rew, done, infos = venv.step(a.reshape(-1, 3).astype(np.float32))
        ref = par[t]
        np.testing.assert_allclose(rew[rows], ref["reward"], rtol=1e-6, atol=1e-6)
        np.testing.assert_array_equal(done[rows], ref["died"] | ref["truncated"])
        for i in np.flatnonzero(done[rows]):
            info = infos[K * 36 + i]
            assert info["TimeLimit.truncated"] == bool(ref["truncated"][i])
            if t + 1 < STEPS:  # parallel_env's last observation of the struck agent
                np.testing.assert_allclose(info["terminal_observation"], par[t + 1]["obs"][i],
                                           rtol=1e-6, atol=1e-6)
        masked |= ref["died"]
        if t + 1 < STEPS:
            live = par[t + 1]["live"]
            np.testing.assert_allclose(obs[rows][live], par[t + 1]["obs"][live], rtol=1e-6,
                                       atol=1e-6)
            assert not obs[rows][masked].any() and not rew[rows][masked & ~ref["died"]].any()
    assert masked.sum() >= 3 and ref["truncated"].sum() == 36 - masked.sum()
