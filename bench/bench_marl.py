"""BenchMARL MAPPO throughput on the native swarm env, TorchRL's PettingZoo wrapper and VMAS.

    python bench/bench_marl.py                      # to runs/bench/ (a new file)
    python bench/bench_marl.py --update-record      # ... to bench/RESULTS_MARL.md, the record
    python bench/bench_marl.py --quick              # a few seconds: smoke test, writes nothing

Entries, the same BenchMARL MAPPO config (``swarm_env.training.benchmarl.benchmark``'s
batch sizes, MLP and optimiser) and the same frames per batch on each
(:mod:`swarm_env.benchmarking.marl`): ``native``, the BenchMARL task ``swarm/train`` with
``--envs`` swarms in one env; ``wrapper``, TorchRL's ``PettingZooWrapper`` around
``swarm_env.parallel_env()``, ``--envs`` of them in BenchMARL's ``SerialEnv``; ``vmas``,
VMAS ``navigation`` with 36 agents, ``--envs`` vectorised.

Each repeat, per entry in turn: one collection of a batch and one update on it, timed
apart; one warm-up batch first. Medians over repeats, entries interleaved inside each
repeat so that load on a shared machine hits them alike: compare the ratios. A peer that
fails to import is an error. Frames are env steps of one swarm (36 agent-steps each).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from swarm_env.benchmarking import harness
from swarm_env.cli import ArgumentParser, add_output, check_output, positive_int, run_cli

RESULTS = Path(__file__).with_name("RESULTS_MARL.md")
RUNS = Path(__file__).resolve().parents[1] / "runs" / "bench"


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    p = ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="tiny batches, one repeat, no file")
    p.add_argument("--repeats", type=positive_int, default=3, help="timed repeats (3)")
    p.add_argument("--envs", type=positive_int, default=8, help="envs per batch (8)")
    p.add_argument("--steps", type=positive_int, default=150,
                   help="steps per env per batch (150)")
    add_output(p, "--output", type=Path, default=None, suffix=".md",
               help="markdown results file (default: a new file in runs/bench/)")
    p.add_argument("--update-record", action="store_true",
                   help="write the committed record bench/RESULTS_MARL.md")
    return p


def main(argv=None) -> dict:
    """Run the bench (``--help``); returns the median seconds per entry."""
    p = build_parser()
    args = p.parse_args(argv)
    if args.update_record and args.output is not None:
        p.error("--update-record writes bench/RESULTS_MARL.md: give it or --output, not both")
    if args.quick:
        args.envs, args.steps, args.repeats = 2, 10, 1
    output = harness.results_path("bench_marl", RESULTS, RUNS, args.output, args.update_record,
                                  args.quick)
    check_output(p, "--output", None if output is None else str(output), suffix=".md")
    import torch

    import swarm_env.benchmarl  # noqa: F401  (registers the BenchMARL task swarm/train)
    from swarm_env.benchmarking import marl
    from swarm_env.training.benchmarl.benchmark import BenchmarkSettings

    frames = args.envs * args.steps
    settings = BenchmarkSettings(n_envs=args.envs, frames_per_batch=frames,
                                 frames=frames * (args.repeats + 2),
                                 minibatch_size=max(1, frames // 4),
                                 max_cycles=300).validate()
    torch.set_num_threads(1)
    load_before = harness.load()
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench_marl-") as folder:
        t = marl.measure(settings, args.repeats, Path(folder))
    lines = marl.report(t, settings, args.repeats, harness.command("bench/bench_marl.py", argv),
                        load_before, time.perf_counter() - started)
    harness.publish(lines, output)
    return t


if __name__ == "__main__":
    sys.exit(run_cli(main))
