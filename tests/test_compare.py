"""baselines/compare.py, the comparison module and the SB3 policy adapter."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import swarm_env
from swarm_env.config import make_config
from swarm_env.evaluation.comparison import METHODS, format_table, run_comparison
from swarm_env.policies import registry
from swarm_env.policies.base import Policy
from swarm_env.policies.models import MODEL_FORMATS
from swarm_env.scenarios import scenario_kwargs
from swarm_env.sim.observation import OBS_DIM

ROOT = Path(__file__).resolve().parents[1]


def tiny_model(path: Path) -> Path:
    """An untrained PPO model with the env's observation and action spaces."""
    pytest.importorskip("stable_baselines3")
    import gymnasium as gym
    from stable_baselines3 import PPO

    class Spaces(gym.Env):
        observation_space = gym.spaces.Box(-10.0, 10.0, (OBS_DIM,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)

        def reset(self, seed=None, options=None):
            return np.zeros(OBS_DIM, np.float32), {}

        def step(self, action):
            return np.zeros(OBS_DIM, np.float32), 0.0, True, False, {}

    PPO("MlpPolicy", Spaces(), n_steps=8, batch_size=8, device="cpu", seed=0).save(path)
    return path


def test_compare_quick_writes_the_table_the_json_and_the_plot(tmp_path):
    """Every method plus an SB3 model, one quick episode of the single-hole scenario."""
    model = tiny_model(tmp_path / "ppo.zip")
    out, png = tmp_path / "fig13.json", tmp_path / "fig13.png"
    proc = subprocess.run(
        [sys.executable, "baselines/compare.py", "--quick", "--scenarios", "single",
         "--model", str(model), "--json", str(out), "--plot", str(png), "--no-progress"],
        cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    for title in ("reconf. time (s)", "hole-seconds", "path (m)", "energy", "min dist (m)",
                  "planning (s)", "restored"):
        assert title in proc.stdout
    rows = [line.split() for line in proc.stdout.splitlines() if line.startswith("single")]
    assert [r[1] for r in rows] == [*METHODS, "sb3"]
    report = json.loads(out.read_text())
    assert {"settings", "episodes", "summary"} <= set(report)
    assert report["settings"]["quick"] is True and len(report["episodes"]) == len(METHODS) + 1
    summary = report["summary"]
    for method in ("ccc", "whole-formation", "pso", "rrt", "collocation"):
        assert summary[method]["single"]["unrestored_total"] == 0, method
    assert summary["no-repair"]["single"]["unrestored_total"] == 1
    assert summary["pso"]["single"]["planning_time"]["mean"] > 0
    assert summary["no-repair"]["single"]["planning_time"]["mean"] == 0
    assert png.stat().st_size > 10_000 and png.read_bytes()[:4] == b"\x89PNG"


def test_run_comparison_summarises_with_intervals():
    report = run_comparison(["whole-formation", "no-repair"], ["single"], episodes=2,
                            quick=True)
    entry = report["summary"]["whole-formation"]["single"]
    assert entry["episodes"] == 2 and entry["unrestored_total"] == 0
    rec = entry["reconfiguration_time"]
    assert rec["low"] <= rec["mean"] <= rec["high"]
    row = report["episodes"][0]
    assert row["path_length"] > report["episodes"][1]["path_length"]  # movers vs no repair
    assert "whole-formation" in format_table(report)
    with pytest.raises(ValueError, match="unknown method"):
        run_comparison(["nope"], ["single"])
    with pytest.raises(ValueError, match="unknown scenario"):
        run_comparison(["ccc"], ["nope"])


def test_the_registry_builds_every_method_seeded():
    config = make_config()
    for name in registry.POLICIES:
        if name in MODEL_FORMATS:  # a saved model's method needs its path
            with pytest.raises(ValueError, match=f"'{name}' needs a model path"):
                registry.make_policy(name, config)
            continue
        if name in registry.LOCAL_INFORMATION_METHODS:  # they need the knowledge tables
            with pytest.raises(ValueError, match="comm.knowledge"):
                registry.make_policy(name, config)
            local = make_config(observation="local")
            assert isinstance(registry.make_policy(name, local, seed=3), Policy), name
            continue
        assert isinstance(registry.make_policy(name, config, seed=3), Policy), name
    quick = registry.make_policy("pso", config, seed=7, quick=True).pso
    assert (quick.seed, quick.particles, quick.iterations) == (7, 20, 20)
    assert registry.make_policy("pso", config, seed=7).pso.particles > 20
    assert registry.make_policy("rrt", config, seed=5).rrt.seed == 5
    with pytest.raises(ValueError, match="choose from ccc, .*, sb3, benchmarl or rllib"):
        registry.make_policy("nope", config)


def test_a_registry_entry_is_all_a_new_method_needs(monkeypatch):
    """One entry in POLICIES and the comparison runs it like any other method."""
    built = []

    def hover(config, *, seed, **_):
        built.append(seed)
        return registry.make_policy("no-repair", config)

    monkeypatch.setitem(registry.POLICIES, "hover", hover)
    report = run_comparison(["hover"], ["single"], episodes=1, seed=4, quick=True)
    assert built == [4]
    assert report["summary"]["hover"]["single"]["unrestored_total"] == 1  # it never repairs


@pytest.mark.parametrize("args, message", [
    (["--episodes", "0"], "must be >= 1"),
    (["--methods", "nope"], "invalid choice"),
    (["--scenarios", "nope"], "invalid choice"),
    (["--model", "no/such/model.zip"], "no file"),
    (["--plot", "fig.txt"], ".png"),
    (["--algo", "XYZ"], "invalid choice"),
])
def test_compare_bad_arguments(args, message):
    proc = subprocess.run([sys.executable, "baselines/compare.py", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and message in proc.stderr


def test_sb3_policy_acts_for_the_live_agents(tmp_path):
    from swarm_env.policies.sb3 import SB3Policy

    policy = SB3Policy(tiny_model(tmp_path / "ppo.zip"))
    env = swarm_env.parallel_env(**scenario_kwargs("single", 10_000, max_cycles=60))
    observations, _ = env.reset(seed=10_000)
    policy.reset()
    while env.agents:
        actions = policy.act({a: observations[a] for a in env.agents}, env)
        assert set(actions) == set(env.agents)
        assert all(a.shape == (3,) and np.all(np.abs(a) <= 1.0) for a in actions.values())
        observations, *_ = env.step(actions)
    assert len(actions) == 35  # the struck UAV gets no action
    # deterministic, and the same as predicting on the stacked observations
    obs = np.zeros((4, OBS_DIM), np.float32)
    np.testing.assert_array_equal(policy(obs), policy(obs))
    with pytest.raises(ValueError, match="shape"):
        policy(np.zeros((4, 50)))


def test_sb3_policy_explains_bad_files(tmp_path):
    from swarm_env.policies.sb3 import SB3Policy

    with pytest.raises(FileNotFoundError, match="no SB3 model file"):
        SB3Policy(tmp_path / "missing.zip")
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(b"not a zip archive")
    pytest.importorskip("stable_baselines3")
    with pytest.raises(ValueError, match="cannot load a PPO model"):
        SB3Policy(corrupt)
    with pytest.raises(ValueError, match="unknown SB3 algorithm"):
        SB3Policy(corrupt, algo="XYZ")
