"""Every saved learned policy by its format: the one place that tells a model file or folder
apart and loads it as a swarm policy.

``MODEL_FORMATS`` maps a format name to a :class:`ModelFormat`: a ``detect(path)``
function that looks at the files alone (no learning library imported, nothing loaded)
and a ``load(path, algo)`` that builds the policy. The formats:

- ``sb3``: a Stable-Baselines3 ``.zip`` (``agents/train_ppo.py``; the name without
  ``.zip`` works too, as in SB3), played by :class:`~swarm_env.policies.sb3.SB3Policy`
  with ``algo``;
- ``benchmarl``: a BenchMARL checkpoint ``checkpoint_<frames>.pt`` with its experiment's
  ``config.pkl`` two folders up, or a folder holding such checkpoints (an exported model of
  :func:`swarm_env.training.benchmarl.export.export_model` in ``agents/models/``, an
  experiment folder, a run folder of ``agents/marl_benchmark.py``: the newest checkpoint
  that loads), played by :func:`~swarm_env.policies.torchrl.load_benchmarl_policy`;
- ``rllib``: an RLlib checkpoint folder of ``agents/train_rllib.py`` (or its RLModule
  folder), played by :func:`~swarm_env.policies.rllib.load_policy`.

:func:`model_format` finds the format of a path (the first whose ``detect`` accepts it) or
raises ValueError saying what each format looks like; :func:`load_model` loads it. The
policy registry's method of each format name (``sb3``, ``benchmarl``, ``rllib``) loads
its ``model`` through here, so ``agents/evaluate.py --model PATH`` and
``baselines/compare.py --model PATH`` take any of them. Adding a format is one entry.

Every one of these formats holds **pickles**: loading a model can run arbitrary code.
Load only models from sources you trust.
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class ModelFormat:
    """One saved-policy format: ``detect(path) -> bool`` from the files alone,
    ``load(path, algo) -> policy``, and ``looks_like``, what its files are (for errors)."""

    detect: Callable[[Path], bool]
    load: Callable[[Path, str], object]
    looks_like: str


def _sb3_file(path: Path) -> Path | None:
    """``path`` or ``path.zip`` if it is a zip archive with SB3's ``data`` member."""
    for candidate in (path, path.with_name(path.name + ".zip")):
        if candidate.is_file() and zipfile.is_zipfile(candidate):
            try:
                with zipfile.ZipFile(candidate) as archive:
                    if "data" in archive.namelist():
                        return candidate
            except (OSError, zipfile.BadZipFile):
                return None
    return None


def _load_sb3(path: Path, algo: str):
    from swarm_env.policies.sb3 import SB3Policy

    return SB3Policy(_sb3_file(path) or path, algo)


def _is_benchmarl(path: Path) -> bool:
    """A ``checkpoint_*.pt`` file with ``config.pkl`` two folders up, or a folder with
    such files in ``checkpoints/`` or ``*/checkpoints/``."""
    if path.is_file():
        return path.match("checkpoint_*.pt") and (path.parent.parent / "config.pkl").is_file()
    return path.is_dir() and any(
        (f.parent.parent / "config.pkl").is_file()
        for pattern in ("checkpoints/checkpoint_*.pt", "*/checkpoints/checkpoint_*.pt")
        for f in path.glob(pattern))


def _load_benchmarl(path: Path, algo: str):
    from swarm_env.policies.torchrl import load_benchmarl_policy

    return load_benchmarl_policy(path)


RLLIB_MODULE = Path("learner_group", "learner", "rl_module")
"""Where an RLlib algorithm checkpoint keeps its RLModules (one folder per policy)."""


def _is_rllib(path: Path) -> bool:
    """An RLlib algorithm checkpoint folder (``rllib_checkpoint.json`` or
    ``learner_group/learner/rl_module/``), or an RLModule folder (``metadata.json`` and
    ``class_and_ctor_args.pkl``)."""
    if not path.is_dir():
        return False
    return (path / "rllib_checkpoint.json").is_file() or (path / RLLIB_MODULE).is_dir() or \
        ((path / "metadata.json").is_file() and (path / "class_and_ctor_args.pkl").is_file())


def _load_rllib(path: Path, algo: str):
    from swarm_env.policies.rllib import load_policy

    return load_policy(path)


MODEL_FORMATS: dict[str, ModelFormat] = {
    "sb3": ModelFormat(lambda p: _sb3_file(p) is not None, _load_sb3,
                       "an SB3 .zip with a 'data' member"),
    "benchmarl": ModelFormat(_is_benchmarl, _load_benchmarl,
                             "a BenchMARL checkpoint_*.pt with config.pkl two folders up, or "
                             "a folder holding one (exported model, experiment or run)"),
    "rllib": ModelFormat(_is_rllib, _load_rllib,
                         "an RLlib checkpoint folder (rllib_checkpoint.json or "
                         f"{RLLIB_MODULE.as_posix()}/)"),
}
"""Format name -> :class:`ModelFormat`, in the order :func:`model_format` tries them."""


def model_format(path: str | Path) -> str:
    """The name of the format of the model at ``path`` (the first of ``MODEL_FORMATS``
    whose ``detect`` accepts it); ValueError saying what was found and what each format
    looks like when none does."""
    path = Path(path).expanduser()
    for name, fmt in MODEL_FORMATS.items():
        if fmt.detect(path):
            return name
    exists = path.exists() or path.with_name(path.name + ".zip").exists()
    found = ("a folder" if path.is_dir() else "a file") if exists else "no file or folder"
    expected = "; ".join(f"{name}: {fmt.looks_like}" for name, fmt in MODEL_FORMATS.items())
    raise ValueError(f"{found} there, not a model this project can load ({expected})")


def load_model(path: str | Path, algo: str = "PPO", kind: str | None = None):
    """The swarm policy of the model at ``path`` (format ``kind``, or the one
    :func:`model_format` detects); ``algo``: the SB3 algorithm (other formats ignore it).
    Pickles: load only trusted models."""
    path = Path(path).expanduser()
    kind = model_format(path) if kind is None else kind
    if kind not in MODEL_FORMATS:
        raise ValueError(f"unknown model format {kind!r}; choose from "
                         f"{', '.join(MODEL_FORMATS)}")
    return MODEL_FORMATS[kind].load(path, algo)


__all__ = ["MODEL_FORMATS", "RLLIB_MODULE", "ModelFormat", "load_model", "model_format"]
