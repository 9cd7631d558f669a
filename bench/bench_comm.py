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
from swarm_env.cli import (
    ArgumentParser,
    add_output,
    check_output,
    number_list,
    positive_float,
    positive_int,
    run_cli,
)

RESULTS = Path(__file__).with_name("RESULTS_COMM.md")  # the committed record
RUNS = Path(__file__).resolve().parents[1] / "runs" / "bench"  # default: a new file here


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    parser = ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="tiny run for smoke tests (B in {1, 4}, short timings)")
    parser.add_argument("--sizes", type=number_list(int, 1), default=None,
                        help="comma-separated batch sizes B (default 1,64,256,1024)")
    parser.add_argument("--repeats", type=positive_int, default=5,
                        help="timed repeats per entry")
    parser.add_argument("--seconds", type=positive_float, default=0.5,
                        help="target seconds per timed repeat of an entry")
    parser.add_argument("--threads", type=positive_int, default=None,
                        help="numba and torch threads (default: the libraries' own)")
    add_output(parser, "--output", type=Path, default=None, suffix=".md",
               help="markdown results file (default: a new file in runs/bench/; "
                    "--quick: none)")
    parser.add_argument("--update-record", action="store_true",
                        help="write the committed record bench/RESULTS_COMM.md")
    return parser


def main(argv=None) -> list[dict]:
    """Run the benchmark (command-line options: ``--help``); returns the table's rows."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.update_record and args.output is not None:
        parser.error("--update-record writes bench/RESULTS_COMM.md: give it or --output, "
                     "not both")
    if args.quick:
        sizes, repeats, seconds = args.sizes or [1, 4], 2, 0.02
    else:
        sizes, repeats, seconds = args.sizes or [1, 64, 256, 1024], args.repeats, args.seconds
    output = harness.results_path("bench_comm", RESULTS, RUNS, args.output,
                                  args.update_record, args.quick)
    check_output(parser, "--output", None if output is None else str(output), suffix=".md")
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
