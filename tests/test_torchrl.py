"""The native TorchRL env, the BenchMARL tasks and the TorchRL policy adapter (marl extra)."""

import glob
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("torchrl")
pytest.importorskip("benchmarl")

import torch  # noqa: E402
from tensordict import TensorDict  # noqa: E402
from test_equivalence import SETTINGS, _actions, _parallel_env_run  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

import swarm_env  # noqa: E402
from swarm_env.benchmarl import SwarmTask, TaskConfig  # noqa: E402
from swarm_env.evaluation.runner import run_episode  # noqa: E402
from swarm_env.scenarios import SCENARIOS, scenario_kwargs  # noqa: E402
from swarm_env.torchrl import SwarmTorchRLEnv, TorchRLPolicy, load_benchmarl_policy  # noqa: E402
from swarm_env.training.benchmarl.tasks import COMM_TASKS  # noqa: E402
from swarm_env.training.distribution import REPAIR_TASKS  # noqa: E402
from swarm_env.training.sb3.config import TrainConfig  # noqa: E402

STRIKE = {"strikes": [(0.1, ["uav_15"])]}  # fires on the first control step
U15 = 14


def _zeros(env):
    return TensorDict({("uav", "action"): torch.zeros(env.full_action_spec["uav", "action"]
                                                      .shape)}, batch_size=env.batch_size)


def test_check_env_specs_and_shapes():
    env = SwarmTorchRLEnv(num_swarms=2, seed=0, max_cycles=6, **STRIKE)
    check_env_specs(env)
    td = env.reset()
    assert td["uav", "observation"].shape == (2, 36, 55)
    assert td["state"].shape == (2, 620) and td["uav", "mask"].all()
    assert env.group_map == {"uav": [f"uav_{k}" for k in range(1, 37)]}


def test_check_env_specs_with_local_observations():
    from swarm_env.sim.local_observation import LOCAL_OBS_DIM
    env = SwarmTorchRLEnv(num_swarms=2, seed=0, max_cycles=6, observation="local",
                          comm={"latency": 1, "packet_loss": 0.2}, **STRIKE)
    check_env_specs(env)
    assert env.reset()["uav", "observation"].shape == (2, 36, LOCAL_OBS_DIM)


def test_strike_at_step_one_and_the_time_limit():
    env = SwarmTorchRLEnv(num_swarms=2, seed=1, max_cycles=4, **STRIKE)
    env.reset()
    td = env.step(_zeros(env))["next"]
    others = np.arange(36) != U15
    for b in range(2):
        assert td["uav", "terminated"][b, U15].item() and td["uav", "done"][b, U15].item()
        assert not td["uav", "truncated"][b, U15].item() and not td["uav", "mask"][b, U15]
        assert not td["uav", "observation"][b, U15].any()
        assert td["uav", "mask"][b, others].all() and not td["uav", "done"][b, others].any()
    assert not td["done"].any()
    for _ in range(2):  # masked: done, zero observation and reward, every step until reset
        td = env.step(_zeros(env).update({("uav", "action"): torch.ones(2, 36, 3)}))["next"]
        assert td["uav", "done"][:, U15].all() and not td["uav", "reward"][:, U15].any()
        assert not td["uav", "observation"][:, U15].any() and not td["done"].any()
    td = env.step(_zeros(env))["next"]  # step 4 = max_cycles
    assert td["truncated"].all() and td["done"].all() and not td["terminated"].any()
    assert td["uav", "truncated"][:, others].all()
    assert not td["uav", "terminated"][:, others].any()
    assert td["uav", "terminated"][:, U15].all() and not td["uav", "truncated"][:, U15].any()
    assert td["uav", "done"].all()
    assert env.episode_metrics(0)["struck"] == 1


def test_partial_reset_leaves_the_other_swarms_untouched():
    env = SwarmTorchRLEnv(num_swarms=3, seed=2, max_cycles=50, **STRIKE)
    td = env.reset()
    for _ in range(3):
        td = env.step_and_maybe_reset(td.update(_zeros(env)))[1]
    before = env.engine.state.copy()
    steps = env.engine.steps.copy()
    reset = torch.tensor([[False], [True], [False]])
    td = env.reset(td.update({"_reset": reset}))
    after = env.engine.state
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    assert not np.array_equal(after[1], before[1])
    assert env.engine.steps.tolist() == [steps[0], 0, steps[2]]
    assert env.engine.alive[1].all() and not env.engine.alive[[0, 2], U15].any()
    assert td["uav", "mask"][1].all() and not td["uav", "mask"][[0, 2], U15].any()
    assert env.last_episode_metrics == [None] * 3  # an interrupted episode did not finish
    # the time limit resets every swarm without a Python request: the collectors' path
    td = env.step_and_maybe_reset(td.update(_zeros(env)))[1]
    assert env.engine.steps.tolist() == [steps[0] + 1, 1, steps[2] + 1]


def test_last_episode_metrics_are_the_finished_episodes_at_once():
    """Filled on the step an episode ends (no reset needed), never for an episode that was
    reset before its end (check_env_specs' probe, say)."""
    env = SwarmTorchRLEnv(num_swarms=2, seed=3, max_cycles=5, **STRIKE)
    check_env_specs(env)
    assert env.last_episode_metrics == [None, None]
    td = env.reset()
    for _ in range(5):
        td = env.step(td.update(_zeros(env)))["next"]
    assert td["done"].all()
    assert [m["length"] for m in env.last_episode_metrics] == [5, 5]
    assert all(m["strikes"][0]["uavs"] == ["uav_15"] for m in env.last_episode_metrics)


def test_same_trajectory_as_parallel_env():
    """Swarm K of a seeded B = 8 env follows parallel_env seeded SEED + K (as the engine
    and SwarmVecEnv do in test_equivalence.py): observations, rewards, positions, state."""
    seed, k, kwargs = 40, 5, SETTINGS[0]
    actions = _actions(3)
    par, _ = _parallel_env_run(seed + k, actions, kwargs)
    env = SwarmTorchRLEnv(num_swarms=8, seed=seed, max_cycles=len(actions), **kwargs)
    td = env.reset()
    dead = np.zeros(36, bool)
    for t, a in enumerate(actions):
        ref = par[t]
        live = ref["live"]
        np.testing.assert_allclose(td["uav", "observation"][k].numpy()[live],
                                   ref["obs"][live], rtol=1e-6, atol=1e-6)
        out = env.step(td.update({("uav", "action"): torch.from_numpy(a).float()}))["next"]
        # the engine runs the float32 actions; parallel_env got float64 ones
        np.testing.assert_allclose(env.engine.state[k], ref["state"], rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(out["uav", "reward"][k, :, 0].numpy(), ref["reward"],
                                   rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(out["state"][k].numpy(), ref["global"], rtol=1e-4,
                                   atol=1e-4)
        died = out["uav", "terminated"][k, :, 0].numpy() & ~dead
        np.testing.assert_array_equal(died, ref["died"])
        np.testing.assert_array_equal(out["uav", "truncated"][k, :, 0].numpy(),
                                      ref["truncated"])
        dead |= died
        td = out
    assert dead.sum() == sum(step["died"].sum() for step in par) >= 3


def test_torch_backend_runs_on_device_tensors_and_matches_numba():
    """backend="torch": the env hands the engine its action tensor and returns the
    backend's own tensors (on its device), and float64 torch follows numba through a strike."""
    kwargs = {"max_cycles": 5, **STRIKE}
    runs = {}
    for backend in ("numba", "torch"):
        extra = {"dtype": "float64", "device": "cpu"} if backend == "torch" else {}
        env = SwarmTorchRLEnv(num_swarms=3, seed=7, backend=backend, **extra, **kwargs)
        assert env._native == (backend == "torch")
        td, trace = env.reset(), []
        for step in range(4):
            action = torch.full((3, 36, 3), 0.3 * (-1) ** step)
            td = env.step(td.update({("uav", "action"): action}))["next"]
            trace.append(td.clone())
        runs[backend] = trace
    assert env.device == env.engine.backend.device
    for a, b in zip(runs["numba"], runs["torch"]):
        for key in [("uav", "observation"), ("uav", "reward"), "state"]:
            torch.testing.assert_close(a[key], b[key], rtol=1e-5, atol=1e-5)
        for key in [("uav", "terminated"), ("uav", "mask"), "done"]:
            assert torch.equal(a[key], b[key])
    assert runs["torch"][0]["uav", "terminated"][:, U15].all()


def test_scenario_episodes_match_run_scenario_seeds():
    """With scenario and seeds, swarm b's episode is parallel_env(scenario_kwargs(name,
    seeds[b])) reset with seeds[b]: its own strike victims."""
    seeds, steps = [10_000, 10_002], 55  # 'single' strikes at 5 s = step 50
    env = SwarmTorchRLEnv(num_swarms=2, scenario="single", seeds=seeds)
    assert env.max_steps == SCENARIOS["single"].env_kwargs(0)["max_cycles"]
    td = env.reset()
    pars = [swarm_env.parallel_env(**scenario_kwargs("single", s)) for s in seeds]
    for p, s in zip(pars, seeds):
        p.reset(seed=s)
    for _ in range(steps):
        td = env.step(td.update(_zeros(env)))["next"]
        for p in pars:
            p.step({a: np.zeros(3) for a in p.agents})
    for b, p in enumerate(pars):
        np.testing.assert_allclose(env.engine.state[b], p.engine.state[0], atol=1e-9)
        alive = td["uav", "mask"][b].numpy()
        assert alive.tolist() == p.engine.alive[0].tolist() and alive.sum() == 35
        assert env.engine.strike_records(b) == p.engine.strike_records(0)
    assert env.engine.strike_records(0)[0]["uavs"] != env.engine.strike_records(1)[0]["uavs"]
    twins = SwarmTorchRLEnv(num_swarms=2, scenario="single", seeds=[10_002])  # one seed
    td = twins.reset()
    for _ in range(steps):
        td = twins.step(td.update(_zeros(twins)))["next"]
    np.testing.assert_array_equal(twins.engine.state[0], twins.engine.state[1])
    assert twins.engine.strike_records(0) == twins.engine.strike_records(1) == \
        env.engine.strike_records(1)
    assert twins.episode_seeds == [10_002, 10_002]


def test_action_layer_matches_layer_parallel_env_and_the_adapter_applies_it():
    from tensordict.nn import TensorDictModule

    from swarm_env.envs.layers import layer_parallel_env, layer_settings
    kwargs = {"max_cycles": 30, "strikes": [(0.5, ["uav_15"])]}
    layer = {"action_layer": "residual-detach", "layer_settings": {"residual_scale": 0.25}}
    env = SwarmTorchRLEnv(num_swarms=2, **layer, **kwargs)
    assert env.full_action_spec["uav", "action"].shape == (2, 36, 4)
    env.set_seed(7)
    td = env.reset()
    par = layer_parallel_env(layer_settings("residual-detach", {"residual_scale": 0.25}),
                             **kwargs)
    par.reset(seed=8)  # swarm 1 of seed 7
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-1, 1, (2, 36, 4)).astype(np.float32)
        td = env.step(td.update({("uav", "action"): torch.from_numpy(a)}))["next"]
        par.step({ag: a[1, int(ag[4:]) - 1] for ag in par.agents})
    np.testing.assert_allclose(env.engine.state[1], par.unwrapped.engine.state[0], atol=1e-9)
    torch.manual_seed(0)
    actor = TensorDictModule(torch.nn.Linear(55, 4), in_keys=[("uav", "observation")],
                             out_keys=[("uav", "action")])
    policy = TorchRLPolicy(actor, **layer)
    plain = swarm_env.parallel_env(**kwargs)
    obs, _ = plain.reset(seed=3)
    with torch.no_grad():
        learned = actor(TensorDict({("uav", "observation"): torch.from_numpy(
            np.stack([obs[a] for a in plain.agents]))[None]}, [1]))["uav", "action"][0]
    expected = par.layer(plain.unwrapped.geometry, np.clip(learned.numpy(), -1, 1))
    got = policy.act(obs, plain)
    np.testing.assert_allclose(np.stack([got[a] for a in plain.agents]), expected, atol=1e-6)
    assert run_episode(policy, kwargs, seed=3).metrics["length"] == 30
    with pytest.raises(ValueError, match="action_layer"):
        SwarmTorchRLEnv(action_layer="wobbly")


def test_shift_layer_observations_and_actions_match_the_layer_itself():
    """action_layer="shift": the observation is the env's plus the layer's features, the
    4-component action goes through ShiftLayer, the reward is the engine's less the
    layer's residual cost, and the adapter plays the same layer."""
    from tensordict.nn import TensorDictModule

    from swarm_env.envs.layers import SHIFT_FEATURES, ShiftLayer, ShiftSettings
    from swarm_env.sim.engine import SwarmEngine
    kwargs = {"max_cycles": 20, "strikes": [(0.5, ["uav_15"])]}
    env = SwarmTorchRLEnv(num_swarms=2, seed=5, action_layer="shift",
                          layer_settings={"residual_cost": 0.5}, **kwargs)
    check_env_specs(env)
    env.set_seed(5)
    td = env.reset()
    layer = ShiftLayer(env.config, ShiftSettings(residual_cost=0.5))
    charged = 0
    reference = SwarmEngine(env.config, 2)  # the same swarms, stepped through the layer here
    reference.reset(seeds=[5, 6])
    for step in range(8):
        geo = reference.geometry
        expected_obs = layer.observe(geo, reference.observations())
        expected_obs[~geo.alive] = 0.0  # dead UAVs: zero observation
        np.testing.assert_allclose(td["uav", "observation"].numpy(), expected_obs, atol=1e-6)
        a = np.random.default_rng(step).uniform(-1, 1, (2, 36, 4)).astype(np.float32)
        cost = layer.penalty(geo, a)
        charged += int((cost > 0).sum())
        rewards = reference.step(layer(geo, a)).rewards - cost
        td = env.step(td.update({("uav", "action"): torch.from_numpy(a)}))["next"]
        np.testing.assert_allclose(env.engine.state, reference.state, atol=1e-9)
        np.testing.assert_allclose(td["uav", "reward"][..., 0].numpy(), rewards, atol=1e-5)
    assert charged >= 2  # the surplus UAV of each swarm paid for its residual
    assert td["uav", "observation"].shape[-1] == 55 + len(SHIFT_FEATURES)
    actor = TensorDictModule(torch.nn.Linear(55 + len(SHIFT_FEATURES), 4),
                             in_keys=[("uav", "observation")], out_keys=[("uav", "action")])
    result = run_episode(TorchRLPolicy(actor, action_layer="shift"), kwargs, seed=2)
    assert result.metrics["length"] == 20


@pytest.mark.parametrize("kwargs, names", [
    ({"scenario": "nope"}, "nope"), ({"spacingg": 3.0}, "spacingg"),
    ({"num_swarms": 0}, "num_swarms"), ({"seeds": []}, "seeds"),
    ({"seeds": [1, -2]}, "seeds[1]"), ({"spacing": -1.0}, "spacing")])
def test_bad_input_names_the_field(kwargs, names):
    with pytest.raises(ValueError, match=names.replace("[", r"\[")):
        SwarmTorchRLEnv(**kwargs)


def test_task_configs():
    train = SwarmTask.TRAIN.get_from_yaml().config
    default = TrainConfig()
    # the task is the SB3 default's final phase; it leaves the grid to the env's default,
    # which is TrainConfig's
    assert {**default.grid(), **train["env"]} == default.env_kwargs(default.curriculum[-1])
    assert swarm_env.make_config(**train["env"]) == \
        swarm_env.make_config(**default.env_kwargs(default.curriculum[-1]))
    assert {t.name.lower() for t in SwarmTask} == {"train", *SCENARIOS, *COMM_TASKS,
                                                   *REPAIR_TASKS}
    for task in SwarmTask:
        config = task.get_from_yaml().config
        name = task.name.lower()
        expected = REPAIR_TASKS[name].scenario if name in REPAIR_TASKS else \
            COMM_TASKS.get(name, None if task is SwarmTask.TRAIN else name)
        assert config["scenario"] == expected
    with pytest.raises(ValueError, match="colour"):
        SwarmTask.TRAIN.get_task({"colour": "red"})
    with pytest.raises(ValueError, match="nope"):
        SwarmTask.TRAIN.get_task({"scenario": "nope"})
    assert TaskConfig().check() == {"scenario": None, "seeds": None, "env": {}}


def _experiment(tmp_path, iters=2):
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models import MlpConfig

    task = SwarmTask.TRAIN.get_from_yaml()
    task.config["env"].update(max_cycles=8, **STRIKE)
    cfg = ExperimentConfig.get_from_yaml()
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = "cpu"
    cfg.max_n_iters, cfg.max_n_frames = iters, None
    cfg.on_policy_collected_frames_per_batch = 20  # swarm-steps: 2 swarms x 10 steps
    cfg.on_policy_n_envs_per_worker = 2
    cfg.on_policy_n_minibatch_iters = 1
    cfg.on_policy_minibatch_size = 20
    cfg.evaluation, cfg.evaluation_interval, cfg.evaluation_episodes = True, 20, 2
    cfg.loggers, cfg.create_json, cfg.render = [], False, False
    cfg.save_folder, cfg.checkpoint_interval, cfg.checkpoint_at_end = str(tmp_path), 0, True
    model = MlpConfig(num_cells=[16], layer_class=torch.nn.Linear,
                      activation_class=torch.nn.Tanh)
    return Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(),
                      model_config=model, critic_model_config=model, seed=0, config=cfg)


def test_benchmarl_mappo_uses_the_agent_dones_and_zero_rewards_of_struck_uavs(tmp_path):
    """Verified on a collected batch: MAPPO's loss reads (uav, done)/(uav, terminated), and
    its GAE gives a struck UAV's steps value target 0 after the strike (reward 0, no
    bootstrap) and its death step's own reward (the terminal value is not bootstrapped)."""
    experiment = _experiment(tmp_path)
    loss = experiment.losses["uav"]
    assert loss.tensor_keys.done == ("uav", "done")
    assert loss.tensor_keys.terminated == ("uav", "terminated")
    assert loss.tensor_keys.reward == ("uav", "reward")
    batch = next(iter(experiment.collector))  # [2 swarms, 10 steps]: resets at step 8
    batch = experiment.algorithm.process_batch("uav", batch.clone())
    nxt = batch["next", "uav"]
    dead_before = ~batch["uav", "mask"][..., U15]
    assert nxt["terminated"][..., U15, 0].all()  # struck on every episode's first step
    assert not nxt["reward"][..., U15, 0][dead_before].any()
    target = batch["uav", "value_target"][..., U15, 0]
    assert torch.allclose(target[dead_before], torch.zeros(()), atol=1e-6)
    first = ~dead_before
    assert first.sum() == 4  # two episodes per swarm start in the batch
    assert torch.allclose(target[first], nxt["reward"][..., U15, 0][first], atol=1e-5)
    assert nxt["mask"][..., [0, 1]].all() and not nxt["mask"][..., U15].any()


def test_benchmarl_mappo_run_then_run_episode_through_the_adapter(tmp_path):
    experiment = _experiment(tmp_path)
    experiment.run()
    policy = TorchRLPolicy(experiment.policy)
    kwargs = {"max_cycles": 12, **STRIKE}
    result = run_episode(policy, kwargs, seed=3)
    assert result.metrics["length"] == 12 and result.metrics["struck"] == 1
    checkpoint = sorted(glob.glob(str(Path(experiment.folder_name, "checkpoints", "*.pt"))))
    loaded = load_benchmarl_policy(checkpoint[-1])
    env = swarm_env.parallel_env(**kwargs)
    obs, _ = env.reset(seed=3)
    a, b = policy.act(obs, env), loaded.act(obs, env)
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert all(np.abs(v).max() <= 1.0 and v.shape == (3,) for v in a.values())
    with pytest.raises(FileNotFoundError):
        load_benchmarl_policy(tmp_path / "missing.pt")


def test_missing_extra_names_it():
    import os
    import subprocess
    import sys
    code = ("import sys\n"
            "sys.modules['torchrl'] = None\n"
            "for name in ('swarm_env.torchrl', 'swarm_env.benchmarl'):\n"
            "    try:\n"
            "        __import__(name)\n"
            "    except ImportError as exc:\n"
            "        assert '.[marl]' in str(exc), exc\n"
            "    else:\n"
            "        raise AssertionError(name)\n")
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True,
                          text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(root), "NUMBA_NUM_THREADS": "1"})
    assert proc.returncode == 0, proc.stderr
