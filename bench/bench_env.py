"""Throughput of swarm-env next to its bare physics and its peers (MPE2, VMAS), in one run.

    python bench/bench_env.py                      # full table, to runs/bench/ (a new file)
    python bench/bench_env.py --update-record      # ... to bench/RESULTS.md, the record
    python bench/bench_env.py --quick              # a few seconds: smoke test, writes nothing
    python bench/bench_env.py --sizes 1,64 --ppo --no-peers   # chosen sizes, PPO, no peers

Entries (N = 36 agents everywhere, random actions, no episode ends while timing;
:mod:`swarm_env.benchmarking.env`): ``parallel_env()`` and MPE2 ``simple_spread``; per
batch size B the batched engine, ``SwarmVecEnv`` on top of it, the bare physics of the same
UAVs (the floor) and VMAS ``navigation``; with ``--ppo``, PPO wall-clock on
``SwarmVecEnv`` against the SuperSuit route (:mod:`swarm_env.benchmarking.ppo`).

The peers (MPE2, VMAS, SuperSuit: the ``bench`` extra, pinned to the tested releases) are
asked for unless ``--no-peers``: a peer that fails to import is an error, not a silent gap
in the table. Timings are medians over repeats, and the entries of one table row are
interleaved inside each repeat, so that load on a shared machine hits them alike: compare
the ratios, which are measured in the same process, rather than the absolute numbers.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from swarm_env.benchmarking import env as bench
from swarm_env.benchmarking import harness, ppo
from swarm_env.cli import (
    ArgumentParser,
    add_bench_flags,
    bench_output,
    positive_int,
    run_cli,
)

RESULTS = Path(__file__).with_name("RESULTS.md")  # the committed record (--update-record)
RUNS = Path("runs") / "bench"  # default: a new file here


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    parser = ArgumentParser(description=__doc__.splitlines()[0])
    add_bench_flags(parser, "bench/RESULTS.md", repeats=5, seconds=0.5)
    parser.add_argument("--ppo", action="store_true", help="also time PPO on both SB3 routes")
    parser.add_argument("--ppo-swarms", type=positive_int, default=8,
                        help="swarms of the PPO runs")
    parser.add_argument("--no-peers", action="store_true", help="skip MPE2 and VMAS")
    return parser


def main(argv=None) -> dict:
    """Run the benchmark (command-line options: ``--help``); returns the measured rates."""
    parser = build_parser()
    args = parser.parse_args(argv)
    output = bench_output(parser, args, "bench_env", RESULTS, RUNS)
    if args.quick:
        sizes = args.sizes or [1, 4]
        repeats, seconds = 2, 0.02
    else:
        sizes = args.sizes or [1, 64, 256, 1024]
        repeats, seconds = args.repeats, args.seconds
    if args.threads is not None:
        harness.set_threads(args.threads)
    load_before = harness.load()
    started = time.perf_counter()
    single, rows = bench.measure(sizes, repeats, seconds, peers=not args.no_peers)
    thread_text = harness.threads()  # of the tables above (the PPO section may change torch's)
    result = None
    if args.ppo:
        result = ppo.measure(args.ppo_swarms, args.quick, own_threads=args.threads is not None)
    elapsed = time.perf_counter() - started
    lines = bench.report(single, rows, harness.command("bench/bench_env.py", argv), repeats,
                         load_before, elapsed, thread_text)
    if result is not None:
        lines += ppo.report(result, 1 if args.quick else args.ppo_swarms)
    harness.publish(lines, output)
    return {"single": single, "batched": rows, "ppo": result}


if __name__ == "__main__":
    sys.exit(run_cli(main))
