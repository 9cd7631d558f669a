"""SwarmVecEnv: the Stable-Baselines3 VecEnv contract over the batched engine."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize  # noqa: E402

from swarm_env.envs.vec_env import SwarmVecEnv, SwarmVecMonitor  # noqa: E402

N = 36


def zeros(venv):
    return np.zeros((venv.num_envs, 3), np.float32)


def test_spaces_shapes_and_slots():
    venv = SwarmVecEnv(num_swarms=3, seed=0)
    obs = venv.reset()
    assert venv.num_envs == 3 * N and obs.shape == (3 * N, 55) and obs.dtype == np.float32
    assert venv.observation_space.shape == (55,) and venv.action_space.shape == (3,)
    assert all(venv.observation_space.contains(o) for o in obs)
    obs, rew, done, infos = venv.step(zeros(venv))
    assert obs.shape == (3 * N, 55) and rew.shape == (3 * N,) and done.shape == (3 * N,)
    assert rew.dtype == np.float32 and done.dtype == bool and len(infos) == 3 * N
    assert venv.get_attr("agent", [0, N - 1, N]) == ["uav_1", f"uav_{N}", "uav_1"]
    assert venv.get_attr("swarm", [N - 1, N]) == [0, 1]
    assert list(venv.swarm_of_slot[[0, N, 2 * N]]) == [0, 1, 2]
    assert SwarmVecEnv(num_swarms=1, action_mode="thrust_torque").action_space.shape == (4,)


def test_struck_slot_is_done_once_then_masked_until_its_swarm_resets():
    venv = SwarmVecEnv(num_swarms=2, seed=1, max_cycles=8, strikes=[(0.3, ["uav_5"])])
    venv.reset()
    slots = [4, N + 4]
    for step in range(1, 9):
        actions = zeros(venv)
        if step > 3:
            actions[slots] = np.nan  # masked slots' actions are ignored, even non-finite
        obs, rew, done, infos = venv.step(actions)
        if step < 3:
            assert not done.any()
        elif step == 3:
            assert done.sum() == 2 and done[slots].all()
            for k in slots:
                assert infos[k]["TimeLimit.truncated"] is False
                assert infos[k]["terminal_observation"].any()  # its real last observation
                assert rew[k] != 0.0  # rewarded for the step it was struck on
            assert not obs[slots].any()  # masked from now on
        elif step < 8:
            assert not done.any() and not obs[slots].any() and not rew[slots].any()
            assert venv.get_attr("masked", slots) == [True, True]
        else:  # time limit: every live slot is done, the struck ones are not done again
            assert done.sum() == 2 * (N - 1) and not done[slots].any()
            assert obs[slots].any()  # first observation of the new episode
            assert venv.get_attr("masked", slots) == [False, False]
            assert venv.get_attr("alive", slots) == [True, True]


def test_time_limit_sets_truncated_terminal_observation_and_resets():
    venv = SwarmVecEnv(num_swarms=2, seed=3, max_cycles=5)
    venv.reset()
    for _ in range(4):
        _, _, done, _ = venv.step(zeros(venv))
        assert not done.any()
    before = venv.engine.observations().reshape(venv.num_envs, -1)
    obs, _, done, infos = venv.step(zeros(venv))
    assert done.all()
    assert all(info["TimeLimit.truncated"] is True for info in infos)
    final = np.stack([info["terminal_observation"] for info in infos])
    assert not np.allclose(final, before)  # the observation after the last step ...
    assert not np.allclose(final, obs)  # ... is not the new episode's first observation
    np.testing.assert_array_equal(obs, venv.engine.observations().reshape(venv.num_envs, -1))
    assert (venv.engine.steps == 0).all()
    episodes = [info["episode"] for info in infos if "episode" in info]
    assert [e["swarm"] for e in episodes] == [0, 1] and all(e["l"] == 5 for e in episodes)
    assert "episode" in infos[0] and "episode" in infos[N]


def test_swarms_reset_independently_when_all_their_uavs_die():
    venv = SwarmVecEnv(num_swarms=4, seed=5, max_cycles=200,
                       strikes={"rate": 1.0, "uavs_per_strike": 36})
    venv.reset()
    ends = {b: [] for b in range(4)}
    for t in range(1, 60):
        _, rew, done, infos = venv.step(zeros(venv))
        for info in infos:
            if "episode" in info:
                ends[info["episode"]["swarm"]].append(t)
                assert info["episode"]["metrics"]["uavs_lost"] == N
        for b in range(4):
            block = done[b * N:(b + 1) * N]
            assert block.all() or not block.any()  # the whole swarm is struck at once
            if block.any():
                assert not any(infos[b * N + i]["TimeLimit.truncated"] for i in range(N))
    assert all(ends[b] for b in range(4))
    assert len({tuple(v) for v in ends.values()}) > 1  # different end times, own resets


def _rollout(venv, steps, seed=0):
    rng = np.random.default_rng(seed)
    out = [venv.reset()]
    for _ in range(steps):
        obs, rew, done, infos = venv.step(rng.uniform(-1, 1, (venv.num_envs, 3)))
        out.append((obs, rew, done, [sorted(i) for i in infos]))
    return out


def _equal(a, b):
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    return a == b


def test_seeding_is_deterministic_across_auto_resets():
    kwargs = dict(num_swarms=2, max_cycles=15, initial="scatter",
                  strikes={"rate": 2.0, "uavs_per_strike": 2})
    first = _rollout(SwarmVecEnv(seed=9, **kwargs), 40)
    second = _rollout(SwarmVecEnv(seed=9, **kwargs), 40)
    other = _rollout(SwarmVecEnv(seed=10, **kwargs), 40)
    assert _equal(first, second) and not _equal(first, other)
    venv = SwarmVecEnv(**kwargs)
    assert venv.seed(9)[:N + 1] == [9] * N + [10]
    assert _equal(_rollout(venv, 40), first)
    # swarm b of a seeded vec env is the engine swarm seeded seed + b
    np.testing.assert_array_equal(SwarmVecEnv(seed=9, **kwargs).reset()[N:],
                                  SwarmVecEnv(seed=10, **kwargs).reset()[:N])


def test_attribute_and_method_access_as_sb3_expects():
    venv = SwarmVecEnv(num_swarms=2, seed=0, max_cycles=50)
    venv.reset()
    venv.step(zeros(venv))
    assert venv.get_attr("render_mode") == [None] * venv.num_envs
    assert venv.has_attr("config") and not venv.has_attr("no_such_attribute")
    metrics = venv.env_method("episode_metrics", indices=[0, N])
    assert [m["length"] for m in metrics] == [1, 1]
    assert venv.env_method("state", indices=1)[0].shape == (620,)
    assert venv.env_is_wrapped(Monitor) == [False] * venv.num_envs
    venv.set_attr("note", "shared")
    assert venv.get_attr("note", [3]) == ["shared"]
    with pytest.raises(ValueError, match="shared by all"):
        venv.set_attr("note", "one", indices=[0])
    with pytest.raises(ValueError, match="slot indices"):
        venv.get_attr("agent", [venv.num_envs])


def test_bad_input_raises_clear_errors_and_changes_nothing():
    with pytest.raises(TypeError, match="did you mean 'spacing'"):
        SwarmVecEnv(spacng=10.0)
    with pytest.raises(ValueError, match="num_swarms"):
        SwarmVecEnv(num_swarms=0)
    with pytest.raises(ValueError, match="render_mode"):
        SwarmVecEnv(render_mode="human")
    venv = SwarmVecEnv(num_swarms=2, seed=0)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(zeros(venv))
    venv.reset()
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((5, 3)))
    state = venv.engine.state.copy()
    bad = zeros(venv)
    bad[N + 6, 1] = np.inf
    with pytest.raises(ValueError, match="uav_7 in swarm 1"):
        venv.step(bad)
    np.testing.assert_array_equal(state, venv.engine.state)
    venv.step(zeros(venv))  # still usable


def test_rgb_images_are_one_frame_per_swarm():
    venv = SwarmVecEnv(num_swarms=2, seed=0, render_mode="rgb_array", render_size=128)
    venv.reset()
    images = venv.get_images()
    assert len(images) == 2 and images[0].shape == (128, 128, 3)
    assert venv.render().shape[2] == 3


def test_ppo_smoke_run_counts_one_episode_per_swarm_under_vecnormalize(tmp_path):
    """A few hundred PPO steps; SB3's episode buffer gets one entry per swarm episode."""
    venv = SwarmVecEnv(num_swarms=2, seed=0, max_cycles=6, strikes={"rate": 1.0})
    monitor = SwarmVecMonitor(venv, filename=str(tmp_path / "ppo"))
    env = VecNormalize(monitor, gamma=0.99)
    model = PPO("MlpPolicy", env, n_steps=12, batch_size=144, n_epochs=1, seed=0,
                policy_kwargs={"net_arch": [16]}, device="cpu")
    model.learn(total_timesteps=2 * 2 * N * 12)
    assert model.num_timesteps == 4 * N * 12  # two rollouts of 12 steps x 72 slots
    episodes = list(model.ep_info_buffer)
    assert len(episodes) == 2 * (24 // 6)  # 2 swarms x 4 episodes, not x 36 UAVs
    assert all(e["l"] == 6 and np.isfinite(e["r"]) and "metrics" in e for e in episodes)
    assert monitor.episode_count == len(episodes)
    assert np.isfinite(env.obs_rms.mean).all() and np.isfinite(env.ret_rms.var)


def test_swarm_monitor_writes_one_row_per_swarm_episode(tmp_path):
    venv = SwarmVecMonitor(SwarmVecEnv(num_swarms=3, seed=0, max_cycles=4),
                           filename=str(tmp_path / "run"), info_keywords=("hole_seconds",))
    venv.reset()
    for _ in range(8):
        venv.step(zeros(venv))
    venv.close()
    lines = (tmp_path / "run.monitor.csv").read_text().splitlines()
    assert lines[0].startswith("#") and lines[1] == "r,l,t,hole_seconds"
    rows = [line.split(",") for line in lines[2:]]
    assert len(rows) == 6 and venv.episode_count == 6
    assert all(row[1] == "4" for row in rows)


def test_stock_vec_monitor_runs_but_counts_every_slot():
    """Documented limitation: VecMonitor sees slots, not swarms (one entry per UAV life)."""
    venv = VecMonitor(SwarmVecEnv(num_swarms=2, seed=0, max_cycles=4))
    venv.reset()
    entries = []
    for _ in range(4):
        _, _, done, infos = venv.step(zeros(venv))
        entries += [i["episode"] for i in infos if "episode" in i]
    assert len(entries) == 2 * N  # N-fold: use SwarmVecMonitor or no monitor
