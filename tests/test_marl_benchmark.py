"""The MARL benchmark (agents/marl_benchmark.py): report statistics, marl-eval JSON,
resumability, bad input, and one tiny run end to end (marl extra)."""

import dataclasses
import json
import sys

import numpy as np
import pytest
from conftest import load_script

from swarm_env.cli import run_cli
from swarm_env.evaluation import stats
from swarm_env.training.benchmarl.benchmark import (
    METRICS,
    BenchmarkSettings,
    check_run_key,
    reference_scores,
    run_benchmark,
    run_dir,
    train_and_evaluate,
)
from swarm_env.training.benchmarl.report import (
    format_markdown,
    marl_eval_json,
    summarize_benchmark,
    write_report,
)
from swarm_env.training.benchmarl.runs import (
    check_settings_key,
    latest_checkpoint,
    make_checkpoints_atomic,
)
from swarm_env.training.benchmarl.scoring import REFERENCES, reference_key

cli = load_script("agents/marl_benchmark.py")

SCENARIOS = ("single", "several")


@pytest.fixture
def swarm_tasks():
    """BenchMARL with the swarm tasks registered (importing swarm_env.benchmarl does it)."""
    pytest.importorskip("benchmarl")
    import swarm_env.benchmarl  # noqa: F401


def _scores(hole, episodes=2):
    return {s: {"hole_seconds": [hole * (k + 1)] * episodes, "restored_fraction": [1.0] *
                episodes, "collision_events": [0.0] * episodes} for k, s in enumerate(SCENARIOS)}


def _results(holes=(10.0, 12.0, 14.0)):
    """A synthetic benchmark: mappo over three seeds, the three references."""
    settings = BenchmarkSettings(algorithms=("mappo",), seeds=(0, 1, 2), scenarios=SCENARIOS,
                                 episodes=2, frames=4800, curve_points=2).to_json()
    runs = {"mappo": {seed: {"algorithm": "mappo", "seed": seed, "frames": 4800,
                             "scores": _scores(h),
                             "curve": [{"frames": 2400, "scores": _scores(h + 5, 1)},
                                       {"frames": 4800, "scores": _scores(h, 1)}],
                             "wall_time": {"train": 1.0, "final_eval": 1.0,
                                           "collection_time": 0.5, "training_time": 0.5,
                                           "iteration_time": 1.0}}
                      for seed, h in enumerate(holes)}}
    refs = {"ccc": _scores(8.0), "no-repair": _scores(20.0), "scripted": _scores(9.0)}
    return {"settings": settings, "references": refs, "runs": runs}


def test_iqm_bootstrap_and_probability_of_improvement_on_known_values():
    assert stats.iqm(np.arange(1, 9)) == 4.5  # mean of 3, 4, 5, 6
    x = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0]])
    point, low, high = stats.stratified_bootstrap(x, np.mean, reps=500)
    assert point == 4.5 and low <= point <= high
    dominated = np.array([[1.0, 1.0], [2.0, 2.0]])
    worse = np.array([[5.0, 6.0]])
    assert stats.mean_probability_of_improvement(dominated, worse, lower_is_better=True) == 1.0
    assert stats.mean_probability_of_improvement(dominated, worse,
                                                 lower_is_better=False) == 0.0
    assert stats.mean_probability_of_improvement(worse, worse) == 0.5
    interval = stats.probability_of_improvement_interval(dominated, worse)
    assert interval["point"] == interval["low"] == interval["high"] == 1.0


def test_summary_normalises_by_no_repair_and_compares_with_ccc():
    summary = summarize_benchmark(_results())
    mappo = summary["methods"]["mappo"]
    # hole-seconds / no-repair: 10/20, 12/20, 14/20 on both scenarios
    assert mappo["aggregate"]["hole_seconds_norm"]["mean"]["point"] == pytest.approx(0.6)
    assert mappo["aggregate"]["hole_seconds_norm"]["iqm"]["low"] <= 0.6
    assert mappo["poi_over_ccc"]["hole_seconds_norm"]["point"] == 0.0  # CCC's 8 beats all
    assert summary["methods"]["no-repair"]["aggregate"]["hole_seconds_norm"]["iqm"] == \
        {"point": 1.0, "low": None, "high": None}  # a reference: one run, no interval
    assert "ccc" not in summary["methods"]["ccc"]["poi_over_ccc"]
    assert [p["frames"] for p in summary["curves"]["algorithms"]["mappo"]] == [2400, 4800]
    text = format_markdown(summary, _results())
    assert "| mappo | 3 |" in text and "| ccc | 1 |" in text


def test_paired_differences_against_the_distributed_ccc_seed_by_seed():
    """Each run minus the reference on the same held-out seed: runs 10, 12, 14 against a
    reference of 11 on single give +1 (mean over runs), each run -1, +1, +3; a reference
    the benchmark did not score has no table."""
    results = _results()
    results["references"]["distributed-ccc"] = _scores(11.0)
    summary = summarize_benchmark(results)
    assert set(summary["paired"]) == {"distributed-ccc", "ccc"}
    single = summary["paired"]["distributed-ccc"]["mappo"]["single"]
    assert single["diff"]["mean"] == pytest.approx(1.0)
    assert single["per_run"] == pytest.approx([-1.0, 1.0, 3.0])
    assert single["unrestored_episodes"] == 0 and single["episodes"] == 6
    several = summary["paired"]["ccc"]["mappo"]["several"]  # 20, 24, 28 against 16
    assert several["diff"]["mean"] == pytest.approx(8.0)
    assert "minus distributed-ccc" in format_markdown(summary, results)
    assert set(summarize_benchmark(_results())["paired"]) == {"ccc"}


def test_marl_eval_json_structure():
    data = marl_eval_json(_results())
    assert list(data) == ["swarm"] and set(data["swarm"]) == set(SCENARIOS)
    run = data["swarm"]["single"]["mappo"]["seed_1"]
    assert run["step_0"]["step_count"] == 2400 and run["step_1"]["step_count"] == 4800
    assert set(run["absolute_metrics"]) == set(METRICS)
    assert run["absolute_metrics"]["hole_seconds"] == [12.0, 12.0]
    assert data["swarm"]["several"]["ccc"] == {"seed_0": {"absolute_metrics": {
        "hole_seconds": [16.0, 16.0], "restored_fraction": [1.0, 1.0],
        "collision_events": [0.0, 0.0]}}}
    json.dumps(data)


def test_write_report_files(tmp_path):
    paths = write_report(_results(), tmp_path)
    assert {p.name for p in paths} == {"marl_eval.json", "report.json", "report.md",
                                       "marl_scores.png", "marl_curves.png"}
    assert all(p.stat().st_size > 0 for p in paths)


def test_finished_runs_are_skipped(tmp_path, monkeypatch, swarm_tasks):
    settings = BenchmarkSettings(algorithms=("mappo",), seeds=(3,), scenarios=("single",),
                                 episodes=1, frames=2400)
    folder = run_dir(tmp_path, "mappo", 3)
    folder.mkdir(parents=True)
    finished = {"algorithm": "mappo", "seed": 3, "frames": 2400, "curve": [], "train_returns": [],
                "scores": {"single": {m: [1.0] for m in METRICS}}}
    (folder / "result.json").write_text(json.dumps(finished))
    check_settings_key(folder, settings.run_key())
    one = {r: {"single": {m: [2.0] for m in METRICS}} for r in REFERENCES}
    refs = {"key": reference_key(settings),
            "scores": {"final": one, "curve": one, "validation": one}}
    (tmp_path / "references.json").write_text(json.dumps(refs))

    def no_training(*args, **kwargs):
        raise AssertionError("a finished run was trained again")

    monkeypatch.setattr("benchmarl.experiment.Experiment", no_training)
    assert train_and_evaluate("mappo", 3, settings, tmp_path) == finished
    assert reference_scores(settings, tmp_path) == refs["scores"]
    lines = []
    results = run_benchmark(settings, tmp_path, progress=lines.append)
    assert results["runs"]["mappo"][3] == finished and results["references"] == one
    assert lines == ["[1/1] mappo seed 3: done earlier, skipped; mean hole-seconds over "
                     "the suite 1.0"]


@pytest.mark.parametrize("argv, message", [
    (["--algorithms", "qmix"], "invalid choice: 'qmix'"),
    (["--scenarios", "nowhere"], "invalid choice: 'nowhere'"),
    (["--frames", "0"], "must be >= 1"),
    (["--frames", "1000"], "multiple of frames_per_batch"),
    (["--envs", "7"], "multiple of n_envs"),
    (["--seeds", "1", "1"], "distinct"),
    (["--episodes", "-1"], "must be >= 1"),
    (["--torch-threads", "0"], "must be >= 1"),
])
def test_cli_bad_input_exits_2_with_one_line(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--out", str(tmp_path)] + argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1]


def test_cli_missing_extra_exits_2_with_one_line(capsys, monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "benchmarl", None)
    assert run_cli(cli.main, ["--out", str(tmp_path), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[marl]" in err[0]


def test_settings_name_the_bad_field():
    for kwargs, message in [({"algorithms": ("dqn",)}, "unknown algorithm"),
                            ({"task": "vmas"}, "unknown task"),
                            ({"lr": -1.0}, "lr"),
                            ({"torch_threads": 0}, "torch_threads must be an integer >= 1"),
                            ({"action_layer": "teleport"}, "action_layer")]:
        with pytest.raises(ValueError, match=message):
            BenchmarkSettings(**kwargs).validate()


def test_a_run_trains_with_the_torch_threads_it_is_given(tmp_path, monkeypatch):
    """``torch_threads`` (``--torch-threads``) is torch's thread count while the run trains;
    the default, 1, is what the documented runs used."""
    import torch

    import swarm_env.training.benchmarl.benchmark as benchmark

    seen = []

    class StopError(Exception):
        pass

    class Experiment:
        def run(self):
            seen.append(torch.get_num_threads())
            raise StopError

    monkeypatch.setattr(benchmark, "_experiment", lambda *args: (Experiment(), False))
    before = torch.get_num_threads()
    try:
        for threads in (2, 1):
            with pytest.raises(StopError):
                train_and_evaluate("mappo", 0, BenchmarkSettings(torch_threads=threads),
                                   tmp_path / str(threads))
    finally:
        torch.set_num_threads(before)
    assert seen == [2, 1] and BenchmarkSettings().torch_threads == 1


def test_tiny_run_end_to_end(tmp_path, swarm_tasks):
    settings = BenchmarkSettings(algorithms=("mappo",), seeds=(0,), frames=600,
                                 frames_per_batch=600, n_envs=2, minibatch_size=300,
                                 epochs=1, scenarios=("single",), episodes=1,
                                 curve_points=1, checkpoint_every=1)
    results = run_benchmark(settings, tmp_path, progress=None)
    run = results["runs"]["mappo"][0]
    assert run["frames"] == 600 and [p["frames"] for p in run["curve"]] == [600]
    # the training episodes of the one batch are recorded at its end, not a batch later
    assert [p["frames"] for p in run["training_curve"]] == [600]
    assert len(run["scores"]["single"]["hole_seconds"]) == 1 and not run["resumed"]
    result = run_dir(tmp_path, "mappo", 0) / "result.json"
    assert result.is_file()
    result.unlink()  # as if interrupted after the last checkpoint: resume, same policy
    again = train_and_evaluate("mappo", 0, settings, tmp_path)
    assert again["resumed"] and again["scores"] == run["scores"]
    assert {p.name for p in write_report(results, tmp_path)} >= {"marl_eval.json", "report.md"}


def test_a_rerun_with_other_settings_is_refused_naming_them(tmp_path):
    """A run folder keeps the settings it was made with; other settings are refused before
    any work, naming the fields (issue: a 2400-frame run reported as 1200)."""
    first = BenchmarkSettings(algorithms=("mappo",), seeds=(0,), frames=2400)
    check_settings_key(run_dir(tmp_path, "mappo", 0), first.run_key())
    check_settings_key(run_dir(tmp_path, "mappo", 0), first.run_key())  # the same: fine
    other = BenchmarkSettings(algorithms=("mappo",), seeds=(0,), frames=1200,
                              frames_per_batch=1200)
    with pytest.raises(ValueError, match=r"frames 2400 \(now 1200\)"):
        run_benchmark(other, tmp_path, progress=None)
    # the settings that decide which runs to make are not part of a run's key
    more = BenchmarkSettings(algorithms=("mappo", "ippo"), seeds=(0, 1), frames=2400)
    assert more.run_key() == first.run_key()


def test_a_run_is_keyed_only_on_what_its_algorithm_reads(tmp_path):
    """Changing MASAC's recipe (its optimiser steps, its critic) leaves an IPPO run
    resumable, and a PPO field still refuses it; a run recorded with every algorithm's
    fields (before the per-algorithm key) still resumes."""
    tuned = BenchmarkSettings.tuned(algorithms=("ippo",), seeds=(0,))
    folder = run_dir(tmp_path, "ippo", 0)
    folder.mkdir(parents=True)
    (folder / "settings.json").write_text(json.dumps(tuned.run_key()))  # the old, full key
    fields = {**tuned.algorithm_fields,
              "masac": {**tuned.algorithm_fields["masac"], "share_param_critic": True}}
    masac_changed = dataclasses.replace(tuned, off_policy_steps=7, algorithm_fields=fields)
    check_run_key(folder, masac_changed, "ippo")
    assert "off_policy_steps" not in masac_changed.run_key("ippo")
    assert masac_changed.run_key("masac")["off_policy_steps"] == 7
    with pytest.raises(ValueError, match=r"epochs 8 \(now 4\)"):
        check_run_key(folder, dataclasses.replace(tuned, epochs=4), "ippo")
    ippo_changed = {**tuned.algorithm_fields,
                    "ippo": {**tuned.algorithm_fields["ippo"], "clip_epsilon": 0.1}}
    with pytest.raises(ValueError, match="algorithm_fields"):
        check_run_key(folder, dataclasses.replace(tuned, algorithm_fields=ippo_changed),
                      "ippo")


class _Saver:
    """The parts of a BenchMARL experiment its checkpointing touches."""

    def __init__(self, folder, keep=2):
        from collections import deque
        from types import SimpleNamespace

        self.folder_name, self.total_frames = folder, 0
        self._checkpointed_files = deque()
        self.config = SimpleNamespace(keep_checkpoints_num=keep)
        self.weights = torch.zeros(3)

    def state_dict(self):
        return {"weights": self.weights.clone(), "frames": self.total_frames}


torch = pytest.importorskip("torch")


def test_checkpoints_are_atomic_and_a_damaged_one_falls_back(tmp_path, monkeypatch):
    (tmp_path / "exp").mkdir()  # BenchMARL's experiment folder
    experiment = _Saver(tmp_path / "exp")
    make_checkpoints_atomic(experiment)
    for frames in (600, 1200, 1800):
        experiment.total_frames = frames
        experiment._save_experiment()
    files = sorted(p.name for p in (tmp_path / "exp" / "checkpoints").iterdir())
    assert files == ["checkpoint_1200.pt", "checkpoint_1800.pt"]  # the newest two
    # a kill inside torch.save: no partial checkpoint appears, the previous ones stay
    real_save = torch.save

    def killed(obj, path, *args, **kwargs):
        with open(path, "wb") as f:
            f.write(b"\x00" * 10)
        raise KeyboardInterrupt

    monkeypatch.setattr(torch, "save", killed)
    experiment.total_frames = 2400
    with pytest.raises(KeyboardInterrupt):
        experiment._save_experiment()
    monkeypatch.setattr(torch, "save", real_save)
    assert not (tmp_path / "exp" / "checkpoints" / "checkpoint_2400.pt").exists()
    assert latest_checkpoint(tmp_path).name == "checkpoint_1800.pt"
    # a damaged newest checkpoint (an older release's non-atomic write): the one before
    (tmp_path / "exp" / "checkpoints" / "checkpoint_1800.pt").write_bytes(b"truncated")
    heard = []
    assert latest_checkpoint(tmp_path, heard.append).name == "checkpoint_1200.pt"
    assert heard and "checkpoint_1800.pt" in heard[0]
    (tmp_path / "exp" / "checkpoints" / "checkpoint_1200.pt").write_bytes(b"")
    assert latest_checkpoint(tmp_path) is None  # nothing loads: the run starts again


def test_locked_specs_build_the_step_bookkeeping_once_and_collect_the_same_data(
        tmp_path, swarm_tasks):
    from swarm_env.benchmarking.marl import Stepper
    from swarm_env.benchmarking.marl_recipes import make_experiment

    settings = BenchmarkSettings.tuned(task="repair_three", algorithms=("ippo",), seeds=(0,),
                                       frames=1_200, frames_per_batch=600, n_envs=6,
                                       minibatch_size=200, epochs=1, curve_points=1,
                                       max_cycles=60).validate()
    batches = {}
    for locked in (True, False):
        experiment = make_experiment("tuned-ippo", settings, tmp_path / str(locked))
        env = experiment.collector.env
        assert env.is_spec_locked  # the benchmark's experiments come locked
        if not locked:
            env.set_spec_lock_(False)  # TorchRL's TransformedEnv as BenchMARL builds it
        assert (env._step_mdp is env._step_mdp) is locked  # built once, or at every step
        stepper = Stepper(experiment)
        batches[locked] = [stepper.collect() for _ in range(2)]
        stepper.close()
    assert all(b["next", "done"].any() for b in batches[True])  # episodes ended and reset
    for fast, slow in zip(batches[True], batches[False]):
        assert set(fast.keys(True, True)) == set(slow.keys(True, True))
        for key in fast.keys(True, True):
            assert torch.equal(fast[key], slow[key]), key


def test_no_progress_turns_benchmarls_iteration_bar_off_inside_the_run_only(
        monkeypatch, swarm_tasks):
    from benchmarl.experiment import experiment

    from swarm_env.training.benchmarl.experiments import progress_bar

    monkeypatch.setenv("TQDM_DISABLE", "1")  # what --no-progress set before: no effect
    assert not experiment.tqdm(total=2).disable
    with progress_bar(shown=False):
        assert experiment.tqdm(total=2).disable
    assert not experiment.tqdm(total=2).disable
    with progress_bar(shown=True):
        assert not experiment.tqdm(total=2).disable
