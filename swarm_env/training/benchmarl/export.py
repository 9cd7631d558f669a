"""A trained BenchMARL run as a self-contained model folder (what ``agents/models/`` ships).

:func:`export_model` copies a run's chosen checkpoint into a folder that
``Experiment.reload_from_file`` can rebuild on its own, moved anywhere::

    <dest>/config.pkl                       BenchMARL's pickled task, configs and seed
    <dest>/checkpoints/checkpoint_<frames>.pt   the experiment state (losses: actor, critic)
    <dest>/model.json                       what it is (MODEL_INFO_FIELDS)

The ``config.pkl`` is rewritten without what ties it to the run: the experiment config's
``save_folder`` and ``restore_file`` (absolute paths) become None and the callbacks (the
benchmark's curve callback, which writes into the run folder) are dropped; the checkpoint
is saved without replay buffers. ``model.json`` says the task, learners, team size, action
layer, algorithm, training seed and frames, and, when the run folder has them, the
benchmark settings it was trained with (``settings.json``: the recipe) and its validation
scores (``result.json``). ``agents/evaluate.py --model <dest>`` plays it
(:func:`swarm_env.policies.torchrl.load_benchmarl_policy` reloads it into a scratch folder,
writing nothing into ``dest``). The files are pickles: ship and load only your own.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
from pathlib import Path

from swarm_env.validation import read_json

CONFIG_PARTS = ("task", "task_config", "algorithm_config", "model_config", "seed",
                "experiment_config", "critic_model_config", "callbacks")
"""The objects BenchMARL pickles into ``config.pkl``, in order
(``Experiment._setup_name``; ``Experiment.reload_from_file`` reads them back)."""
MODEL_INFO = "model.json"
MODEL_INFO_FIELDS = ("format", "algorithm", "task", "learners", "team_size", "action_layer",
                     "layer_settings", "seed", "frames", "iterations", "checkpoint",
                     "exported_from", "recipe", "validation", "versions")
"""The keys of ``model.json`` (module docstring); ``recipe`` and ``validation`` are None
when the run folder does not hold them."""


def read_config(path: Path) -> dict:
    """The objects of a BenchMARL ``config.pkl`` by name (:data:`CONFIG_PARTS`). A pickle:
    only for files you trust."""
    with open(path, "rb") as f:
        return {name: pickle.load(f) for name in CONFIG_PARTS}


def write_config(path: Path, parts: dict) -> None:
    """Write ``parts`` (:data:`CONFIG_PARTS` by name) as BenchMARL's ``config.pkl``."""
    with open(path, "wb") as f:
        for name in CONFIG_PARTS:
            pickle.dump(parts[name], f)


def standalone_config(parts: dict) -> dict:
    """``parts`` of a run's ``config.pkl`` without its ties to the run: no save folder, no
    restore file, no callbacks (module docstring)."""
    import copy

    experiment = copy.copy(parts["experiment_config"])
    experiment.save_folder = None
    experiment.restore_file = None
    return {**parts, "experiment_config": experiment, "callbacks": []}


def _run_json(folder: Path, name: str) -> dict | None:
    """``folder/name`` as JSON, or None when absent or unreadable."""
    try:
        return read_json(folder / name, "run file")
    except ValueError:
        return None


def _benchmarl_name(config) -> str:
    """BenchMARL's name of the algorithm ``config`` builds (``ippo`` for ActiveIppo's)."""
    return next(c for c in config.associated_class().__mro__
                if c.__module__.startswith("benchmarl.")).__name__.lower()


def model_info(parts: dict, state: dict, checkpoint: str, run_folder: Path) -> dict:
    """The ``model.json`` of an export (:data:`MODEL_INFO_FIELDS`) from the config parts,
    the checkpoint's state dict, its path inside the export and the run folder."""
    from importlib import metadata

    env = dict(parts["task_config"].get("env", {}))
    result = _run_json(run_folder, "result.json") or {}
    return {
        "format": "benchmarl",
        "algorithm": _benchmarl_name(parts["algorithm_config"]),
        "task": f"swarm/{parts['task'].name.lower()}",
        "learners": env.get("learners", "uav"), "team_size": env.get("team_size"),
        "action_layer": env.get("action_layer", "raw"),
        "layer_settings": env.get("layer_settings"),
        "seed": int(parts["seed"]), "frames": int(state["state"]["total_frames"]),
        "iterations": int(state["state"]["n_iters_performed"]), "checkpoint": checkpoint,
        "exported_from": run_folder.name,
        "recipe": _run_json(run_folder, "settings.json"),
        "validation": result.get("validation"),
        "versions": {name: metadata.version(name) for name in ("benchmarl", "torchrl",
                                                                 "torch", "swarm-env")},
    }


def export_model(run_folder: str | Path, dest: str | Path) -> Path:
    """Export a trained run into the self-contained model folder ``dest`` (module
    docstring); returns ``dest``.

    ``run_folder``: a benchmark run folder (``OUT/runs/<algorithm>_seed<k>``), an
    experiment folder or a ``checkpoint_*.pt`` file: a folder exports its newest checkpoint
    that loads, a file that one. ``dest`` must not exist (FileExistsError); the folder is
    written beside it and renamed into place, so it is whole or absent.
    """
    import torch

    from swarm_env.policies.torchrl import benchmarl_checkpoint

    dest = Path(dest)
    if dest.exists():
        raise FileExistsError(f"{dest} exists; export into a new folder")
    source = benchmarl_checkpoint(run_folder)
    experiment_folder = source.parent.parent
    run = Path(run_folder) if Path(run_folder).is_dir() else experiment_folder.parent
    if not (run / "settings.json").is_file() and (experiment_folder.parent /
                                                  "settings.json").is_file():
        run = experiment_folder.parent  # an experiment folder inside a run folder
    parts = read_config(experiment_folder / "config.pkl")
    state = torch.load(source, map_location="cpu", weights_only=False)
    state = {k: (None if k.startswith("buffer_") else v) for k, v in state.items()}
    checkpoint = f"checkpoints/{source.name}"
    dest.parent.mkdir(parents=True, exist_ok=True)
    scratch = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(scratch, ignore_errors=True)
    try:
        (scratch / "checkpoints").mkdir(parents=True)
        write_config(scratch / "config.pkl", standalone_config(parts))
        torch.save(state, scratch / checkpoint)
        info = model_info(parts, state, checkpoint, run)
        (scratch / MODEL_INFO).write_text(json.dumps(info, indent=1) + "\n")
        os.replace(scratch, dest)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return dest


def read_model_info(folder: str | Path) -> dict:
    """The ``model.json`` of an exported model folder; FileNotFoundError when absent,
    ValueError naming it when unreadable (:func:`~swarm_env.validation.read_json`)."""
    path = Path(folder) / MODEL_INFO
    if not path.is_file():
        raise FileNotFoundError(f"no {MODEL_INFO} in {folder}: not an exported model")
    return read_json(path, "exported model's info")


__all__ = ["CONFIG_PARTS", "MODEL_INFO", "MODEL_INFO_FIELDS", "export_model", "model_info",
           "read_config", "read_model_info", "standalone_config", "write_config"]
