"""Any formation grid everywhere: scenarios, layers, policies, training configs, BenchMARL
tasks and the command lines work on 4 x 4, 8 x 8, 10 x 10 and non-square grids."""

import importlib.util
import json
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

import swarm_env
from swarm_env.evaluation.runner import run_episode, run_scenario
from swarm_env.policies import CCCPolicy
from swarm_env.policies.registry import LOCAL_INFORMATION_METHODS, POLICIES, make_policy
from swarm_env.scenarios import EVAL_SEEDS, SCENARIOS, ScenarioGrid, scenario_kwargs

ROOT = Path(__file__).resolve().parents[1]
GRIDS = [(4, 4), (8, 8), (10, 10), (5, 8), (7, 3)]
SEEDS = range(1500)
HELD_OUT_6X6 = {  # crc32 of the 20 held-out seeds' strike schedules on the 6 x 6 grid
    "paper": 753239669, "single": 202042421, "several": 9718351, "cluster": 3600616499,
    "leading": 3862520620, "overload": 2639210512, "repeated": 4022192324}


def _victims(name, seed, rows, cols):
    strikes = scenario_kwargs(name, seed, rows=rows, cols=cols)["strikes"]
    return [k - 1 for _, uavs in strikes for k in uavs]  # 0-based slots


def test_the_held_out_victims_on_6x6_are_what_the_shipped_evaluations_met():
    """The shipped evaluation JSONs were made on these strikes: the grid-aware draw must
    give the 6 x 6 grid exactly the victims it always had."""
    for name in SCENARIOS:
        schedules = [scenario_kwargs(name, s)["strikes"] for s in EVAL_SEEDS]
        assert zlib.crc32(json.dumps(schedules).encode()) == HELD_OUT_6X6[name], name
    assert scenario_kwargs("several", 10_000)["strikes"] == [(5.0, [14, 21, 29])]
    explicit = scenario_kwargs("several", 10_000, rows=6, cols=6)
    assert explicit == {**scenario_kwargs("several", 10_000), "rows": 6, "cols": 6}


@pytest.mark.parametrize("rows, cols", GRIDS)
def test_victims_are_drawn_from_the_grid_given(rows, cols):
    """Interior means the interior of that grid, every slot of the pool is reachable over
    seeds, ``several`` keeps its victims apart, ``leading`` strikes the leading corner."""
    grid = ScenarioGrid(rows, cols, (4.0, 4.0))
    interior = set(grid.interior())
    assert interior == {r * cols + c for r in range(1, rows - 1) for c in range(1, cols - 1)}
    everything = set(range(rows * cols))
    roomy = len(interior) >= 3  # else the rules fall back to the whole grid
    spaced_room = -(-max(rows - 2, 0) * max(cols - 2, 0) // 2) >= 3
    seen = {name: set() for name in ("single", "several", "repeated", "overload", "cluster")}
    for seed in SEEDS:
        for name in seen:
            victims = _victims(name, seed, rows, cols)
            assert set(victims) <= everything and len(set(victims)) == len(victims)
            seen[name].update(victims)
        several = _victims("several", seed, rows, cols)
        assert all(abs(a % cols - b % cols) + abs(a // cols - b // cols) > 1
                   for i, a in enumerate(several) for b in several[i + 1:])
    assert seen["single"] == (interior or everything)
    assert seen["repeated"] == (interior if roomy else everything)
    assert seen["several"] <= (interior if spaced_room else everything)
    assert seen["overload"] == everything
    lead = [_victims("leading", s, rows, cols) for s in range(50)]
    corner = rows * cols - 1  # heading (4, 4): +x +y, the last slot leads
    assert all(corner in v and len(v) == 2 for v in lead)
    assert {k for v in lead for k in v} == {corner, corner - 1, corner - cols}


def test_a_4x4_grid_has_no_three_spaced_interior_slots_so_several_uses_the_whole_grid():
    interior = set(ScenarioGrid(4, 4, (4.0, 4.0)).interior())
    assert interior == {5, 6, 9, 10}
    draws = {tuple(_victims("several", s, 4, 4)) for s in range(300)}
    assert any(not set(d) <= interior for d in draws)


@pytest.mark.parametrize("name, rows, cols, message", [
    ("overload", 2, 4, "strikes 8 UAVs: a 2 x 4 grid has only 8"),
    ("cluster", 2, 2, "strikes 4 UAVs"),
    ("several", 1, 4, "no 3 non-adjacent UAVs on a 1 x 4 grid"),
    ("single", 0, 4, "rows must be an integer >= 1")])
def test_a_grid_too_small_for_a_scenario_names_it(name, rows, cols, message):
    with pytest.raises(ValueError, match=message):
        scenario_kwargs(name, 1, rows=rows, cols=cols)


def test_episodes_last_longer_on_larger_formations_and_never_shorter():
    base = {n: scenario_kwargs(n, 1)["max_cycles"] for n in SCENARIOS}
    assert base["single"] == 350 and base["several"] == 400
    assert scenario_kwargs("single", 1, rows=10, cols=10)["max_cycles"] == 630  # 35 s x 1.8
    assert scenario_kwargs("single", 1, rows=4, cols=4)["max_cycles"] == 350
    assert scenario_kwargs("single", 1, rows=8, cols=8, max_cycles=50)["max_cycles"] == 50


@pytest.mark.parametrize("rows, cols", [(8, 8), (10, 10)])
@pytest.mark.parametrize("scenario", ["single", "several"])
def test_ccc_restores_single_and_several_on_large_formations(scenario, rows, cols):
    for seed in EVAL_SEEDS[:2]:
        kwargs = scenario_kwargs(scenario, seed, rows=rows, cols=cols)
        result = run_scenario(CCCPolicy(swarm_env.make_config(**kwargs)), scenario, seed,
                              rows=rows, cols=cols)
        m = result.metrics
        assert m["unrestored_strikes"] == 0 and m["collision_events"] == 0, (seed, m)
        assert max(k for _, uavs in kwargs["strikes"] for k in uavs) <= rows * cols


SLOW_PLANNERS = ("collocation",)  # 6 s an episode on 10 x 10: played on one grid below
SAVED_MODELS = ("sb3", "benchmarl", "rllib")  # methods that play a saved model
QUICK_POLICIES = [m for m in POLICIES if m not in SAVED_MODELS and m not in SLOW_PLANNERS]


@pytest.mark.parametrize("rows, cols, methods", [
    *((r, c, QUICK_POLICIES) for r, c in GRIDS), (5, 8, SLOW_PLANNERS)])
def test_every_policy_flies_every_grid(rows, cols, methods):
    """A short episode with a two-UAV strike: every registered policy (and both shipped SB3
    models, which act through their layers) plays it with finite metrics."""
    kwargs = {"rows": rows, "cols": cols, "max_cycles": 40,
              "strikes": [(1.0, [rows * cols // 2, rows * cols // 2 + 1])]}
    config = swarm_env.make_config(**kwargs)  # the SB3 models below
    for method in methods:  # the local-information methods fly on local observations
        env = {**kwargs, "observation": "local"} if method in LOCAL_INFORMATION_METHODS \
            else kwargs
        metrics = run_episode(make_policy(method, swarm_env.make_config(**env), seed=0,
                                          quick=True), env, seed=0).metrics
        assert metrics["length"] == 40 and np.isfinite(metrics["hole_seconds"]), method
    pytest.importorskip("stable_baselines3")
    for model in ("ppo_repair.zip", "shift_repair.zip"):
        policy = make_policy("sb3", config, model=str(ROOT / "agents" / "models" / model))
        assert run_episode(policy, kwargs, seed=0).metrics["length"] == 40


@pytest.mark.parametrize("rows, cols", GRIDS)
def test_every_layer_on_every_grid_through_the_vec_env_and_torchrl(rows, cols):
    pytest.importorskip("stable_baselines3")
    torch = pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from swarm_env.envs.layers import layer_names
    from swarm_env.envs.layers.vec_env import LayerVecEnv
    from swarm_env.envs.torchrl import SwarmTorchRLEnv
    from swarm_env.envs.vec_env import SwarmVecEnv

    n = rows * cols
    kwargs = {"rows": rows, "cols": cols, "max_cycles": 30, "strikes": [(0.5, [n // 2])]}
    rng = np.random.default_rng(0)
    for name in layer_names():
        venv = LayerVecEnv(SwarmVecEnv(num_swarms=2, seed=0, **kwargs), name)
        obs = venv.reset()
        k = venv.action_space.shape[0]
        assert obs.shape == (2 * n, venv.observation_space.shape[0])
        for _ in range(10):
            obs, rewards, _, _ = venv.step(rng.uniform(-1, 1, (2 * n, k)))
        assert np.isfinite(obs).all() and np.isfinite(rewards).all(), name
        env = SwarmTorchRLEnv(num_swarms=2, seed=0, action_layer=name, **kwargs)
        td = env.reset()
        assert td["uav", "observation"].shape[:2] == (2, n)
        for _ in range(5):
            td["uav", "action"] = torch.from_numpy(rng.uniform(-1, 1, (2, n, k)).astype(
                np.float32))
            td = env.step(td)["next"]
        assert torch.isfinite(td["uav", "observation"]).all(), name


def test_a_training_config_trains_and_validates_on_its_grid():
    pytest.importorskip("stable_baselines3")
    from swarm_env.training.sb3.config import TrainConfig
    from swarm_env.training.sb3.trainer import make_vec_env

    config = TrainConfig(rows=8, cols=10, num_swarms=2, n_steps=16).validate()
    phase = config.curriculum[0]
    assert config.env_kwargs(phase)["rows"] == 8 and config.grid() == {"rows": 8, "cols": 10}
    assert config.rollout_size == 16 * 2 * 80
    venv = make_vec_env(config, phase, seed=0)
    assert venv.num_envs == 2 * 80 and venv.unwrapped.engine.num_uavs == 80
    assert TrainConfig.from_json(json.loads(json.dumps(config.to_json()))).grid() == config.grid()
    with pytest.raises(ValueError, match="rows"):
        TrainConfig(rows=0).validate()


def test_train_ppo_sizes_its_default_minibatch_from_the_grid():
    """An eighth of a rollout of n_steps x swarms x rows x cols; --layer-setting (and its
    older spelling --shift-setting) set the layer's fields."""
    spec = importlib.util.spec_from_file_location("train_ppo", ROOT / "agents" / "train_ppo.py")
    train_ppo = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train_ppo)
    args = train_ppo.build_parser().parse_args([
        "--output", "x", "--rows", "8", "--cols", "8", "--num-swarms", "2", "--n-steps", "16",
        "--action-layer", "shift", "--layer-setting", "brake_accel=4",
        "--shift-setting", "cruise_climb=2"])
    config = train_ppo.build_config(args)
    assert config.batch_size == 16 * 2 * 64 // 8 and (config.rows, config.cols) == (8, 8)
    assert config.layer_settings == {"brake_accel": 4, "cruise_climb": 2}
    assert config.action_layer_settings().brake_accel == 4.0
    with pytest.raises(ValueError, match="unknown ShiftSettings fields"):
        train_ppo.build_config(train_ppo.build_parser().parse_args(
            ["--output", "x", "--action-layer", "shift", "--layer-setting", "brake=4"]))


def test_benchmarl_tasks_and_benchmark_settings_take_the_grid():
    pytest.importorskip("benchmarl")
    from torchrl.envs.utils import check_env_specs

    from swarm_env.benchmarl import SwarmTask
    from swarm_env.training.benchmarl.benchmark import BenchmarkSettings, make_task

    task = SwarmTask.SINGLE.get_task({"scenario": "single", "seeds": None,
                                      "env": {"rows": 8, "cols": 8}})
    env = task.get_env_fun(num_envs=2, continuous_actions=True, seed=0, device="cpu")()
    assert len(task.group_map(env)["uav"]) == 64
    assert env.max_steps == 35 * 14  # 35 s, 1.4 x on 8 x 8
    check_env_specs(env)
    settings = BenchmarkSettings(rows=4, cols=7, action_layer="shift").validate()
    env = make_task(settings).get_env_fun(num_envs=2, continuous_actions=True, seed=0,
                                          device="cpu")()
    assert env.num_uavs == 28 and env.layer.action_dim == 4
    with pytest.raises(ValueError, match="rows"):
        BenchmarkSettings(rows=1, cols=1).validate()


@pytest.mark.parametrize("script, args", [
    ("agents/evaluate.py", ["--methods", "no-repair", "--scenarios", "several", "--quick",
                            "--episodes", "1", "--no-progress"]),
    ("baselines/ccc_policy.py", ["--eval", "--scenario", "several", "--no-progress"])])
def test_the_evaluation_scripts_take_rows_and_cols(script, args, tmp_path):
    out = tmp_path / "report.json"
    proc = subprocess.run([sys.executable, script, *args, "--rows", "5", "--cols", "8",
                           "--json", str(out)], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    env = report["settings"]["env"] if "settings" in report and "env" in report["settings"] \
        else report["env"]
    assert env == {"rows": 5, "cols": 8}
    bad = subprocess.run([sys.executable, script, *args, "--rows", "1", "--cols", "1"],
                         cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0
    assert "1 x 1 grid" in bad.stderr
