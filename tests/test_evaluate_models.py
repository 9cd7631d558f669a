"""One evaluation CLI for any learned policy (agents/evaluate.py --model): each format told
apart from its files, a path that is none of them refused in one line, and a BenchMARL run
exported into a self-contained model folder that plays, moved and read-only, exactly as the
run's final evaluation did (a tiny IPPO training on swarm/repair_one; marl extra)."""

import json
import os
import shutil
import stat
from pathlib import Path

import pytest
from conftest import ROOT, load_script

from swarm_env.policies.models import MODEL_FORMATS, model_format

cli = load_script("agents/evaluate.py")
SHIPPED_SB3 = ROOT / "agents" / "models" / "ppo_repair.zip"


def _fake_benchmarl(folder: Path, frames=(600, 1200)) -> Path:
    """An experiment folder's files as BenchMARL lays them out (contents not loadable)."""
    (folder / "checkpoints").mkdir(parents=True)
    (folder / "config.pkl").write_bytes(b"not read by detection")
    for f in frames:
        (folder / "checkpoints" / f"checkpoint_{f}.pt").write_bytes(b"x")
    return folder


def test_each_format_is_told_apart_from_its_files(tmp_path):
    assert model_format(SHIPPED_SB3) == "sb3"
    assert model_format(SHIPPED_SB3.with_suffix("")) == "sb3"  # SB3 adds .zip itself
    experiment = _fake_benchmarl(tmp_path / "run" / "ippo_repair_one_mlp__x")
    for path in (experiment / "checkpoints" / "checkpoint_600.pt", experiment,
                 experiment.parent):
        assert model_format(path) == "benchmarl", path
    rllib = tmp_path / "rllib" / "iteration_000001"
    (rllib / "learner_group" / "learner" / "rl_module" / "shared").mkdir(parents=True)
    assert model_format(rllib) == "rllib"
    module = rllib / "learner_group" / "learner" / "rl_module" / "shared"
    (module / "metadata.json").write_text("{}")
    (module / "class_and_ctor_args.pkl").write_bytes(b"x")
    assert model_format(module) == "rllib"
    assert list(MODEL_FORMATS) == ["sb3", "benchmarl", "rllib"]


def _text_zip(folder: Path) -> Path:
    (folder / "notes.zip").write_text("not a zip")
    return folder / "notes.zip"


def _empty_folder(folder: Path) -> Path:
    (folder / "empty").mkdir()
    return folder / "empty"


def _lone_checkpoint(folder: Path) -> Path:
    """A checkpoint without its config.pkl two folders up: it cannot be rebuilt."""
    (folder / "c").mkdir()
    (folder / "c" / "checkpoint_5.pt").write_bytes(b"x")
    return folder / "c" / "checkpoint_5.pt"


@pytest.mark.parametrize("make, found", [
    (lambda p: p / "missing.zip", "no file or folder there"),
    (_text_zip, "a file there"), (_empty_folder, "a folder there"),
    (_lone_checkpoint, "a file there"),
])
def test_a_path_that_is_no_model_is_one_line_and_exit_2(make, found, tmp_path, capsys):
    path = make(tmp_path)
    with pytest.raises(SystemExit) as exc:
        cli.main(["--model", str(path), "--episodes", "1", "--no-progress"])
    assert exc.value.code == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.split(": error: ", 1)[1].startswith(f"--model {path}: {found}")
    for name in MODEL_FORMATS:  # says what each format looks like
        assert f"{name}:" in line


def test_help_warns_that_models_are_pickles(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    assert "pickles" in capsys.readouterr().out


# ------------------------------------------------------------------ a trained BenchMARL run
@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    """A 1,200-frame IPPO run on swarm/repair_one (two checkpoints, 600 and 1,200 frames),
    scored on seed 10000 of 'single' by the benchmark: its run folder and result."""
    pytest.importorskip("benchmarl")
    import swarm_env.benchmarl  # noqa: F401  (registers the swarm tasks)
    from swarm_env.training.benchmarl.benchmark import (
        BenchmarkSettings,
        run_dir,
        train_and_evaluate,
    )

    out = tmp_path_factory.mktemp("marl")
    settings = BenchmarkSettings.tuned(
        task="repair_one", algorithms=("ippo",), seeds=(0,), frames=1200, frames_per_batch=600,
        n_envs=4, minibatch_size=300, epochs=1, scenarios=("single",), episodes=1,
        curve_points=1, validation_episodes=1, checkpoint_every=1).validate()
    result = train_and_evaluate("ippo", 0, settings, out)
    return run_dir(out, "ippo", 0), result


def _weights(policy):
    import torch
    return torch.nn.utils.parameters_to_vector(policy.module.parameters()).detach()


def test_export_ships_the_newest_checkpoint_with_what_it_is(trained_run, tmp_path):
    from swarm_env.policies.torchrl import checkpoints, load_benchmarl_policy
    from swarm_env.training.benchmarl.export import (
        MODEL_INFO_FIELDS,
        export_model,
        read_model_info,
    )

    run, _ = trained_run
    dest = export_model(run, tmp_path / "ippo_repair_one")
    info = read_model_info(dest)
    assert tuple(info) == MODEL_INFO_FIELDS
    assert {k: info[k] for k in ("format", "algorithm", "task", "learners", "team_size",
                                 "seed", "frames", "checkpoint")} == {
        "format": "benchmarl", "algorithm": "ippo", "task": "swarm/repair_one",
        "learners": "repair", "team_size": 1, "seed": 0, "frames": 1200,
        "checkpoint": "checkpoints/checkpoint_1200.pt"}
    assert info["recipe"]["task"] == "repair_one" and info["recipe"]["lr"] == 3e-4
    assert set(info["validation"]) == {"single"}
    # Nothing in the folder names the run's (absolute) folder.
    for f in dest.rglob("*"):
        if f.is_file():
            assert str(run).encode() not in f.read_bytes(), f
    newest, older = checkpoints(run)
    exported = _weights(load_benchmarl_policy(dest))
    assert exported.equal(_weights(load_benchmarl_policy(newest)))
    assert not exported.equal(_weights(load_benchmarl_policy(older)))  # training moved it
    with pytest.raises(FileExistsError, match="exists"):
        export_model(run, dest)


def test_an_exported_model_moved_and_read_only_plays_as_the_run_did(trained_run, tmp_path,
                                                                     capsys):
    from swarm_env.training.benchmarl.export import export_model

    run, result = trained_run
    exported = export_model(run, tmp_path / "export" / "model")
    moved = tmp_path / "elsewhere" / "ippo_one"
    moved.parent.mkdir()
    shutil.move(exported, moved)
    shutil.rmtree(tmp_path / "export")
    files = {f: f.read_bytes() for f in moved.rglob("*") if f.is_file()}
    for f in [moved, *moved.rglob("*")]:
        f.chmod(f.stat().st_mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))
    report_path = tmp_path / "eval.json"
    try:
        cli.main(["--model", str(moved), "--episodes", "1", "--scenarios", "single",
                  "--methods", "no-repair", "--json", str(report_path), "--no-progress"])
    finally:
        for f in [moved, *moved.rglob("*")]:
            f.chmod(f.stat().st_mode | stat.S_IWUSR)
    out = capsys.readouterr().out
    rows = [line.split()[1] for line in out.splitlines() if line.startswith("single")]
    assert rows == ["benchmarl", "no-repair"]
    for title in ("coverage", "hole-seconds", "reconf. time (s)", "collisions"):
        assert title in out
    report = json.loads(report_path.read_text())
    (mine,) = [e for e in report["episodes"] if e["method"] == "benchmarl"]
    # The same policy on the same seed: the benchmark's own final score, to the bit.
    assert mine["seed"] == 10000
    assert mine["hole_seconds"] == result["scores"]["single"]["hole_seconds"][0]
    assert {f: f.read_bytes() for f in moved.rglob("*") if f.is_file()} == files


def test_a_run_folder_plays_its_newest_checkpoint_that_loads(trained_run, tmp_path):
    from swarm_env.policies.torchrl import benchmarl_checkpoint, checkpoints

    run = shutil.copytree(trained_run[0], tmp_path / "run")
    newest, older = checkpoints(run)
    assert benchmarl_checkpoint(run) == newest
    newest.write_bytes(newest.read_bytes()[:100])  # a kill during the write
    assert benchmarl_checkpoint(run) == older
    assert model_format(run) == "benchmarl"
    assert os.path.getsize(newest) == 100
