"""The MARL benchmark: BenchMARL's MAPPO, IPPO and MASAC x training seeds, each run
evaluated on the held-out seeds of the strike suite next to CCC, no-repair and scripted.

One *run* is one algorithm trained with one seed for ``frames`` env steps (BenchMARL counts
a step of a batch of swarms as one frame per swarm: one step of every one of its agents, 36
UAVs or K repair roles) on a task of :mod:`swarm_env.training.benchmarl.tasks` (``train``:
the SB3 training distribution; ``repair_*``: the repair ladder). Every ``frames /
curve_points`` frames a callback evaluates the current policy on ``curve_episodes`` seeds
per scenario from ``curve_seed`` (the sample-efficiency curve; the tuned recipe puts them on
the validation seeds 20000+), and records the training episodes that finished (their
hole-seconds under the stochastic training policy); at the end the final policy is scored on
``validation_episodes`` validation seeds per scenario (the one score model selection may
use) and on ``episodes`` held-out seeds (``EVAL_SEEDS``, from 10000) of every scenario of
``scenarios``, through :func:`swarm_env.evaluation.runner.evaluate`, the loop every other
policy of the project is scored with. The reference policies are evaluated once on the same
seeds. :meth:`BenchmarkSettings.tuned` is the repair ladder's recipe
(:mod:`~swarm_env.training.benchmarl.recipe`); the class defaults are the first round's
settings on ``swarm/train`` (docs/benchmark.md), kept so its numbers reproduce.

Resumable (:mod:`~swarm_env.training.benchmarl.runs`): each run lives in
``out/runs/<algorithm>_seed<k>/``, keyed on the settings it was started with (a rerun with
other settings is refused, naming them); a finished run leaves ``result.json`` there and
is skipped when the benchmark is started again; an interrupted run restarts from its last
checkpoint that loads (written atomically, the previous one kept; the replay buffer of
MASAC is not checkpointed, so a resumed MASAC run refills it). The references are cached in
``out/references.json``.

Per-episode metrics (``METRICS``): ``hole_seconds`` (slot-seconds of coverage holes from the
first strike on, lower is better), ``restored_fraction`` (strikes restored by the end /
strikes) and ``collision_events``: the env's episode metrics, as in ``agents/evaluate.py``.
:mod:`swarm_env.training.benchmarl.report` turns the runs into the marl-eval JSON, the
tables and the plots.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from swarm_env.config import EnvConfig, make_config
from swarm_env.envs.layers.registry import DEFAULT_ACTION_LAYER, layer_settings
from swarm_env.scenarios import EVAL_SEEDS, SUITE, VALIDATION_SEEDS, get_scenario
from swarm_env.training.benchmarl.experiments import lock_env_specs
from swarm_env.training.benchmarl.models import MODELS, model_config
from swarm_env.training.benchmarl.recipe import tuned_settings
from swarm_env.training.benchmarl.runs import (
    algorithm_key,
    check_settings_key,
    latest_checkpoint,
    make_checkpoints_atomic,
    run_dir,
    timers,
    training_returns,
    write_json,
)
from swarm_env.training.benchmarl.scoring import (
    METRICS,
    REFERENCES,
    episode_scores,
    make_actor_policy,
    reference_scores,
    suite_scores,
)
from swarm_env.training.benchmarl.tasks import MARL_EXTRA, REPAIR_TASK_NAMES, TASKS, get_task

ALGORITHMS = ("mappo", "ippo", "masac")
DEFAULT_SEEDS = (0, 1, 2, 3, 4)

try:  # the curve callback subclasses BenchMARL's; without the extra nothing can train
    from benchmarl.experiment.callback import Callback as _Callback
except ImportError:  # pragma: no cover - the marl extra is missing
    _Callback = object


@dataclass
class BenchmarkSettings:
    """What the benchmark runs (module doc); every field is checked by :meth:`validate`."""

    algorithms: tuple = ALGORITHMS
    seeds: tuple = DEFAULT_SEEDS
    frames: int = 48_000  # env steps (frames) per run: 20 batches
    scenarios: tuple = SUITE
    episodes: int = 5  # held-out seeds per scenario for the final evaluation
    eval_seed: int = EVAL_SEEDS[0]
    curve_points: int = 4  # evaluations during training (the last one at `frames`)
    curve_episodes: int = 1  # seeds per scenario at each curve point
    curve_seed: int = EVAL_SEEDS[0]  # first seed of the curve points (tuned: validation)
    validation_episodes: int = 0  # validation seeds per scenario scoring the final policy
    task: str = "train"
    n_envs: int = 8  # swarms collected side by side
    frames_per_batch: int = 2_400  # frames per BenchMARL iteration
    minibatch_size: int = 600  # on-policy minibatch (frames)
    epochs: int = 4  # on-policy passes over each batch
    off_policy_steps: int = 24  # MASAC optimizer steps per batch
    off_policy_batch: int = 128  # MASAC frames per optimizer step
    off_policy_memory: int = 12_000  # MASAC replay buffer (frames)
    lr: float = 3e-4
    gamma: float = 0.99  # discount (BenchMARL's default)
    lmbda: float | None = None  # PPO's GAE lambda; None: BenchMARL's yaml (0.9)
    hidden: tuple = (64, 64)  # MLP cells of actors and critics
    checkpoint_every: int = 2  # batches between BenchMARL checkpoints
    max_cycles: int | None = None  # training episode length (steps); None: the task's
    action_layer: str = DEFAULT_ACTION_LAYER  # the SB3 training default (envs.layers)
    layer_settings: dict = field(default_factory=dict)  # the layer's settings fields
    rows: int = EnvConfig.rows  # the formation grid trained and evaluated on
    cols: int = EnvConfig.cols
    task_config: dict = field(default_factory=dict)  # extra task / env arguments
    algorithm_fields: dict = field(default_factory=dict)  # algorithm -> its config fields
    model: str = "mlp"  # actors' and critics' network: a name of MODELS
    references: tuple = REFERENCES  # the reference policies scored beside the runs
    torch_threads: int = 1  # torch's threads while training (the runs' bits depend on it)

    def validate(self) -> BenchmarkSettings:
        """Raise ValueError naming the first bad field; return self."""
        for name in self.algorithms:
            if name not in ALGORITHMS:
                raise ValueError(f"unknown algorithm {name!r}; choose from "
                                 f"{', '.join(ALGORITHMS)}")
        for name in self.scenarios:
            get_scenario(name)
        if self.model not in MODELS:
            raise ValueError(f"unknown model {self.model!r}; choose from {', '.join(MODELS)}")
        from swarm_env.policies.registry import POLICIES
        for name in self.references:
            if name not in POLICIES:
                raise ValueError(f"unknown reference {name!r}; choose from "
                                 f"{', '.join(POLICIES)}")
        if self.task not in TASKS:
            raise ValueError(f"unknown task {self.task!r}; choose from {', '.join(TASKS)}")
        if not self.algorithms or not self.seeds or not self.scenarios:
            raise ValueError("algorithms, seeds and scenarios must not be empty")
        for name in ("frames", "episodes", "curve_points", "curve_episodes", "n_envs", "rows",
                     "cols", "frames_per_batch", "minibatch_size", "epochs",
                     "off_policy_steps", "off_policy_batch", "off_policy_memory",
                     "checkpoint_every", "validation_episodes", "torch_threads"):
            value = getattr(self, name)
            low = 0 if name == "validation_episodes" else 1
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or \
                    value < low:
                raise ValueError(f"{name} must be an integer >= {low} (got {value!r})")
        if self.frames_per_batch % self.n_envs:
            raise ValueError(f"frames_per_batch ({self.frames_per_batch}) must be a multiple "
                             f"of n_envs ({self.n_envs})")
        if self.frames % self.frames_per_batch:
            raise ValueError(f"frames ({self.frames}) must be a multiple of frames_per_batch "
                             f"({self.frames_per_batch})")
        if self.minibatch_size > self.frames_per_batch:
            raise ValueError(f"minibatch_size ({self.minibatch_size}) must be <= "
                             f"frames_per_batch ({self.frames_per_batch})")
        layer_settings(self.action_layer, self.layer_settings, owner="BenchmarkSettings")
        make_config(**self.grid())  # a grid the env cannot fly raises, naming the field
        if not (isinstance(self.lr, float) and math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"lr must be a number > 0 (got {self.lr!r})")
        for name, value in (("gamma", self.gamma), ("lmbda", self.lmbda)):
            if value is not None and not (isinstance(value, float) and 0.0 < value <= 1.0):
                raise ValueError(f"{name} must be a number in (0, 1] (got {value!r})")
        for name, fields in self.algorithm_fields.items():
            if name not in ALGORITHMS or not isinstance(fields, dict):
                raise ValueError(f"algorithm_fields: {name!r} must be one of "
                                 f"{', '.join(ALGORITHMS)} with a dict of config fields")
        if len({int(s) for s in self.seeds}) != len(self.seeds) or \
                any(int(s) < 0 for s in self.seeds):
            raise ValueError(f"seeds must be distinct integers >= 0 (got {self.seeds!r})")
        return self

    @classmethod
    def tuned(cls, task: str = "repair_suite", **overrides) -> BenchmarkSettings:
        """The repair ladder's tuned recipe (:func:`~swarm_env.training.benchmarl.recipe.
        tuned_settings`) on ``task``; ``overrides`` win."""
        return cls(**{**tuned_settings(task), **overrides})

    def run_key(self, algorithm: str | None = None) -> dict:
        """The settings a run's content depends on (all but which runs to make); with
        ``algorithm``, only those that algorithm reads (:func:`algorithm_key`)."""
        data = self.to_json()
        key = {k: v for k, v in data.items() if k not in ("algorithms", "seeds", "references")}
        return key if algorithm is None else algorithm_key(key, algorithm)

    @property
    def batches(self) -> int:
        """BenchMARL iterations per run."""
        return self.frames // self.frames_per_batch

    def curve_frames(self) -> list[int]:
        """The frame counts at which the curve is evaluated (multiples of a batch)."""
        points = min(self.curve_points, self.batches)
        return sorted({int(round(self.batches * (k + 1) / points)) * self.frames_per_batch
                       for k in range(points)})

    def grid(self) -> dict:
        """``{"rows": ..., "cols": ...}``: the env arguments of the formation grid."""
        return {"rows": int(self.rows), "cols": int(self.cols)}

    def eval_seeds(self) -> list[int]:
        """The held-out seeds of the final evaluation."""
        return [self.eval_seed + k for k in range(self.episodes)]

    def curve_seeds(self) -> list[int]:
        """The seeds of every curve point."""
        return [self.curve_seed + k for k in range(self.curve_episodes)]

    def validation_seeds(self) -> list[int]:
        """The validation seeds scoring the final policy (model selection)."""
        return list(VALIDATION_SEEDS[:self.validation_episodes])

    def to_json(self) -> dict:
        """The settings as JSON-friendly data."""
        data = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in data.items()}


def check_run_key(folder: Path, settings: BenchmarkSettings, algorithm: str) -> None:
    """:func:`~swarm_env.training.benchmarl.runs.check_settings_key` of one run of
    ``algorithm``: both its key and the recorded one seen through :func:`algorithm_key`."""
    check_settings_key(folder, settings.run_key(algorithm), SETTINGS_DEFAULTS,
                       project=lambda key: algorithm_key(key, algorithm))


SETTINGS_DEFAULTS = {f.name: f.default for f in dataclasses.fields(BenchmarkSettings)
                     if f.default is not dataclasses.MISSING}
"""The fields' defaults: a run recorded before a field existed was made with its default."""


# ------------------------------------------------------------------ BenchMARL objects
def algorithm_config(name: str, settings: BenchmarkSettings | None = None):
    """BenchMARL's config of ``name`` (``mappo``, ``ippo``: ActiveIppo's, ``masac``) from its
    yaml, with ``settings.algorithm_fields[name]`` and ``settings.lmbda`` (PPO) when set."""
    from benchmarl.algorithms import MappoConfig, MasacConfig

    from swarm_env.training.benchmarl.algorithms import ActiveIppoConfig

    configs = {"mappo": MappoConfig, "ippo": ActiveIppoConfig, "masac": MasacConfig}
    if name not in configs:
        raise ValueError(f"unknown algorithm {name!r}; choose from {', '.join(ALGORITHMS)}")
    config = configs[name].get_from_yaml()
    for key, value in (settings.algorithm_fields.get(name, {}) if settings else {}).items():
        if not hasattr(config, key):
            raise ValueError(f"algorithm_fields[{name!r}]: {type(config).__name__} has no "
                             f"field {key!r}")
        setattr(config, key, value)
    if settings is not None and settings.lmbda is not None and hasattr(config, "lmbda"):
        config.lmbda = settings.lmbda
    return config


def experiment_config(settings: BenchmarkSettings, folder: str | Path):
    """BenchMARL's ExperimentConfig of one run: the budget, batch sizes and optimiser of
    ``settings``, csv logs and checkpoints under ``folder``, BenchMARL's own evaluation off
    (the runner evaluates)."""
    from benchmarl.experiment import ExperimentConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_frames = settings.frames
    cfg.lr, cfg.gamma = settings.lr, settings.gamma
    for prefix in ("on_policy", "off_policy"):
        setattr(cfg, f"{prefix}_collected_frames_per_batch", settings.frames_per_batch)
        setattr(cfg, f"{prefix}_n_envs_per_worker", settings.n_envs)
    cfg.on_policy_n_minibatch_iters = settings.epochs
    cfg.on_policy_minibatch_size = settings.minibatch_size
    cfg.off_policy_n_optimizer_steps = settings.off_policy_steps
    cfg.off_policy_train_batch_size = settings.off_policy_batch
    cfg.off_policy_memory_size = settings.off_policy_memory
    cfg.evaluation = False
    cfg.render = False
    cfg.loggers = ["csv"]
    cfg.create_json = False
    cfg.save_folder = str(folder)
    cfg.checkpoint_interval = settings.checkpoint_every * settings.frames_per_batch
    cfg.checkpoint_at_end = False
    cfg.keep_checkpoints_num = 2  # the newest and the one before (runs.py)
    cfg.exclude_buffer_from_checkpoint = True
    return cfg


def make_task(settings: BenchmarkSettings):
    """The BenchMARL task of ``settings``: ``task_config`` (env arguments; for the swarm
    tasks the yaml's ``env`` block updated), ``max_cycles``, the grid (``rows`` x ``cols``;
    VMAS: as many agents) and, on the native ``train`` task, the action layer
    (``action_layer``, ``layer_settings``) applied (a repair task has its own)."""
    config = dict(settings.task_config)
    if settings.max_cycles is not None:
        config["max_steps" if settings.task == "vmas-navigation" else "max_cycles"] = \
            settings.max_cycles
    if settings.task == "vmas-navigation":
        config.setdefault("n_agents", settings.rows * settings.cols)
    else:
        config.update(settings.grid())
    if settings.task == "train":
        config.update(action_layer=settings.action_layer,
                      layer_settings=dict(settings.layer_settings))
    return get_task(settings.task, config)


class HeldOutCurveCallback(_Callback):
    """A BenchMARL callback: evaluates ``experiment.policy`` at ``settings.curve_frames()``
    on the curve seeds, and records the training episodes that finished since the last
    batch; appends both to the curve files of ``folder`` (module doc)."""

    def __init__(self, settings: BenchmarkSettings, folder: str):
        super().__init__()
        self.settings, self.folder = settings, folder

    def __getstate__(self):
        state = dict(self.__dict__)
        state["experiment"] = None  # BenchMARL pickles its callbacks with the config
        return state

    def on_batch_collected(self, batch) -> None:
        """Record the finished training episodes' scores at this frame count."""
        env = getattr(self.experiment.collector.env, "base_env", self.experiment.collector.env)
        finished = getattr(env, "finished_episodes", None)
        if finished is None:
            return
        scores = [episode_scores(m) for m in finished]
        finished.clear()
        if scores:
            path = Path(self.folder) / "training_curve.json"
            curve = json.loads(path.read_text()) if path.is_file() else []
            curve.append({"frames": int(self.experiment.total_frames),  # batch included
                          "episodes": len(scores),
                          **{m: float(np.mean([s[m] for s in scores])) for m in METRICS}})
            write_json(path, curve)

    def on_train_end(self, training_td, group: str):
        """Evaluate at a curve point; append it to the curve file."""
        frames = int(self.experiment.total_frames)
        if frames not in self.settings.curve_frames():
            return
        started = time.perf_counter()
        policy = make_actor_policy(self.experiment.policy, self.experiment.task)
        scores = suite_scores(lambda config, seed: policy, self.settings.scenarios,
                              self.settings.curve_seeds(), **self.settings.grid())
        path = Path(self.folder) / "curve.json"
        curve = json.loads(path.read_text()) if path.is_file() else []
        curve = [p for p in curve if p["frames"] != frames]
        curve.append({"frames": frames, "scores": scores,
                      "eval_time": time.perf_counter() - started})
        write_json(path, sorted(curve, key=lambda p: p["frames"]))


def _experiment(algorithm: str, seed: int, settings: BenchmarkSettings, folder: Path,
                progress: Callable[[str], None] | None):
    """A new BenchMARL experiment of one run, or the one its last good checkpoint holds."""
    from benchmarl.experiment import Experiment

    checkpoint = latest_checkpoint(folder, notify=progress)
    if checkpoint is not None:
        if progress:
            progress(f"{algorithm} seed {seed}: resuming from {checkpoint.name}")
        experiment = Experiment.reload_from_file(str(checkpoint))
    else:
        if progress and any(folder.glob("*/checkpoints")):
            progress(f"{algorithm} seed {seed}: no checkpoint loads; starting the run again")
        experiment = Experiment(task=make_task(settings),
                                algorithm_config=algorithm_config(algorithm, settings),
                                model_config=model_config(settings), seed=int(seed),
                                config=experiment_config(settings, folder),
                                callbacks=[HeldOutCurveCallback(settings, str(folder))])
    make_checkpoints_atomic(experiment)
    lock_env_specs(experiment)
    return experiment, checkpoint is not None


def train_and_evaluate(algorithm: str, seed: int, settings: BenchmarkSettings,
                       out: str | Path, progress: Callable[[str], None] | None = None) -> dict:
    """Train one run (or resume it from its checkpoint), evaluate it, write and return its
    ``result.json``; an existing result is returned untouched (ValueError when the run
    was made with other settings)."""
    import torch

    folder = run_dir(out, algorithm, seed)
    folder.mkdir(parents=True, exist_ok=True)
    check_run_key(folder, settings, algorithm)
    result_path = folder / "result.json"
    if result_path.is_file():
        return json.loads(result_path.read_text())
    torch.set_num_threads(settings.torch_threads)
    started = time.perf_counter()
    experiment, resumed = _experiment(algorithm, seed, settings, folder, progress)
    experiment.run()
    train_time = time.perf_counter() - started
    policy = make_actor_policy(experiment.policy, experiment.task)
    eval_started = time.perf_counter()
    scores = suite_scores(lambda config, s: policy, settings.scenarios,
                          settings.eval_seeds(), **settings.grid())
    validation = suite_scores(lambda config, s: policy, settings.scenarios,
                              settings.validation_seeds(), **settings.grid())
    curves = {name: json.loads((folder / f"{name}.json").read_text())
              if (folder / f"{name}.json").is_file() else []
              for name in ("curve", "training_curve")}
    result = {
        "algorithm": algorithm, "seed": int(seed), "frames": int(experiment.total_frames),
        "task": settings.task, "scores": scores, "validation": validation,
        "curve": curves["curve"], "training_curve": curves["training_curve"],
        "wall_time": {"train": train_time, "final_eval": time.perf_counter() - eval_started,
                      **timers(folder)},
        "train_returns": training_returns(folder, next(iter(experiment.group_map))),
        "resumed": resumed, "settings": settings.to_json(),
    }
    write_json(result_path, result)
    return result


def run_benchmark(settings: BenchmarkSettings, out: str | Path,
                  progress: Callable[[str], None] | None = print) -> dict:
    """Every run of ``settings`` (finished ones skipped) and the references; returns
    ``{"settings", "references", "curve_references", "validation_references", "runs":
    {algorithm: {seed: result}}}``."""
    settings.validate()
    make_task(settings)  # a missing extra or env fails before any work
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for algorithm in settings.algorithms:  # a rerun with other settings fails first
        for seed in settings.seeds:
            folder = run_dir(out, algorithm, seed)
            if (folder / "settings.json").is_file():
                check_run_key(folder, settings, algorithm)
    references = reference_scores(settings, out, progress)
    runs = {}
    total, done = len(settings.algorithms) * len(settings.seeds), 0
    for algorithm in settings.algorithms:
        for seed in settings.seeds:
            done += 1
            finished = (run_dir(out, algorithm, seed) / "result.json").is_file()
            started = time.perf_counter()
            result = train_and_evaluate(algorithm, seed, settings, out, progress)
            if progress:
                hs = np.mean([np.mean(v["hole_seconds"]) for v in result["scores"].values()])
                state = "done earlier, skipped" if finished else \
                    f"{time.perf_counter() - started:.0f} s"
                progress(f"[{done}/{total}] {algorithm} seed {seed}: {state}; mean "
                         f"hole-seconds over the suite {hs:.1f}")
            runs.setdefault(algorithm, {})[int(seed)] = result
    return {"settings": settings.to_json(), "references": references["final"],
            "curve_references": references["curve"],
            "validation_references": references["validation"], "runs": runs}


__all__ = ["ALGORITHMS", "BenchmarkSettings", "check_run_key", "DEFAULT_SEEDS",
           "HeldOutCurveCallback", "MARL_EXTRA", "METRICS", "REFERENCES", "REPAIR_TASK_NAMES",
           "SUITE", "algorithm_config", "episode_scores", "experiment_config", "make_actor_policy",
           "MODELS", "make_task", "model_config", "reference_scores", "run_benchmark", "run_dir",
           "suite_scores", "train_and_evaluate"]
