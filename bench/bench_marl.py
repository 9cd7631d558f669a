"""BenchMARL MAPPO throughput on the native swarm env, TorchRL's PettingZoo wrapper and VMAS.

    python bench/bench_marl.py                      # to runs/bench/ (a new file)
    python bench/bench_marl.py --update-record      # ... to bench/RESULTS_MARL.md, the record
    python bench/bench_marl.py --quick              # a few seconds: smoke test, writes nothing

Entries, the same BenchMARL MAPPO config (``swarm_env.training.benchmarl.benchmark``'s
batch sizes, MLP and optimiser) and the same frames per batch on each:

- ``native``: the BenchMARL task ``swarm/train`` (the batched engine as a TorchRL
  ``EnvBase``, ``--envs`` swarms in one env);
- ``wrapper``: TorchRL's ``PettingZooWrapper`` around ``swarm_env.parallel_env()`` with the
  training distribution's env arguments, ``--envs`` of them in BenchMARL's ``SerialEnv``;
- ``vmas``: VMAS ``navigation`` with 36 agents (``world_spawning_x = y = 3``: in the
  default 1 x 1 square 36 agents and goals never finish spawning), ``--envs`` vectorised.

Each repeat, per entry in turn: one collection of a batch (BenchMARL's collector: env steps
plus the policy's forward pass) and one update (BenchMARL's own training step on it:
advantages, ``epochs`` x minibatches of the PPO loss, the optimiser), timed apart; one
warm-up batch first. Medians over repeats, entries interleaved inside each repeat so that
load on a shared machine hits them alike: compare the ratios. A peer that fails to import
is an error. Frames are env steps of one swarm (36 agent-steps each).
"""

from __future__ import annotations

import argparse
import datetime
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_env import load, machine, versions  # noqa: E402

from swarm_env.cli import check_output, positive_int, run_cli  # noqa: E402

RESULTS = Path(__file__).with_name("RESULTS_MARL.md")
RUNS = Path(__file__).resolve().parents[1] / "runs" / "bench"
N = 36
ENTRIES = ("native", "wrapper", "vmas")
MARL_VERSIONED = ("swarm-env", "torch", "torchrl", "tensordict", "benchmarl", "vmas",
                  "pettingzoo", "numba")
LABELS = {"native": "native `SwarmTorchRLEnv` (BenchMARL `swarm/train`)",
          "wrapper": "TorchRL `PettingZooWrapper(parallel_env())` in a `SerialEnv`",
          "vmas": "VMAS `navigation`, 36 agents"}


def make_experiment(entry: str, settings, folder: Path):
    """A BenchMARL MAPPO experiment on ``entry`` with the benchmark's config."""
    from benchmarl.experiment import Experiment

    import swarm_env.benchmarl  # noqa: F401  (registers the BenchMARL task swarm/train)
    from swarm_env.training.benchmarl.benchmark import (
        algorithm_config,
        experiment_config,
        model_config,
    )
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
    return Experiment(task=task, algorithm_config=algorithm_config("mappo"),
                      model_config=model_config(settings), seed=0, config=cfg)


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
    from swarm_env.benchmarl import SwarmTask

    task = SwarmTask.TRAIN.get_task()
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
    rollout alone (module doc)."""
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


def report(t: dict, settings, args, argv, load_before: str, elapsed: float) -> list[str]:
    """Markdown lines of the results."""
    import torch

    frames = settings.frames_per_batch
    cmd = " ".join(["python bench/bench_marl.py", *(sys.argv[1:] if argv is None else argv)])
    rate = {e: {"collection": frames / v["collection"],
                "end_to_end": frames / (v["collection"] + v["update"])} for e, v in t.items()}
    out = ["# BenchMARL MAPPO throughput", "",
           f"Command: `{cmd}`  ",
           f"Date: {datetime.datetime.now().isoformat(timespec='seconds')}, run time "
           f"{elapsed:.0f} s  ",
           f"Machine: {machine()}; load average {load_before} before, {load()} after; "
           f"torch {torch.get_num_threads()} thread(s)  ",
           "Versions: " + ", ".join(f"{k} {v}" for k, v in versions(MARL_VERSIONED).items()), "",
           f"MAPPO, {frames} frames per batch ({settings.n_envs} envs x "
           f"{frames // settings.n_envs} steps), {settings.epochs} epochs x "
           f"{frames // settings.minibatch_size} minibatches of {settings.minibatch_size} "
           f"frames, MLP {list(settings.hidden)}; medians of {args.repeats} interleaved "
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
    out += ["",
            f"- collection: native / VMAS = "
            f"{nat['collection'] / rate['vmas']['collection']:.1f}x (goal >= 10x), "
            f"native / wrapper = {nat['collection'] / rate['wrapper']['collection']:.1f}x "
            "(goal >= 5x)",
            f"- end to end: native / VMAS = "
            f"{nat['end_to_end'] / rate['vmas']['end_to_end']:.1f}x, native / wrapper = "
            f"{nat['end_to_end'] / rate['wrapper']['end_to_end']:.1f}x",
            f"- where the native run's time goes, per batch: collection "
            f"{t['native']['collection']:.3f} s, of which the env alone (random actions, "
            f"`env.rollout`) {t['native']['env_alone']:.3f} s and the policy's forward "
            f"passes plus the collector the rest; update {t['native']['update']:.3f} s. "
            f"With a free env the end-to-end rate could rise by at most "
            f"{(t['native']['collection'] + t['native']['update']) / t['native']['update']:.2f}x"
            " (the update is the floor).",
            "- the update's cost depends on the env only through the sizes of its "
            "observations and state (the swarm: 55-dim observations, a 620-dim state for "
            "MAPPO's critic; VMAS navigation: its own observations, no state, so the "
            "critic sees all agents' observations)."]
    return out


def main(argv=None) -> dict:
    """Run the bench (``--help``); returns the median seconds per entry."""
    import torch

    from swarm_env.training.benchmarl.benchmark import BenchmarkSettings

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="tiny batches, one repeat, no file")
    p.add_argument("--repeats", type=positive_int, default=3, help="timed repeats (3)")
    p.add_argument("--envs", type=positive_int, default=8, help="envs per batch (8)")
    p.add_argument("--steps", type=positive_int, default=150,
                   help="steps per env per batch (150)")
    p.add_argument("--output", type=Path, default=None,
                   help="markdown results file (default: a new file in runs/bench/)")
    p.add_argument("--update-record", action="store_true",
                   help="write the committed record bench/RESULTS_MARL.md")
    args = p.parse_args(argv)
    if args.update_record and args.output is not None:
        p.error("--update-record writes bench/RESULTS_MARL.md: give it or --output, not both")
    if args.quick:
        args.envs, args.steps, args.repeats = 2, 10, 1
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    output = RESULTS if args.update_record else args.output if args.output is not None \
        else None if args.quick else RUNS / f"bench_marl-{stamp}.md"
    check_output(p, "--output", None if output is None else str(output), suffix=".md")
    frames = args.envs * args.steps
    settings = BenchmarkSettings(n_envs=args.envs, frames_per_batch=frames,
                                 frames=frames * (args.repeats + 2),
                                 minibatch_size=max(1, frames // 4),
                                 max_cycles=300).validate()
    torch.set_num_threads(1)
    load_before = load()
    started = time.perf_counter()
    import tempfile
    with tempfile.TemporaryDirectory(prefix="bench_marl-") as folder:
        t = measure(settings, args.repeats, Path(folder))
    lines = report(t, settings, args, argv, load_before, time.perf_counter() - started)
    print("\n".join(lines))
    if output is not None:
        output.parent.mkdir(parents=True, exist_ok=True)
        output.write_text("\n".join(lines) + "\n")
        print(f"\nwritten to {output}")
    return t


if __name__ == "__main__":
    sys.exit(run_cli(main))
