"""Throughput of the torch backend next to numba and VMAS, and where its time goes.

    # the GPU run (docs/backends.md): torch on CUDA at B = 1,024 ... 65,536 (eager, compiled,
    # CUDA graphs) next to VMAS navigation on the same GPU and numba on this machine's cores
    python bench/bench_torch.py --device cuda
    # torch on the CPU against numba on the CPU (one thread each, small B)
    python bench/bench_torch.py --device cpu --threads 1 --sizes 1,64,256,1024
    python bench/bench_torch.py --quick                 # seconds: smoke test, writes nothing

Entries per batch size B (N = 36 agents, random actions, no episode ends while timing;
:mod:`swarm_env.benchmarking.torch_backend`): ``torch <mode>``, the torch backend's step
and observations on ``--device`` in ``--dtype`` for each ``--compile`` mode (``eager``,
``default``: ``torch.compile``, ``reduce-overhead``: with CUDA graphs); ``numba``, the same
on this machine's CPU cores with ``--threads`` threads; ``vmas``, VMAS ``navigation`` with
36 agents on ``--device``.

A peer named in ``--peers`` that does not import is an error, and so is a device the torch
backend cannot use (``--device cuda`` without a GPU). Then, for the first B, where the time
goes: milliseconds and kernels (GPU) or operator calls (CPU, each one kernel launch on a
GPU) per step in prepare, physics, update and observations. Timings are medians of
interleaved repeats (bench/bench_env.py); on a GPU every timed call ends with
``torch.cuda.synchronize()``. Results go to a new file in ``runs/bench/`` unless
``--output`` names one or ``--update-record`` asks for the committed record
``bench/RESULTS_TORCH.md``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from swarm_env.benchmarking import harness
from swarm_env.benchmarking import torch_backend as bench
from swarm_env.cli import (
    ArgumentParser,
    add_bench_flags,
    bench_output,
    choice_list,
    run_cli,
)

RESULTS = Path(__file__).with_name("RESULTS_TORCH.md")  # the committed record
RUNS = Path("runs") / "bench"


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    parser = ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default=None,
                        help="torch device: cpu, cuda or cuda:<index> (default cuda; "
                             "--quick: cpu)")
    parser.add_argument("--dtype", default="float32", choices=("float32", "float64"))
    parser.add_argument("--compile", type=choice_list(bench.MODES), default=None,
                        help=f"torch modes among {','.join(bench.MODES)} (default all on "
                             "cuda, eager on cpu)")
    parser.add_argument("--peers", type=choice_list(bench.PEERS, none="none"), default=None,
                        help="comma-separated peers among numba,vmas (default both on "
                             "cuda, numba on cpu); 'none' for none")
    add_bench_flags(parser, "bench/RESULTS_TORCH.md", repeats=3, seconds=1.0,
                    quick="tiny run (smoke test), on the CPU unless --device says otherwise",
                    sizes="batch sizes B (default 1024,4096,16384,65536 on cuda; 1,64,256 "
                          "on cpu)")
    return parser


def main(argv=None) -> dict:
    """Run the benchmark (``--help``); returns the measured rates."""
    parser = build_parser()
    args = parser.parse_args(argv)
    device = args.device or ("cpu" if args.quick else "cuda")
    try:
        bench.check_device(device, args.dtype)
    except ValueError as exc:
        parser.error(f"--device {device}: {exc}")
    output = bench_output(parser, args, "bench_torch", RESULTS, RUNS)
    gpu = device.startswith("cuda")
    if args.quick:
        sizes, repeats, seconds = args.sizes or [2], 1, 0.05
    else:
        sizes = args.sizes or ([1024, 4096, 16384, 65536] if gpu else [1, 64, 256])
        repeats, seconds = args.repeats, args.seconds
    modes = args.compile or (list(bench.MODES) if gpu else ["eager"])
    peers = args.peers if args.peers is not None else ["numba", "vmas"] if gpu else ["numba"]
    for peer in peers:
        harness.require_peer(peer, bench.PEER_HINT)
    if args.threads is not None:
        harness.set_threads(args.threads)
    load_before, started = harness.load(), time.perf_counter()
    result = bench.measure(sizes, device, args.dtype, modes, peers, repeats, seconds)
    elapsed = time.perf_counter() - started
    lines = bench.report(result, modes, peers, device, args.dtype, repeats,
                         harness.command("bench/bench_torch.py", argv), load_before, elapsed)
    harness.publish(lines, output)
    return result


if __name__ == "__main__":
    sys.exit(run_cli(main))
