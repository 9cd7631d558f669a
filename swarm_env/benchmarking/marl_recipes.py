"""BenchMARL end-to-end throughput of the repair ladder's tuned recipe beside the first round's.

Entries (:data:`RECIPES`), each with its own recipe's batch sizes, epochs, minibatches and
MLP (:class:`~swarm_env.training.benchmarl.benchmark.BenchmarkSettings`):

- ``first-round``: MAPPO on ``swarm/train`` with the first round's settings
  (``BenchmarkSettings()``, what ``agents/marl_benchmark.py --task train`` runs): every one
  of the 36 UAVs of a swarm is an agent of the batch;
- ``tuned-mappo`` and ``tuned-ippo``: MAPPO and IPPO on ``swarm/repair_suite`` with the
  tuned recipe (``BenchmarkSettings.tuned()``): the learners are the swarm's repair roles
  (a team of 8), so the passive formation UAVs' steps stay out of the update;
- ``tuned-ippo-active``: the same IPPO updating on the active roles' steps only
  (``active_only=True``, :class:`~swarm_env.training.benchmarl.algorithms.ActiveIppo`;
  not the recipe: it learned worse, docs/benchmark.md);
- ``tuned-ippo-unlocked``: the recipe's IPPO with its env's specs left unlocked, as
  BenchMARL builds it (every other entry is locked,
  :func:`~swarm_env.training.benchmarl.experiments.lock_env_specs`, as the MARL benchmark
  trains): the peer of the lock's gain;
- ``tuned-ippo-2-threads``: the recipe's IPPO with 2 torch threads
  (``BenchmarkSettings.torch_threads``, ``agents/marl_benchmark.py --torch-threads 2``):
  what one run gains from the second core, which a synchronous update leaves idle (every
  other entry runs 1 thread, the MARL benchmark's default).

Each repeat, per entry in turn, one BenchMARL iteration split as
:class:`~swarm_env.benchmarking.marl.Stepper` does (a collection of a batch, then the
update on it), timed apart; one warm-up iteration first; medians over repeats, entries
interleaved so that load hits them alike. A frame is one env step of one swarm, whatever
its number of agents; frames/s = frames per batch / (collection + update).
"""

from __future__ import annotations

import dataclasses
import statistics
import time
from pathlib import Path
from typing import NamedTuple

from swarm_env.benchmarking.harness import header
from swarm_env.benchmarking.marl import MARL_VERSIONED, Stepper


class Entry(NamedTuple):
    """One entry of :data:`RECIPES`."""

    algorithm: str  # BenchMARL's algorithm
    recipe: str  # ``first`` = ``BenchmarkSettings()``, ``tuned`` = ``BenchmarkSettings.tuned()``
    changed: dict = {}  # the algorithm's fields changed from that recipe
    locked: bool = True  # the env's specs locked (lock_env_specs)
    threads: int = 1  # torch's threads (BenchmarkSettings.torch_threads)


RECIPES = {"first-round": Entry("mappo", "first"),
           "tuned-mappo": Entry("mappo", "tuned"),
           "tuned-ippo": Entry("ippo", "tuned"),
           "tuned-ippo-active": Entry("ippo", "tuned", {"active_only": True}),
           "tuned-ippo-unlocked": Entry("ippo", "tuned", locked=False),
           "tuned-ippo-2-threads": Entry("ippo", "tuned", threads=2)}
"""Entry name -> what it runs (:class:`Entry`)."""
LABELS = {"first-round": "first round: MAPPO, `swarm/train`, 36 agents",
          "tuned-mappo": "tuned: MAPPO, `swarm/repair_suite`, 8 roles",
          "tuned-ippo": "tuned: IPPO, `swarm/repair_suite`, 8 roles",
          "tuned-ippo-active": "IPPO as tuned, the update on the active roles' steps only "
                               "(`active_only`)",
          "tuned-ippo-unlocked": "IPPO as tuned, the env's specs unlocked (BenchMARL's "
                                 "default)",
          "tuned-ippo-2-threads": "IPPO as tuned, 2 torch threads (`--torch-threads 2`)"}
RECORD_RATE = 950.0
"""End-to-end frames/s of the first round's native MAPPO in the record of
``bench/RESULTS_MARL.md`` (issue 22's baseline; goal: 3x)."""


def recipe_settings(quick: bool = False) -> dict:
    """Entry -> its BenchmarkSettings; ``quick``: tiny batches (a smoke test, not numbers)."""
    from swarm_env.training.benchmarl.benchmark import BenchmarkSettings

    base = {"first": BenchmarkSettings(), "tuned": BenchmarkSettings.tuned()}
    out = {}
    for entry, spec in RECIPES.items():
        settings = dataclasses.replace(base[spec.recipe], torch_threads=spec.threads)
        if spec.changed:
            own = {**settings.algorithm_fields[spec.algorithm], **spec.changed}
            settings = dataclasses.replace(
                settings, algorithm_fields={**settings.algorithm_fields, spec.algorithm: own})
        if quick:
            settings = dataclasses.replace(settings, n_envs=2, frames_per_batch=40,
                                           minibatch_size=20, epochs=1, frames=400)
        out[entry] = dataclasses.replace(settings, algorithms=(spec.algorithm,)).validate()
    return out


def make_experiment(entry: str, settings, folder: Path):
    """The BenchMARL experiment of ``entry`` with ``settings`` (no loggers, no
    checkpoints), in ``folder``."""
    from benchmarl.experiment import Experiment

    from swarm_env.training.benchmarl.benchmark import (
        algorithm_config,
        experiment_config,
        make_task,
        model_config,
    )
    from swarm_env.training.benchmarl.experiments import lock_env_specs

    cfg = experiment_config(settings, folder)
    cfg.loggers = []
    cfg.checkpoint_interval = 0
    folder.mkdir(parents=True, exist_ok=True)
    experiment = Experiment(task=make_task(settings),
                            algorithm_config=algorithm_config(RECIPES[entry].algorithm, settings),
                            model_config=model_config(settings), seed=0, config=cfg)
    if RECIPES[entry].locked:
        lock_env_specs(experiment)  # as agents/marl_benchmark.py trains
    return experiment


def agents_per_frame(experiment) -> int:
    """Agents of the batch per frame (36 UAVs, or the team of repair roles)."""
    return sum(len(agents) for agents in experiment.group_map.values())


def measure(settings: dict, repeats: int, folder: Path) -> dict:
    """Per entry: median seconds of one collection and one update, and its agents per
    frame (module doc), each entry with its torch threads (1 restored at the end); the
    experiments live in ``folder``."""
    import torch

    steppers = {e: Stepper(make_experiment(e, s, folder / e)) for e, s in settings.items()}
    times = {e: {"collection": [], "update": []} for e in settings}
    try:
        for entry, stepper in steppers.items():  # warm-up: compilation, first resets
            torch.set_num_threads(settings[entry].torch_threads)
            stepper.update(stepper.collect())
        for _ in range(repeats):
            for entry, stepper in steppers.items():
                torch.set_num_threads(settings[entry].torch_threads)
                t0 = time.perf_counter()
                batch = stepper.collect()
                t1 = time.perf_counter()
                stepper.update(batch)
                times[entry]["collection"].append(t1 - t0)
                times[entry]["update"].append(time.perf_counter() - t1)
        agents = {e: agents_per_frame(s.exp) for e, s in steppers.items()}
    finally:
        torch.set_num_threads(1)
        for stepper in steppers.values():
            stepper.close()
    return {e: {**{k: statistics.median(v) for k, v in t.items()}, "agents": agents[e]}
            for e, t in times.items()}


def report(t: dict, settings: dict, repeats: int, command: str, load_before: str,
           elapsed: float) -> list[str]:
    """Markdown lines of the results of :func:`measure`."""
    import torch

    rate = {e: settings[e].frames_per_batch / (v["collection"] + v["update"])
            for e, v in t.items()}
    out = header("BenchMARL end to end: the tuned recipe beside the first round", command,
                 elapsed, load_before, f"torch {torch.get_num_threads()} thread(s)",
                 MARL_VERSIONED) + [
        f"Each entry with its own recipe (batch, epochs, minibatches, MLP); medians of "
        f"{repeats} interleaved BenchMARL iterations after one warm-up iteration. A frame is "
        "one env step of one swarm, whatever its number of agents.", "",
        "| entry | frames/batch (envs) | epochs x minibatch | MLP | agents/frame | "
        "collection s/batch | update s/batch | collection frames/s | end-to-end frames/s | "
        "update share |", "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|"]
    for e, v in t.items():
        s = settings[e]
        total = v["collection"] + v["update"]
        out.append(f"| {LABELS[e]} | {s.frames_per_batch:,} ({s.n_envs}) | {s.epochs} x "
                   f"{s.minibatch_size:,} | {list(s.hidden)} | {v['agents']} | "
                   f"{v['collection']:.3f} | {v['update']:.3f} | "
                   f"{s.frames_per_batch / v['collection']:,.0f} | {rate[e]:,.0f} | "
                   f"{v['update'] / total:.0%} |")
    first = rate["first-round"]
    gain = (t["tuned-ippo"]["update"] / t["tuned-ippo-active"]["update"]
            if {"tuned-ippo", "tuned-ippo-active"} <= set(t) else None)
    out += [""] + [
        f"- {LABELS[e]}: {rate[e]:,.0f} frames/s end to end, {rate[e] / first:.2f}x the "
        f"first round measured here and {rate[e] / RECORD_RATE:.2f}x the record's "
        f"{RECORD_RATE:.0f} frames/s (goal >= 3x: {3 * RECORD_RATE:,.0f}); per batch, "
        f"collection {t[e]['collection']:.2f} s, update {t[e]['update']:.2f} s"
        for e in t if e != "first-round"] + ([
        f"- IPPO on the active roles' steps only: update {gain:.2f}x faster than "
        "with every role-step, end to end "
        f"{rate['tuned-ippo-active'] / rate['tuned-ippo']:.2f}x (the same collection; not "
        "the recipe, as it learned worse: docs/benchmark.md)"]
        if gain else []) + ([
        f"- the env's specs locked (`lock_env_specs`): collection "
        f"{t['tuned-ippo-unlocked']['collection'] / t['tuned-ippo']['collection']:.2f}x "
        "faster than unlocked, end to end "
        f"{rate['tuned-ippo'] / rate['tuned-ippo-unlocked']:.2f}x (the same data)"]
        if {"tuned-ippo", "tuned-ippo-unlocked"} <= set(t) else []) + ([
        f"- 2 torch threads (`--torch-threads 2`, one run on the 2 cores): update "
        f"{t['tuned-ippo']['update'] / t['tuned-ippo-2-threads']['update']:.2f}x faster "
        "than with 1, collection "
        f"{t['tuned-ippo']['collection'] / t['tuned-ippo-2-threads']['collection']:.2f}x, "
        f"end to end {rate['tuned-ippo-2-threads'] / rate['tuned-ippo']:.2f}x (the same "
        "recipe, other bits; the MARL benchmark's default stays 1 thread, the documented "
        "runs' setting)"]
        if {"tuned-ippo", "tuned-ippo-2-threads"} <= set(t) else []) + [
        f"- first round: {first:,.0f} frames/s end to end here (the record's "
        f"{RECORD_RATE:.0f} was measured with 1,200-frame batches on a quieter machine: "
        "compare the ratios of one run).",
        "- where the time goes: the collection steps the swarms and runs the actor on every "
        "agent of the batch; the update runs epochs x minibatches of the loss over "
        "agents/frame x frames/batch agent samples, so the roles' 8 agents per frame cost "
        "an update 36/8 = 4.5x fewer samples per frame than the first round's 36; per agent "
        "sample and epoch the update took " + ", ".join(
            f"{t[e]['update'] / (s.epochs * s.frames_per_batch * t[e]['agents']) * 1e6:.1f} "
            f"us ({e})" for e, s in settings.items()) + " (the MLP's width and the "
        "critic's input set it; counted over every role-step, also for the entry that "
        "updates on the active ones only)."]
    return out


__all__ = ["Entry", "LABELS", "RECIPES", "RECORD_RATE", "agents_per_frame", "make_experiment",
           "measure", "recipe_settings", "report"]
