"""Ray RLlib integration: a short PPO run on a small struck swarm through the CLI,
its checkpoint and env metrics, the evaluation callable, and the wrapper's episode flags.

The training fixture starts an embedded local Ray with one remote env runner (the
scale-out path), runs one iteration and shuts Ray down; the rest needs no Ray processes.
"""

import importlib.util
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from ray.rllib.env.multi_agent_episode import MultiAgentEpisode

import swarm_env
from swarm_env import rllib
from swarm_env.training.rllib import trainer as rllib_training

ROOT = Path(__file__).resolve().parents[1]
SMALL_ENV = ["--rows", "2", "--cols", "2", "--max-cycles", "40",
             "--strike-rate", "0.5", "--strike-start", "0.5"]
SMALL_PPO = ["--train-batch-size", "160", "--minibatch-size", "64", "--num-epochs", "1",
             "--hidden", "16"]


def load_cli():
    """agents/train_rllib.py as a module (agents/ is not a package)."""
    spec = importlib.util.spec_from_file_location("train_rllib", ROOT / "agents" / "train_rllib.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """Output folder of one training iteration run through the CLI (one remote env runner)."""
    output = tmp_path_factory.mktemp("rllib_run")
    argv = [*SMALL_ENV, *SMALL_PPO, "--iterations", "1", "--num-env-runners", "1",
            "--seed", "3", "--output", str(output)]
    assert load_cli().main(argv) == 0
    return output


def checkpoint_of(output: Path) -> Path:
    (checkpoint,) = sorted((output / "checkpoints").iterdir())
    return checkpoint


def test_one_iteration_writes_checkpoint_and_the_env_metrics(trained):
    (line,) = (trained / "progress.jsonl").read_text().splitlines()
    metrics = json.loads(line)
    assert metrics["iteration"] == 1
    assert metrics["env_steps_sampled_lifetime"] >= 160
    assert math.isfinite(metrics["rllib/episode_return_mean"])
    assert metrics["rllib/learner/num_module_steps_trained"] > 160  # per-UAV samples
    # The env's own episode metrics, logged by SwarmMetricsCallback next to RLlib's.
    assert 0.0 < metrics["swarm/coverage_mean"] <= 1.0
    assert metrics["swarm/uavs_lost"] > 0  # strikes happened
    assert metrics["swarm/hole_seconds"] > 0.0
    for name in ("min_distance", "collision_events", "energy", "holes_final"):
        assert f"swarm/{name}" in metrics
    checkpoint = checkpoint_of(trained)
    assert checkpoint.name == "iteration_000001"
    assert (checkpoint / "rllib_checkpoint.json").is_file()
    meta = json.loads((checkpoint / rllib.ENV_CONFIG_FILE).read_text())
    assert meta["env_kwargs"] == {"max_cycles": 40, "rows": 2, "cols": 2, "strikes": {
        "rate": 0.5, "uavs_per_strike": 1, "start_time": 0.5}}
    assert list((trained / "tensorboard").glob("events.out.tfevents.*"))
    assert json.loads((trained / "config.json").read_text())["num_env_runners"] == 1


def test_loaded_policy_is_a_deterministic_obs_dict_to_action_dict_callable(trained):
    policy = rllib.load_policy(checkpoint_of(trained))
    assert policy.env_kwargs["rows"] == 2
    env = swarm_env.parallel_env(**policy.env_kwargs)
    observations, _ = env.reset(seed=11)
    actions = policy(observations)
    assert list(actions) == env.agents
    for action in actions.values():
        assert action.shape == (3,) and action.dtype == np.float32
        assert np.all(np.abs(action) <= 1.0)
    again = policy(observations)
    assert all(np.array_equal(actions[a], again[a]) for a in actions)
    batch = np.stack([observations[a] for a in env.agents])
    np.testing.assert_array_equal(policy.actions(batch[None])[0],
                                  np.stack(list(actions.values())))
    shifted = policy({"uav_1": observations["uav_1"] + 1.0})["uav_1"]
    assert not np.array_equal(shifted, actions["uav_1"])  # it looks at its input
    env.step(actions)  # the env accepts them
    # The module folder itself loads too (then the env kwargs come from the parent folder).
    inner = rllib.load_policy(checkpoint_of(trained) / "learner_group" / "learner"
                              / "rl_module" / rllib.POLICY_ID)
    np.testing.assert_array_equal(inner(observations)["uav_2"], actions["uav_2"])
    assert inner.env_kwargs == policy.env_kwargs
    with pytest.raises(ValueError, match="must end in shape"):
        policy({"uav_1": np.zeros(50)})


def test_a_checkpoint_loads_from_a_relative_path(trained, monkeypatch):
    """RLlib hands the path to pyarrow, which takes only absolute ones ("URI has empty
    scheme"): docs/rllib.md evaluates runs/rllib/checkpoints/... from the repository."""
    checkpoint = checkpoint_of(trained)
    monkeypatch.chdir(checkpoint.parent)
    policy = rllib.load_policy(Path(checkpoint.name))
    assert policy.env_kwargs == rllib.load_policy(checkpoint).env_kwargs


def test_the_evaluation_cli_plays_a_checkpoint_beside_the_baselines(trained, tmp_path, capsys):
    """agents/evaluate.py --model takes the checkpoint folder (format told from its files)
    and prints it in the table of CCC and the baselines, as row 'rllib'."""
    from conftest import load_script

    report = tmp_path / "eval.json"
    load_script("agents/evaluate.py").main(
        ["--model", str(checkpoint_of(trained)), "--rows", "2", "--cols", "2", "--quick",
         "--episodes", "1", "--scenarios", "single", "--methods", "no-repair",
         "--json", str(report), "--no-progress"])
    out = capsys.readouterr().out
    assert [line.split()[1] for line in out.splitlines() if line.startswith("single")] == \
        ["rllib", "no-repair"]
    mine, baseline = json.loads(report.read_text())["episodes"]
    assert mine["method"] == "rllib" and 0.0 < mine["coverage_mean"] <= 1.0
    assert mine["energy"] != baseline["energy"]  # the policy's actions reach the env


def test_cli_evaluates_a_checkpoint_on_held_out_seeds(trained, tmp_path, capsys):
    cli = load_cli()
    report = tmp_path / "eval.json"
    argv = ["--evaluate", str(checkpoint_of(trained)), "--episodes", "3", "--seed", "50"]
    assert cli.main([*argv, "--json", str(report)]) == 0
    out = capsys.readouterr().out
    assert "seeds 50..52" in out and "95% interval" in out
    for name in ("coverage_mean", "hole_seconds", "reconfiguration_time_mean", "energy"):
        assert name in out
    data = json.loads(report.read_text())  # strict JSON: NaN written as null
    assert data["seeds"] == [50, 51, 52] and len(data["episodes"]) == 3
    assert data["env_kwargs"]["rows"] == 2
    coverage = data["summary"]["coverage_mean"]
    assert coverage["low"] <= coverage["mean"] <= coverage["high"] and coverage["n"] == 3
    # Same checkpoint, same seeds: same numbers (a flag overrides the checkpoint's env).
    assert cli.main([*argv, "--json", str(report)]) == 0
    assert json.loads(report.read_text())["summary"] == data["summary"]
    assert cli.main([*argv, "--max-cycles", "10"]) == 0
    assert '"max_cycles": 10' in capsys.readouterr().out


class Hover:
    """The zero action for every live agent (the policy protocol)."""

    def reset(self, seed=None):
        pass

    def act(self, observations, env):
        return {a: np.zeros(3) for a in env.agents}


def test_evaluate_policy_is_the_plain_episode_loop():
    kwargs = {"rows": 2, "cols": 2, "max_cycles": 30, "strikes": [(1.0, ["uav_4"])]}
    (episode,) = rllib.evaluate_policy(Hover(), kwargs, [5])
    env = swarm_env.parallel_env(**kwargs)
    env.reset(seed=5)
    while env.agents:
        env.step({a: np.zeros(3) for a in env.agents})
    expected = env.episode_metrics()
    assert episode["hole_seconds"] == expected["hole_seconds"] > 0
    assert episode["uavs_lost"] == 1 and episode["length"] == 30
    summary = rllib.summarize_episodes([episode, {**episode, "hole_seconds": 0.0}],
                                       rllib.EPISODE_METRICS)
    assert summary["hole_seconds"]["mean"] == pytest.approx(expected["hole_seconds"] / 2)
    assert summary["reconfiguration_time_mean"]["n"] <= 2


def test_unreadable_checkpoints_give_clear_errors(trained, tmp_path):
    with pytest.raises(FileNotFoundError, match="no RLlib checkpoint"):
        rllib.load_policy(tmp_path / "missing")
    with pytest.raises(ValueError, match="is not an RLlib checkpoint"):
        rllib.load_policy(trained / "config.json")
    with pytest.raises(ValueError, match="is not an RLlib checkpoint"):
        rllib.load_policy(trained)  # the run folder, not a checkpoint
    broken = tmp_path / "broken"
    shutil.copytree(checkpoint_of(trained), broken)
    module_dir = broken / "learner_group" / "learner" / "rl_module" / rllib.POLICY_ID
    (module_dir / "class_and_ctor_args.pkl").write_bytes(b"not a pickle")
    with pytest.raises(ValueError, match="cannot read the RLlib checkpoint"):
        rllib.load_policy(broken)


@pytest.mark.parametrize("argv, message", [
    (["--iterations", "0"], "must be >= 1"),
    (["--rows", "two"], "expected an integer"),
    (["--env-kwargs", "[1]"], "expected a JSON object"),
    (["--env-kwargs", "{\"bogus\": 1}"], "bogus"),
    (["--rows", "1", "--cols", "1", "--strike-targeting", "nowhere"], "invalid choice"),
    (["--train-batch-size", "100", "--minibatch-size", "200"], "minibatch_size"),
    (["--lr", "0"], "must be > 0"),
    (["--episodes", "3"], "only used with --evaluate"),
    (["--evaluate", "ckpt", "--iterations", "2", "--num-env-runners", "2"],
     "--iterations, --num-env-runners: training option(s)"),
])
def test_cli_rejects_bad_arguments_before_starting_ray(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        load_cli().main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    import ray
    assert not ray.is_initialized()


def test_a_dead_ray_address_is_refused_at_once_before_anything_is_written(tmp_path, capsys):
    """Issue 25, defect 7: Ray retried 127.0.0.1:1 for ten minutes; the probe answers in
    seconds, with one line naming the address, and leaves --output unwritten."""
    import socket
    import time

    start = time.monotonic()
    with pytest.raises(SystemExit) as exit_info:
        load_cli().main(["--address", "127.0.0.1:1", "--output", str(tmp_path / "run")])
    assert exit_info.value.code == 2 and time.monotonic() - start < 30
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--address" in err[0] and "127.0.0.1:1" in err[0]
    assert not (tmp_path / "run").exists()
    import ray
    assert not ray.is_initialized()
    with pytest.raises(ValueError, match="HOST:PORT"):
        rllib.check_ray_address("no-port-here")
    with socket.socket() as server:  # a port that answers passes the probe
        server.bind(("127.0.0.1", 0))
        server.listen()
        rllib.check_ray_address(f"127.0.0.1:{server.getsockname()[1]}", timeout=2)
        rllib.check_ray_address(f"ray://127.0.0.1:{server.getsockname()[1]}", timeout=2)
    for address in (None, "auto", "local"):
        rllib.check_ray_address(address)  # Ray's own to resolve


def test_api_rejects_bad_values_before_starting_ray(tmp_path):
    with pytest.raises(TypeError, match="bogus"):
        rllib.build_ppo_config({"bogus": 1})
    with pytest.raises(ValueError, match="num_env_runners"):
        rllib.build_ppo_config(num_env_runners=-1)
    config = rllib.build_ppo_config({"rows": 2, "cols": 2})
    with pytest.raises(ValueError, match="iterations or timesteps"):
        rllib.train(config, tmp_path)
    # The local Ray gets enough logical CPUs for every actor (else it would wait forever).
    assert rllib_training._cpus_requested(rllib.build_ppo_config(num_env_runners=3,
                                                        num_learners=1)) == 4


def play_wrapped_episode(env_config, seed=0):
    """One hover episode of SwarmRLlibEnv recorded into an RLlib MultiAgentEpisode."""
    env = rllib.SwarmRLlibEnv(env_config)
    episode = MultiAgentEpisode(
        observation_space={a: env.get_observation_space(a) for a in env.possible_agents},
        action_space={a: env.get_action_space(a) for a in env.possible_agents},
        agent_to_module_mapping_fn=rllib_training._to_shared_policy)
    observations, infos = env.reset(seed=seed)
    episode.add_env_reset(observations=observations, infos=infos)
    while not episode.is_done:
        actions = {a: np.zeros(3, np.float32) for a in episode.get_agents_to_act()}
        observations, rewards, terminateds, truncateds, infos = env.step(actions)
        episode.add_env_step(observations, actions, rewards, infos,
                             terminateds=terminateds, truncateds=truncateds)
    assert env.par_env.agents == []
    return env, episode, terminateds, truncateds


def flags(episode):
    return {a: (e.is_terminated, e.is_truncated) for a, e in episode.agent_episodes.items()}


@pytest.mark.parametrize("strike_time, struck_flags", [
    (1.0, (True, False)),   # struck mid-episode: done before the time limit
    (1.95, (True, True)),   # struck on the last step, as the time limit hits
])
def test_timed_out_survivors_stay_truncated_after_a_strike(strike_time, struck_flags):
    env, episode, terminateds, truncateds = play_wrapped_episode(
        {"rows": 2, "cols": 2, "max_cycles": 20, "strikes": [(strike_time, ["uav_3"])]})
    assert env.possible_agents == ["uav_1", "uav_2", "uav_3", "uav_4"]
    assert episode.env_t == 20 and truncateds["__all__"] and not terminateds["__all__"]
    # RLlib's MultiAgentEpisode relabels the whole timed-out episode as terminated ...
    assert episode.is_terminated
    assert all(flags(episode)[a] == (True, True) for a in ("uav_1", "uav_2", "uav_4"))
    # ... which would stop PPO bootstrapping the survivors; the callback undoes it.
    assert rllib.restore_time_limit_truncation(episode) == ["uav_1", "uav_2", "uav_4"]
    assert not episode.is_terminated and episode.is_truncated
    assert flags(episode) == {"uav_1": (False, True), "uav_2": (False, True),
                              "uav_3": struck_flags, "uav_4": (False, True)}


def test_an_episode_where_every_uav_is_struck_stays_terminated():
    _, episode, terminateds, truncateds = play_wrapped_episode(
        {"rows": 1, "cols": 2, "max_cycles": 20, "strikes": [(0.5, ["uav_1", "uav_2"])]})
    assert terminateds["__all__"] and not truncateds["__all__"] and episode.env_t < 20
    assert rllib.restore_time_limit_truncation(episode) == []
    assert episode.is_terminated
    assert flags(episode) == {"uav_1": (True, False), "uav_2": (True, False)}


def test_a_timed_out_episode_without_strikes_ends_truncated():
    _, episode, _, _ = play_wrapped_episode({"rows": 2, "cols": 2, "max_cycles": 5})
    # Ray 2.61 keeps this one truncated by itself; 2.60 labels it terminated too.
    rllib.restore_time_limit_truncation(episode)
    assert episode.is_truncated and not episode.is_terminated
    assert set(flags(episode).values()) == {(False, True)}


def test_rllib_sampler_hands_ppo_bootstrappable_time_outs_and_logs_env_metrics():
    from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner

    config = rllib.build_ppo_config(
        {"rows": 2, "cols": 2, "max_cycles": 20, "strikes": [(1.0, ["uav_3"])]},
        train_batch_size=40, minibatch_size=20, hidden=[8])
    runner = MultiAgentEnvRunner(config=config)  # RLlib's own sampler, no Ray processes
    (episode,) = runner.sample(num_episodes=1)
    assert flags(episode) == {"uav_1": (False, True), "uav_2": (False, True),
                              "uav_3": (True, False), "uav_4": (False, True)}
    swarm = runner.get_metrics()["swarm"]
    assert swarm["uavs_lost"].peek() == 1.0
    assert swarm["hole_seconds"].peek() > 0.0
    runner.stop()


def test_wrapper_drops_struck_agents_after_reporting_them_once():
    env = rllib.SwarmRLlibEnv({"rows": 3, "cols": 3, "max_cycles": 60,
                               "strikes": {"rate": 2.0, "start_time": 0.2}})
    observations, _ = env.reset(seed=1)
    terminated_once, gone = [], set()
    while True:
        observations, _, terminateds, truncateds, _ = env.step(
            {a: np.zeros(3, np.float32) for a in observations})
        assert not gone & set(observations)
        # the agents of this step's dicts, struck ones included (RLlib's checker wants it)
        assert env.agents == [a for a in env.possible_agents if a not in gone]
        died = [a for a, t in terminateds.items() if t and a != "__all__"]
        terminated_once += died
        gone |= set(died)
        observations = {a: observations[a] for a in observations if a not in gone}
        if terminateds["__all__"] or truncateds["__all__"]:
            break
    assert len(terminated_once) == len(set(terminated_once)) >= 2


@pytest.mark.parametrize("strikes", [[(0.1, ["uav_3"])], {"rate": 5.0, "start_time": 0.0}])
def test_rllib_env_checker_accepts_strikes_on_the_first_steps(strikes):
    """RLlib's own checker steps the env a few times: a UAV struck on step 1 must be in
    the agent set that goes with its final observation."""
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    check_multiagent_environments(rllib.SwarmRLlibEnv({"strikes": strikes}))


def test_rllib_env_checker_accepts_local_observations():
    from ray.rllib.utils.pre_checks.env import check_multiagent_environments

    check_multiagent_environments(rllib.SwarmRLlibEnv(
        {"observation": "local", "comm": {"latency": 2}, "strikes": [(0.1, ["uav_3"])]}))
