"""The MARL benchmark: BenchMARL's MAPPO, IPPO and MASAC x training seeds, each run
evaluated on the held-out seeds of the strike suite next to CCC, no-repair and scripted.

One *run* is one algorithm trained with one seed for ``frames`` env steps (BenchMARL
counts a step of a batch of swarms as one frame per swarm; 36 agent-steps each) on a task
of :mod:`swarm_env.training.benchmarl.tasks` (``train``: the training distribution). Every
``frames / curve_points`` frames a callback evaluates the current policy on
``curve_episodes`` held-out seeds per scenario (the sample-efficiency curve); at the end the
final policy is evaluated on ``episodes`` held-out seeds (``EVAL_SEEDS``, from 10000) of
every scenario of ``scenarios``, through :func:`swarm_env.evaluation.runner.evaluate`,
the loop every other policy of the project is scored with. The reference policies are
evaluated once on the same seeds.

Resumable: each run lives in ``out/runs/<algorithm>_seed<k>/``; a finished run leaves
``result.json`` there and is skipped when the benchmark is started again; an interrupted
run restarts from its last BenchMARL checkpoint (every ``checkpoint_every`` batches; the
replay buffer of MASAC is not checkpointed, so a resumed MASAC run refills it). The
references are cached in ``out/references.json``.

Per-episode metrics (``METRICS``): ``hole_seconds`` (slot-seconds of coverage holes from
the first strike on, lower is better), ``restored_fraction`` (strikes restored by the end
/ strikes) and ``collision_events``: the env's episode metrics, as in
``agents/evaluate.py``. :mod:`swarm_env.training.benchmarl.report` turns the runs into the
marl-eval JSON, the tables and the plots.
"""

from __future__ import annotations

import dataclasses
import glob
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from swarm_env.config import EnvConfig, make_config
from swarm_env.envs.layers.registry import DEFAULT_ACTION_LAYER, layer_settings
from swarm_env.evaluation.runner import evaluate
from swarm_env.scenarios import EVAL_SEEDS, get_scenario
from swarm_env.training.benchmarl.tasks import MARL_EXTRA, TASKS, get_task

ALGORITHMS = ("mappo", "ippo", "masac")
REFERENCES = ("ccc", "no-repair", "scripted")
SUITE = ("single", "several", "cluster", "leading", "repeated", "overload")
METRICS = ("hole_seconds", "restored_fraction", "collision_events")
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
    curve_episodes: int = 1  # held-out seeds per scenario at each curve point
    task: str = "train"
    n_envs: int = 8  # swarms collected side by side
    frames_per_batch: int = 2_400  # frames per BenchMARL iteration
    minibatch_size: int = 600  # on-policy minibatch (frames)
    epochs: int = 4  # on-policy passes over each batch
    off_policy_steps: int = 24  # MASAC optimizer steps per batch
    off_policy_batch: int = 128  # MASAC frames per optimizer step
    off_policy_memory: int = 12_000  # MASAC replay buffer (frames)
    lr: float = 3e-4
    hidden: tuple = (64, 64)  # MLP cells of actors and critics
    checkpoint_every: int = 2  # batches between BenchMARL checkpoints
    max_cycles: int | None = None  # training episode length (steps); None: the task's
    action_layer: str = DEFAULT_ACTION_LAYER  # the SB3 training default (envs.layers)
    layer_settings: dict = field(default_factory=dict)  # the layer's settings fields
    rows: int = EnvConfig.rows  # the formation grid trained and evaluated on
    cols: int = EnvConfig.cols
    task_config: dict = field(default_factory=dict)  # extra task / env arguments

    def validate(self) -> BenchmarkSettings:
        """Raise ValueError naming the first bad field; return self."""
        for name in self.algorithms:
            if name not in ALGORITHMS:
                raise ValueError(f"unknown algorithm {name!r}; choose from "
                                 f"{', '.join(ALGORITHMS)}")
        for name in self.scenarios:
            get_scenario(name)
        if self.task not in TASKS:
            raise ValueError(f"unknown task {self.task!r}; choose from {', '.join(TASKS)}")
        if not self.algorithms or not self.seeds or not self.scenarios:
            raise ValueError("algorithms, seeds and scenarios must not be empty")
        for name in ("frames", "episodes", "curve_points", "curve_episodes", "n_envs", "rows",
                     "cols",
                     "frames_per_batch", "minibatch_size", "epochs", "off_policy_steps",
                     "off_policy_batch", "off_policy_memory", "checkpoint_every"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or \
                    value < 1:
                raise ValueError(f"{name} must be an integer >= 1 (got {value!r})")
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
        if len({int(s) for s in self.seeds}) != len(self.seeds) or \
                any(int(s) < 0 for s in self.seeds):
            raise ValueError(f"seeds must be distinct integers >= 0 (got {self.seeds!r})")
        return self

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

    def eval_seeds(self, episodes: int | None = None) -> list[int]:
        """The held-out seeds of the final (or, with ``episodes``, a curve) evaluation."""
        return [self.eval_seed + k for k in range(episodes or self.episodes)]

    def to_json(self) -> dict:
        """The settings as JSON-friendly data."""
        data = dataclasses.asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in data.items()}


# ------------------------------------------------------------------ BenchMARL objects
def algorithm_config(name: str):
    """BenchMARL's config of ``name`` (``mappo``, ``ippo``, ``masac``) from its yaml."""
    from benchmarl.algorithms import IppoConfig, MappoConfig, MasacConfig

    configs = {"mappo": MappoConfig, "ippo": IppoConfig, "masac": MasacConfig}
    if name not in configs:
        raise ValueError(f"unknown algorithm {name!r}; choose from {', '.join(ALGORITHMS)}")
    return configs[name].get_from_yaml()


def model_config(settings: BenchmarkSettings):
    """The MLP of actors and critics (``settings.hidden`` cells, tanh)."""
    from benchmarl.models.mlp import MlpConfig

    model = MlpConfig.get_from_yaml()
    model.num_cells = list(settings.hidden)
    return model


def experiment_config(settings: BenchmarkSettings, folder: str | Path):
    """BenchMARL's ExperimentConfig of one run: the budget and batch sizes of ``settings``,
    csv logs and checkpoints under ``folder``, BenchMARL's own evaluation off (the runner
    evaluates)."""
    from benchmarl.experiment import ExperimentConfig

    cfg = ExperimentConfig.get_from_yaml()
    cfg.max_n_frames = settings.frames
    cfg.lr = settings.lr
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
    cfg.keep_checkpoints_num = 1
    cfg.exclude_buffer_from_checkpoint = True
    return cfg


def make_task(settings: BenchmarkSettings):
    """The BenchMARL task of ``settings``: ``task_config`` (env arguments; for ``train``
    the yaml's ``env`` block updated), ``max_cycles``, the grid (``rows`` x ``cols``; VMAS:
    as many agents) and, on the native swarm task, the action layer (``action_layer``,
    ``layer_settings``) applied."""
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


# ------------------------------------------------------------------ evaluation
def make_actor_policy(actor, settings: BenchmarkSettings):
    """The swarm policy of a trained actor: :class:`swarm_env.policies.torchrl.TorchRLPolicy`
    with the action layer the task trained it through (``train``; none on the wrapper)."""
    from swarm_env.policies.torchrl import TorchRLPolicy

    if settings.task != "train":
        return TorchRLPolicy(actor)
    return TorchRLPolicy(actor, action_layer=settings.action_layer,
                         layer_settings=settings.layer_settings)


def episode_scores(metrics: dict) -> dict:
    """``METRICS`` of one episode from the env's episode metrics."""
    strikes = len(metrics["strikes"])
    restored = strikes - int(metrics["unrestored_strikes"])
    return {"hole_seconds": float(metrics["hole_seconds_after_strike"]),
            "restored_fraction": restored / strikes if strikes else 1.0,
            "collision_events": float(metrics["collision_events"])}


def suite_scores(make_policy: Callable, scenarios, seeds, **overrides) -> dict:
    """``{scenario: {metric: [per-episode values]}}`` of the policy built by
    ``make_policy(config, seed)`` on ``seeds`` of every scenario (the runner's
    :func:`~swarm_env.evaluation.runner.evaluate`; ``overrides``: env arguments such as
    the grid)."""
    out = {}
    for scenario in scenarios:
        values = {m: [] for m in METRICS}
        for result in evaluate(make_policy, scenario, [int(seed) for seed in seeds],
                               **overrides):
            for key, value in episode_scores(result.metrics).items():
                values[key].append(value)
        out[scenario] = values
    return out


def reference_scores(settings: BenchmarkSettings, out: str | Path | None = None,
                     progress: Callable[[str], None] | None = None) -> dict:
    """``{reference: {scenario: {metric: [..]}}}`` of CCC, no-repair and scripted on the
    final evaluation's seeds, cached in ``out/references.json`` (recomputed when the seeds,
    scenarios or grid differ)."""
    from swarm_env.policies.registry import make_policy

    path = Path(out) / "references.json" if out is not None else None
    key = {"scenarios": list(settings.scenarios), "seeds": settings.eval_seeds(),
           **settings.grid()}
    if path is not None and path.is_file():
        cached = json.loads(path.read_text())
        if cached.get("key") == key:
            return cached["scores"]
    scores = {}
    for name in REFERENCES:
        started = time.perf_counter()
        scores[name] = suite_scores(lambda config, seed, n=name: make_policy(n, config, seed),
                                    settings.scenarios, key["seeds"], **settings.grid())
        if progress:
            progress(f"reference {name}: {time.perf_counter() - started:.1f} s")
    if path is not None:
        _write_json(path, {"key": key, "scores": scores})
    return scores


def _write_json(path: Path, data) -> None:
    """Write ``data`` to ``path`` atomically (a finished file or none)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


class HeldOutCurveCallback(_Callback):
    """A BenchMARL callback: evaluates ``experiment.policy`` at ``settings.curve_frames()``
    and appends each point to the curve file (module doc)."""

    def __init__(self, settings: BenchmarkSettings, path: str):
        super().__init__()
        self.settings, self.path = settings, path

    def __getstate__(self):
        state = dict(self.__dict__)
        state["experiment"] = None  # BenchMARL pickles its callbacks with the config
        return state

    def on_train_end(self, training_td, group: str):
        """Evaluate at a curve point; append it to the curve file."""
        frames = int(self.experiment.total_frames)
        if frames not in self.settings.curve_frames():
            return
        started = time.perf_counter()
        policy = make_actor_policy(self.experiment.policy, self.settings)
        scores = suite_scores(lambda config, seed: policy, self.settings.scenarios,
                              self.settings.eval_seeds(self.settings.curve_episodes),
                              **self.settings.grid())
        path = Path(self.path)
        curve = json.loads(path.read_text()) if path.is_file() else []
        curve = [p for p in curve if p["frames"] != frames]
        curve.append({"frames": frames, "scores": scores,
                      "eval_time": time.perf_counter() - started})
        _write_json(path, sorted(curve, key=lambda p: p["frames"]))


def run_dir(out: str | Path, algorithm: str, seed: int) -> Path:
    """The folder of one run."""
    return Path(out) / "runs" / f"{algorithm}_seed{int(seed)}"


def _latest_checkpoint(folder: Path) -> Path | None:
    """The newest BenchMARL checkpoint under ``folder``, if any."""
    files = glob.glob(str(folder / "*" / "checkpoints" / "checkpoint_*.pt"))
    if not files:
        return None
    return Path(max(files, key=lambda f: int(Path(f).stem.split("_")[-1])))


def _timers(folder: Path) -> dict:
    """Sums of BenchMARL's csv timers (collection, training) of the run under ``folder``."""
    out = {}
    for name in ("collection_time", "training_time", "iteration_time"):
        files = glob.glob(str(folder / "*" / "*" / "scalars" / f"timers_{name}.csv"))
        total = 0.0
        for f in files:
            rows = {}
            for line in Path(f).read_text().splitlines():
                step, _, value = line.partition(",")
                rows[step] = float(value)  # a resumed run rewrites its steps: keep the last
            total += sum(rows.values())
        out[name] = total
    return out


def training_returns(folder: Path) -> list[float]:
    """BenchMARL's mean training episode return of each iteration of the run under
    ``folder`` (its csv log ``collection/uav/reward/episode_reward_mean``), in order."""
    files = glob.glob(str(folder / "*" / "*" / "scalars" /
                          "collection_uav_reward_episode_reward_mean.csv"))
    rows = {}
    for f in files:
        for line in Path(f).read_text().splitlines():
            step, _, value = line.partition(",")
            rows[int(step)] = float(value)
    return [rows[k] for k in sorted(rows)]


def train_and_evaluate(algorithm: str, seed: int, settings: BenchmarkSettings,
                       out: str | Path, progress: Callable[[str], None] | None = None) -> dict:
    """Train one run (or resume it from its checkpoint), evaluate it, write and return its
    ``result.json``; an existing result is returned untouched."""
    import torch
    from benchmarl.experiment import Experiment

    folder = run_dir(out, algorithm, seed)
    result_path = folder / "result.json"
    if result_path.is_file():
        return json.loads(result_path.read_text())
    folder.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    started = time.perf_counter()
    checkpoint = _latest_checkpoint(folder)
    if checkpoint is not None:
        if progress:
            progress(f"{algorithm} seed {seed}: resuming from {checkpoint.name}")
        experiment = Experiment.reload_from_file(str(checkpoint))
    else:
        task = make_task(settings)
        callback = HeldOutCurveCallback(settings, str(folder / "curve.json"))
        experiment = Experiment(task=task, algorithm_config=algorithm_config(algorithm),
                                model_config=model_config(settings), seed=int(seed),
                                config=experiment_config(settings, folder),
                                callbacks=[callback])
    experiment.run()
    train_time = time.perf_counter() - started
    policy = make_actor_policy(experiment.policy, settings)
    eval_started = time.perf_counter()
    scores = suite_scores(lambda config, s: policy, settings.scenarios,
                          settings.eval_seeds(), **settings.grid())
    curve_path = folder / "curve.json"
    result = {
        "algorithm": algorithm, "seed": int(seed), "frames": int(experiment.total_frames),
        "task": settings.task, "scores": scores,
        "curve": json.loads(curve_path.read_text()) if curve_path.is_file() else [],
        "wall_time": {"train": train_time, "final_eval": time.perf_counter() - eval_started,
                      **_timers(folder)},
        "train_returns": training_returns(folder),
        "resumed": checkpoint is not None,
        "settings": settings.to_json(),
    }
    _write_json(result_path, result)
    return result


def run_benchmark(settings: BenchmarkSettings, out: str | Path,
                  progress: Callable[[str], None] | None = print) -> dict:
    """Every run of ``settings`` (finished ones skipped) and the references; returns
    ``{"settings", "references", "runs": {algorithm: {seed: result}}}``."""
    settings.validate()
    make_task(settings)  # a missing extra or env fails before any work
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    references = reference_scores(settings, out, progress)
    runs = {}
    total = len(settings.algorithms) * len(settings.seeds)
    done = 0
    for algorithm in settings.algorithms:
        for seed in settings.seeds:
            done += 1
            finished = (run_dir(out, algorithm, seed) / "result.json").is_file()
            started = time.perf_counter()
            result = train_and_evaluate(algorithm, seed, settings, out, progress)
            if "train_returns" not in result:  # a result written before they were kept
                result["train_returns"] = training_returns(run_dir(out, algorithm, seed))
            if progress:
                hs = np.mean([np.mean(v["hole_seconds"]) for v in result["scores"].values()])
                state = "done earlier, skipped" if finished else \
                    f"{time.perf_counter() - started:.0f} s"
                progress(f"[{done}/{total}] {algorithm} seed {seed}: {state}; mean "
                         f"hole-seconds over the suite {hs:.1f}")
            runs.setdefault(algorithm, {})[int(seed)] = result
    return {"settings": settings.to_json(), "references": references, "runs": runs}


__all__ = ["ALGORITHMS", "BenchmarkSettings", "DEFAULT_SEEDS", "HeldOutCurveCallback",
           "MARL_EXTRA", "METRICS", "REFERENCES", "SUITE", "algorithm_config", "episode_scores",
           "experiment_config", "make_actor_policy", "make_task", "model_config",
           "reference_scores", "run_benchmark", "run_dir", "suite_scores", "training_returns",
           "train_and_evaluate"]
