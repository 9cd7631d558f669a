"""SB3 training and the SB3 policy adapter."""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from swarm_env.envs.layers import ResidualSettings  # noqa: E402
from swarm_env.evaluation.runner import run_scenario  # noqa: E402
from swarm_env.policies.sb3 import SB3Policy  # noqa: E402
from swarm_env.training.distribution import PhaseConfig  # noqa: E402
from swarm_env.training.sb3.config import TrainConfig, load_config  # noqa: E402
from swarm_env.training.sb3.trainer import train  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    """A few-thousand-step run with every feature on: curriculum, eval, checkpoints."""
    out = tmp_path_factory.mktemp("ppo")
    config = TrainConfig(total_timesteps=4000, num_swarms=2, n_steps=32, batch_size=576,
                         n_epochs=1, max_cycles=20, eval_freq=2000, eval_episodes=1,
                         eval_scenarios=("single",), checkpoint_freq=2000,
                         curriculum=(PhaseConfig(0.5), PhaseConfig(0.5, uavs_per_strike=2)))
    path = train(config, out, progress=False)
    return out, path, config


def test_training_smoke_run_saves_reloads_and_evaluates(smoke_run):
    out, path, config = smoke_run
    assert path.is_file() and (out / "model.json").is_file()
    # model.json holds every field of the layer's settings, so the model keeps its layer
    assert load_config(out / "model.json") == dataclasses.replace(
        config, layer_settings=config.action_layer_settings().to_json())
    assert list((out / "checkpoints").glob("ppo_*_steps.zip"))
    assert (out / "best_model.zip").is_file()
    history = json.loads((out / "eval_history.json").read_text())
    assert history and "single/hole_seconds" in history[-1]
    curve = json.loads((out / "training_curve.json").read_text())
    assert curve["rows"], "finished swarm episodes are recorded"
    assert list((out / "tb").rglob("events.out.tfevents.*"))
    assert (out / "training_curve.png").read_bytes()[:4] == b"\x89PNG"
    policy = SB3Policy(path)
    assert policy.layer_settings == config.action_layer_settings()  # read from model.json
    result = run_scenario(policy, "single", 10_000, max_cycles=50)
    assert np.isfinite(result.metrics["hole_seconds"])


def test_same_seed_and_config_give_the_same_model(smoke_run, tmp_path):
    out, _, config = smoke_run
    again = train(config, tmp_path, progress=False)
    first = SB3Policy(out / "model.zip").model.policy.state_dict()
    second = SB3Policy(again).model.policy.state_dict()
    for key in first:
        np.testing.assert_array_equal(first[key].numpy(), second[key].numpy(), err_msg=key)


def _phases_run(out):
    return json.loads((out / "training_curve.json").read_text())["phases"]


def test_a_fresh_run_runs_every_phase_at_its_boundaries(smoke_run):
    out, path, config = smoke_run
    phases = _phases_run(out)
    assert [p["phase"] for p in phases] == [0, 1]
    # 4000 asked for, rounded up to whole rollouts of 2304: phases end on rollout edges
    assert config.rollout_size == 2304 and config.phase_boundaries() == (0, 2304, 4608)
    assert (phases[0]["from_timesteps"], phases[0]["to_timesteps"]) == (0, 2304)
    assert (phases[1]["from_timesteps"], phases[1]["to_timesteps"]) == (2304, 4608)
    assert phases[1]["strikes"]["uavs_per_strike"] == 2
    assert SB3Policy(path).model.num_timesteps == 4608


def test_resume_continues_the_curriculum_where_the_model_stopped(smoke_run, tmp_path,
                                                                  monkeypatch):
    """A model past phase 0's end resumes in phase 1: phase 1's strikes, not phase 0's."""
    import dataclasses

    from swarm_env.training.sb3 import trainer as training

    out, path, config = smoke_run
    done = SB3Policy(path).model.num_timesteps  # 4608: two rollouts of 2304
    longer = dataclasses.replace(config, total_timesteps=6000, eval_freq=0, checkpoint_freq=0)
    assert longer.phase_at(done) == 1  # 6000 -> 6912: phase 1 runs from 4608 on
    learned_on = []
    make_env = training.make_vec_env

    def spy(cfg, phase, seed):
        venv = make_env(cfg, phase, seed)
        learned_on.append((phase, seed))
        return venv

    monkeypatch.setattr(training, "make_vec_env", spy)
    resumed = train(longer, tmp_path, resume=path, progress=False)
    model = SB3Policy(resumed).model
    assert model.num_timesteps >= 6000
    phases = _phases_run(tmp_path)
    assert [p["phase"] for p in phases] == [1]
    assert phases[0]["from_timesteps"] == done
    assert phases[0]["strikes"] == config.curriculum[1].strikes()
    # the env it learned on last is phase 1's, seeded as phase 1 of a fresh run would be
    assert learned_on[-1] == (config.curriculum[1], config.seed + 1000)


@pytest.mark.parametrize("make_bad", [
    lambda tmp: tmp / "nonexistent.zip",
    lambda tmp: (tmp / "corrupt.zip").write_bytes(b"not a zip") and tmp / "corrupt.zip",
])
def test_resume_from_a_missing_or_corrupt_model_is_a_one_line_cli_error(make_bad, tmp_path):
    bad = make_bad(tmp_path)
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "agents/train_ppo.py", "--output", str(out),
                           "--timesteps", "1000", "--num-swarms", "1", "--resume", str(bad),
                           "--no-progress"], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and ".zip.zip" not in proc.stderr
    error = [line for line in proc.stderr.splitlines() if "error:" in line]
    assert len(error) == 1 and f"--resume: cannot resume from {bad}" in error[0]
    assert not out.exists()  # nothing written before the error


def test_missing_and_corrupt_model_files_give_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no SB3 model file"):
        SB3Policy(tmp_path / "nothing.zip")
    bad = tmp_path / "bad.zip"
    bad.write_bytes(b"this is not a zip file")
    with pytest.raises(ValueError, match="cannot load a PPO model"):
        SB3Policy(bad)
    with pytest.raises(ValueError, match="unknown SB3 algorithm"):
        SB3Policy(bad, algo="DQNN")


def test_bad_train_config_values_are_rejected():
    with pytest.raises(ValueError, match="action_layer"):
        TrainConfig(action_layer="magic").validate()
    with pytest.raises(ValueError, match="sum to 1"):
        TrainConfig(curriculum=(PhaseConfig(0.5),)).validate()
    with pytest.raises(TypeError, match="did you mean"):
        TrainConfig(reward_weights={"hole": 1.0}).validate()


@pytest.mark.parametrize("args, message", [
    ([], "--output"), (["--output", "x", "--timesteps", "0"], "must be >= 1"),
    (["--output", "x", "--reward-weight", "cover=1"], "NAME=VALUE"),
    (["--output", "x", "--action-layer", "magic"], "invalid choice"),
])
def test_train_cli_bad_arguments(args, message):
    proc = subprocess.run([sys.executable, "agents/train_ppo.py", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and message in proc.stderr


def test_evaluate_produces_the_table_and_json_with_every_policy(smoke_run, tmp_path):
    out, path, _ = smoke_run
    json_path, png = tmp_path / "eval.json", tmp_path / "eval.png"
    proc = subprocess.run(
        [sys.executable, "agents/evaluate.py", "--model", str(path), "--episodes", "1",
         "--scenarios", "single", "--quick", "--methods", "ccc", "no-repair", "random",
         "scripted", "--json", str(json_path), "--plot", str(png), "--no-progress"],
        cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    for title in ("coverage", "hole-seconds", "reconf. time (s)", "min dist (m)",
                  "collisions", "energy"):
        assert title in proc.stdout
    rows = [line.split()[1] for line in proc.stdout.splitlines() if line.startswith("single")]
    assert rows == ["sb3", "ccc", "no-repair", "random", "scripted"]
    report = json.loads(json_path.read_text())
    assert set(report["summary"]) == set(rows)
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, message", [
    (["--model", "/nonexistent/model.zip"], "no file"),
    (["--episodes", "0"], "must be >= 1"), (["--methods", "dqn"], "invalid choice"),
])
def test_evaluate_bad_arguments(args, message):
    proc = subprocess.run([sys.executable, "agents/evaluate.py", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and message in proc.stderr


SHIPPED = ROOT / "agents" / "models" / "ppo_repair.zip"


def test_shipped_model_loads_and_beats_no_repair_on_fixed_seeds():
    """The model in agents/models repairs: fewer hole-seconds than the consensus law alone."""
    from swarm_env.evaluation.comparison import run_comparison

    policy = SB3Policy(SHIPPED)
    assert policy.layer_settings == ResidualSettings(residual_scale=0.0)  # ppo_repair.json
    report = run_comparison(["sb3", "no-repair"], ["single", "several"], episodes=3,
                            model=str(SHIPPED))
    for scenario in ("single", "several"):
        learned = report["summary"]["sb3"][scenario]["hole_seconds"]["mean"]
        baseline = report["summary"]["no-repair"][scenario]["hole_seconds"]["mean"]
        assert learned < baseline, (scenario, learned, baseline)
    assert report["summary"]["sb3"]["single"]["unrestored_total"] == 0  # every hole filled
