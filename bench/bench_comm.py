"""Throughput of the local observation and the communication model against the global one.

    python bench/bench_comm.py                     # B = 1, 64, 256, 1024, to runs/bench/
    python bench/bench_comm.py --update-record     # ... to bench/RESULTS_COMM.md, the record
    python bench/bench_comm.py --quick             # a few seconds: smoke test, writes nothing

Entries per batch size B (:mod:`swarm_env.benchmarking.comm`): the engine's step plus
observations with the defaults (``global``), with ``observation="local"`` (``local``: the
knowledge tables flood every step) and with the local observation over lossy, late and
jammed links (``degraded``). The goal: ``local`` at least 0.5x ``global`` at B = 1024.
Timings are medians of interleaved repeats: compare the ratios, measured in one process.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from swarm_env.benchmarking import comm as bench
from swarm_env.benchmarking import harness
from swarm_env.cli import ArgumentParser, add_bench_flags, bench_output, run_cli

RESULTS = Path(__file__).with_name("RESULTS_COMM.md")  # the committed record
RUNS = Path(__file__).resolve().parents[1] / "runs" / "bench"  # default: a new file here


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    parser = ArgumentParser(description=__doc__.splitlines()[0])
    add_bench_flags(parser, "bench/RESULTS_COMM.md", repeats=5, seconds=0.5)
    return parser


def main(argv=None) -> list[dict]:
    """Run the benchmark (command-line options: ``--help``); returns the table's rows."""
    parser = build_parser()
    args = parser.parse_args(argv)
    output = bench_output(parser, args, "bench_comm", RESULTS, RUNS)
    if args.quick:
        sizes, repeats, seconds = args.sizes or [1, 4], 2, 0.02
    else:
        sizes, repeats, seconds = args.sizes or [1, 64, 256, 1024], args.repeats, args.seconds
    if args.threads is not None:
        harness.set_threads(args.threads)
    load_before = harness.load()
    started = time.perf_counter()
    rows = bench.measure(sizes, repeats, seconds)
    lines = bench.report(rows, harness.command("bench/bench_comm.py", argv), repeats,
                         load_before, time.perf_counter() - started, harness.threads())
    harness.publish(lines, output)
    return rows


if __name__ == "__main__":
    sys.exit(run_cli(main))
