"""The files of one benchmark run: its folder, its settings key, checkpoints that survive a
kill, and what BenchMARL's csv logs say about it.

A run lives in ``OUT/runs/<algorithm>_seed<k>/``: ``settings.json`` (the settings it was
started with, the key every later use is checked against), BenchMARL's experiment folder
with its ``checkpoints/``, the curve files and, once finished, ``result.json``.

Checkpoints. BenchMARL writes ``checkpoint_<frames>.pt`` with ``torch.save`` straight into
place and deletes the previous one first; a kill during the write leaves a truncated file
and nothing else. :func:`make_checkpoints_atomic` makes an experiment write each checkpoint
to a temporary file and rename it into place (a file is whole or absent), keeping the
previous one until the new one is there. :func:`latest_checkpoint` returns the newest
checkpoint that loads, falling back to older ones, so a rerun resumes from the last good
state; a run with none left restarts from scratch.
"""

from __future__ import annotations

import glob
import json
import os
import types
from collections.abc import Callable
from pathlib import Path


def run_dir(out: str | Path, algorithm: str, seed: int) -> Path:
    """The folder of one run."""
    return Path(out) / "runs" / f"{algorithm}_seed{int(seed)}"


def write_json(path: Path, data) -> None:
    """Write ``data`` to ``path`` atomically (a finished file or none)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


OFF_POLICY = ("masac",)
BATCH_FIELDS = {"on": ("minibatch_size", "epochs", "lmbda"),
                "off": ("off_policy_steps", "off_policy_batch", "off_policy_memory")}
"""The benchmark settings only on-policy (PPO) or only off-policy (MASAC) algorithms read."""


def algorithm_key(key: dict, algorithm: str) -> dict:
    """A run key without what ``algorithm`` does not read: the other family's batch
    settings (:data:`BATCH_FIELDS`) and the other algorithms' config fields, so that a
    change to MASAC's recipe leaves the PPO runs resumable, and the other way round."""
    drop = BATCH_FIELDS["on" if algorithm in OFF_POLICY else "off"]
    out = {k: v for k, v in key.items() if k not in drop}
    if isinstance(out.get("algorithm_fields"), dict):
        out["algorithm_fields"] = {k: v for k, v in out["algorithm_fields"].items()
                                   if k == algorithm}
    return out


def check_settings_key(folder: Path, key: dict, defaults: dict | None = None,
                       project: Callable[[dict], dict] | None = None) -> None:
    """Record ``key`` (the settings a run depends on) in ``folder``, or check that a run
    already there was made with it: ValueError naming the fields that differ (a field the
    record lacks counts as ``defaults[field]``: the run predates it; ``project`` maps the
    record to the fields ``key`` holds, e.g. those of one algorithm)."""
    path = folder / "settings.json"
    if not path.is_file():
        write_json(path, key)
        return
    try:
        found = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path} is unreadable ({exc}); remove the run folder {folder} to "
                         "start it again") from exc
    defaults = defaults or {}
    if project is not None:
        found = project(found)
    differ = sorted(k for k in {*key, *found} if key.get(k) != found.get(k, defaults.get(k)))
    if differ:
        detail = ", ".join(f"{k} {found.get(k)!r} (now {key.get(k)!r})" for k in differ[:4])
        raise ValueError(f"the run in {folder} was made with other settings: {detail}; use "
                         "another --out, or remove that run folder to redo it")


def _atomic_save(self) -> None:
    """``Experiment._save_experiment`` with a temporary file renamed into place, deleting
    the oldest checkpoint only once the new one is complete."""
    import torch

    folder = self.folder_name / "checkpoints"
    folder.mkdir(parents=False, exist_ok=True)
    final = folder / f"checkpoint_{self.total_frames}.pt"
    tmp = final.with_suffix(".pt.tmp")
    torch.save(self.state_dict(), tmp)
    os.replace(tmp, final)
    self._checkpointed_files.append(final)
    keep = self.config.keep_checkpoints_num
    while keep is not None and len(self._checkpointed_files) > keep:
        self._checkpointed_files.popleft().unlink(missing_ok=True)


def make_checkpoints_atomic(experiment) -> None:
    """Make ``experiment`` (a BenchMARL ``Experiment``) write its checkpoints atomically
    (module docstring)."""
    experiment._save_experiment = types.MethodType(_atomic_save, experiment)


def checkpoints(folder: Path) -> list[Path]:
    """The BenchMARL checkpoints under ``folder``, newest first
    (:func:`swarm_env.policies.torchrl.checkpoints`)."""
    from swarm_env.policies.torchrl import checkpoints as found

    return found(folder)


def latest_checkpoint(folder: Path, notify=None) -> Path | None:
    """The newest checkpoint under ``folder`` that loads (``notify(message)`` hears about
    each one skipped), or None (:func:`swarm_env.policies.torchrl.latest_checkpoint`)."""
    from swarm_env.policies.torchrl import latest_checkpoint as newest

    return newest(folder, notify)


def _csv_rows(pattern: str) -> dict[int, float]:
    """step -> value of BenchMARL's csv scalars matching ``pattern`` (a resumed run rewrites
    its steps: the last value wins)."""
    rows: dict[int, float] = {}
    for f in glob.glob(pattern):
        for line in Path(f).read_text().splitlines():
            step, _, value = line.partition(",")
            try:
                rows[int(float(step))] = float(value)
            except ValueError:
                continue
    return rows


def timers(folder: Path) -> dict:
    """Sums of BenchMARL's csv timers (collection, training, iteration) of the run."""
    return {name: sum(_csv_rows(str(folder / "*" / "*" / "scalars" /
                                    f"timers_{name}.csv")).values())
            for name in ("collection_time", "training_time", "iteration_time")}


def training_returns(folder: Path, group: str) -> list[float]:
    """BenchMARL's mean training episode return of each iteration of the run (its csv log
    ``collection/<group>/reward/episode_reward_mean``), in order."""
    rows = _csv_rows(str(folder / "*" / "*" / "scalars" /
                         f"collection_{group}_reward_episode_reward_mean.csv"))
    return [rows[k] for k in sorted(rows)]


__all__ = ["BATCH_FIELDS", "OFF_POLICY", "algorithm_key", "check_settings_key", "checkpoints",
           "latest_checkpoint", "make_checkpoints_atomic", "run_dir", "timers", "training_returns",
           "write_json"]
