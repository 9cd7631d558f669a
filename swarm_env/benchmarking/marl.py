"""BenchMARL MAPPO throughput on the native swarm env, TorchRL's PettingZoo wrapper and VMAS.

Entries, the same BenchMARL MAPPO config (:mod:`swarm_env.training.benchmarl.benchmark`'s
batch sizes, MLP and optimiser) and the same frames per batch on each:

- ``native``: the BenchMARL task ``swarm/train`` (the batched engine as a TorchRL
  ``EnvBase``, ``n_envs`` swarms in one env);
- ``wrapper``: TorchRL's ``PettingZooWrapper`` around ``parallel_env()`` with the
  training distribution's env arguments, ``n_envs`` of them in BenchMARL's ``SerialEnv``;
- ``vmas``: VMAS ``navigation`` with 36 agents (``world_spawning_x = y = 3``: in the
  default 1 x 1 square 36 agents and goals never finish spawning), ``n_envs`` vectorised.

Each repeat, per entry in turn: one collection of a batch (BenchMARL's collector: env steps
plus the policy's forward pass) and one update (BenchMARL's own training step on it:
advantages, ``epochs`` x minibatches of the PPO loss, the optimiser), timed apart; one
warm-up batch first (:func:`measure`). Frames are env steps of one swarm (36 agent-steps
each). :func:`report` writes the markdown of ``bench/RESULTS_MARL.md``.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

from swarm_env.benchmarking.harness import header

ENTRIES = ("native", "wrapper", "vmas")
MARL_VERSIONED = ("swarm-env", "torch", "torchrl", "tensordict", "benchmarl", "vmas",
                  "pettingzoo", "numba")
LABELS = {"native": "native `SwarmTorchRLEnv` (BenchMARL `swarm/train`)",
          "wrapper": "TorchRL `PettingZooWrapper(parallel_env())` in a `SerialEnv`",
          "vmas": "VMAS `navigation`, 36 agents"}


def make_experiment(entry: str, settings, folder: Path):
    """A BenchMARL MAPPO experiment on ``entry`` with the benchmark's config."""
    from benchmarl.experiment import Experiment

    from swarm_env.training.benchmarl.benchmark import (
        algorithm_config,
        experiment_config,
        model_config,
    )
    from swarm_env.training.benchmarl.experiments import lock_env_specs
    from swarm_env.training.benchmarl.tasks import get_task

    if entry == "native":
        task = get_task("train")
    elif entry == "wrapper":
        task = get_task("wrapped")
    else:
        task = get_task("vmas-navigation", {"max_steps": settings.max_cycles,
                                            "world_spawning_x": 3, "world_spawning_y": 3})
    cfg = experiment_config(settings, folder)
    cfg.loggers = []
    cfg.checkpoint_interval = 0
    folder.mkdir(parents=True, exist_ok=True)
    experiment = Experiment(task=task, algorithm_config=algorithm_config("mappo"),
                            model_config=model_config(settings), seed=0, config=cfg)
    lock_env_specs(experiment)  # every entry alike, as agents/marl_benchmark.py trains
    return experiment


class Stepper:
    """One BenchMARL iteration of an experiment, split: :meth:`collect` then :meth:`update`
    (the body of ``Experiment._collection_loop``, without logging and evaluation)."""

    def __init__(self, experiment):
        self.exp = experiment
        self.iterator = iter(experiment.collector)

    def collect(self):
        """The next batch from BenchMARL's collector."""
        return next(self.iterator)

    def update(self, batch) -> None:
        """BenchMARL's training step on ``batch``, then the collector's weights."""
        exp = self.exp
        batch = batch.detach()
        for group in exp.train_group_map:
            data = batch.exclude(*exp._get_excluded_keys(group)).to(exp.config.train_device)
            data = exp.algorithm.process_batch(group, data).reshape(-1)
            buffer = exp.replay_buffers[group]
            buffer.extend(data.to(buffer.storage.device))
            minibatches = -(-exp.config.train_batch_size(True)
                            // exp.config.train_minibatch_size(True))
            for _ in range(exp.config.n_optimizer_steps(True)):
                for _ in range(minibatches):
                    exp._optimizer_loop(group)
        exp.collector.update_policy_weights_()

    def close(self) -> None:
        """Shut the collector down."""
        self.exp.close()


def native_env_rollout(settings):
    """A rollout of ``frames_per_batch`` frames of the native env alone (random actions,
    no policy, no collector): the env's part of the native collection."""
    from swarm_env.training.benchmarl.tasks import get_task

    task = get_task("train")
    env = task.get_env_fun(settings.n_envs, True, 0, "cpu")()
    steps = settings.frames_per_batch // settings.n_envs
    td = env.reset()

    def rollout():
        nonlocal td
        out = env.rollout(steps, auto_reset=False, tensordict=td, break_when_any_done=False)
        td = env.reset()
        return out

    return rollout


def measure(settings, repeats: int, folder: Path) -> dict:
    """Median seconds of one collection and one update per entry, and of the native env's
    rollout alone (module doc); the experiments live in ``folder``."""
    steppers = {entry: Stepper(make_experiment(entry, settings, folder / entry))
                for entry in ENTRIES}
    times = {entry: {"collection": [], "update": []} for entry in ENTRIES}
    env_alone = native_env_rollout(settings)
    env_times = []
    try:
        env_alone()
        for stepper in steppers.values():  # warm-up: compilation, first resets
            stepper.update(stepper.collect())
        for _ in range(repeats):
            t0 = time.perf_counter()
            env_alone()
            env_times.append(time.perf_counter() - t0)
            for entry, stepper in steppers.items():
                t0 = time.perf_counter()
                batch = stepper.collect()
                t1 = time.perf_counter()
                stepper.update(batch)
                t2 = time.perf_counter()
                times[entry]["collection"].append(t1 - t0)
                times[entry]["update"].append(t2 - t1)
    finally:
        for stepper in steppers.values():
            stepper.close()
    out = {entry: {k: statistics.median(v) for k, v in t.items()} for entry, t in times.items()}
    out["native"]["env_alone"] = statistics.median(env_times)
    return out


def report(t: dict, settings, repeats: int, command: str, load_before: str,
           elapsed: float) -> list[str]:
    """Markdown lines of the results of :func:`measure`."""
    import torch

    frames = settings.frames_per_batch
    rate = {e: {"collection": frames / v["collection"],
                "end_to_end": frames / (v["collection"] + v["update"])} for e, v in t.items()}
    out = header("BenchMARL MAPPO throughput", command, elapsed, load_before,
                 f"torch {torch.get_num_threads()} thread(s)", MARL_VERSIONED) + [
           f"MAPPO, {frames} frames per batch ({settings.n_envs} envs x "
           f"{frames // settings.n_envs} steps), {settings.epochs} epochs x "
           f"{frames // settings.minibatch_size} minibatches of {settings.minibatch_size} "
           f"frames, MLP {list(settings.hidden)}; medians of {repeats} interleaved "
           "repeats after one warm-up batch. A frame is one env step of one swarm "
           "(36 agents).", "",
           "| entry | collection s/batch | update s/batch | collection frames/s | "
           "end-to-end frames/s | update share |",
           "|---|---:|---:|---:|---:|---:|"]
    for e in ENTRIES:
        v = t[e]
        share = v["update"] / (v["collection"] + v["update"])
        out.append(f"| {LABELS[e]} | {v['collection']:.3f} | {v['update']:.3f} | "
                   f"{rate[e]['collection']:,.0f} | {rate[e]['end_to_end']:,.0f} | "
                   f"{share:.0%} |")
    nat = rate["native"]
    native = t["native"]
    out += ["",
            f"- collection: native / VMAS = "
            f"{nat['collection'] / rate['vmas']['collection']:.1f}x (goal >= 10x), "
            f"native / wrapper = {nat['collection'] / rate['wrapper']['collection']:.1f}x "
            "(goal >= 5x)",
            f"- end to end: native / VMAS = "
            f"{nat['end_to_end'] / rate['vmas']['end_to_end']:.1f}x, native / wrapper = "
            f"{nat['end_to_end'] / rate['wrapper']['end_to_end']:.1f}x",
            f"- where the native run's time goes, per batch: collection "
            f"{native['collection']:.3f} s, of which the env alone (random actions, "
            f"`env.rollout`) {native['env_alone']:.3f} s and the policy's forward "
            f"passes plus the collector the rest; update {native['update']:.3f} s. "
            f"With a free env the end-to-end rate could rise by at most "
            f"{(native['collection'] + native['update']) / native['update']:.2f}x"
            " (the update is the floor).",
            "- the update's cost depends on the env only through the sizes of its "
            "observations and state (the swarm: 55-dim observations, a 620-dim state for "
            "MAPPO's critic; VMAS navigation: its own observations, no state, so the "
            "critic sees all agents' observations)."]
    return out
