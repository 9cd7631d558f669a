"""Throughput of the torch backend next to numba and VMAS, and where its time goes.

    # the GPU run (docs/backends.md): torch on CUDA at B = 1,024 ... 65,536 (eager, compiled,
    # CUDA graphs) next to VMAS navigation on the same GPU and numba on this machine's cores
    python bench/bench_torch.py --device cuda
    # torch on the CPU against numba on the CPU (one thread each, small B)
    python bench/bench_torch.py --device cpu --threads 1 --sizes 1,64,256,1024
    python bench/bench_torch.py --quick                 # seconds: smoke test, writes nothing

Entries per batch size B (N = 36 agents, random actions, no episode ends while timing:
strikes off, and the ground and the flight envelope off so that random actions kill
nobody however long the timing runs; the rare branches, takeovers, topology changes and
repairs, therefore do not run):

- ``torch <mode>``: ``SwarmEngine.step(actions, host=False)`` plus
  ``observations(host=False)`` with ``backend="torch"`` on ``--device`` in ``--dtype``
  (actions already on the device; results stay there, as a TorchRL env would use them),
  for each ``--compile`` mode: ``eager``, ``default`` (``torch.compile`` of the step stages,
  ``TorchBackend.compile``) and ``reduce-overhead`` (the same with CUDA graphs);
- ``numba``: the same step and observations with the numba backend on this machine's CPU
  cores (host arrays), ``--threads`` threads;
- ``vmas``: VMAS ``navigation`` with 36 agents on ``--device`` (``world_spawning_x = y = 3``,
  as in bench/bench_env.py), one ``env.step``.

A peer named in ``--peers`` that does not import is an error. Then, for the first B, where
the time goes: milliseconds and kernels (GPU) or operator calls (CPU, each one kernel
launch on a GPU) per step in prepare, physics, update and observations. Timings are
medians of interleaved repeats (bench/bench_env.py); on a GPU every timed call ends with
``torch.cuda.synchronize()``. Results go to a new file in ``runs/bench/`` unless
``--output`` names one or ``--update-record`` asks for the committed record
``bench/RESULTS_TORCH.md``.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import sys
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_env import (  # noqa: E402
    RUNS,
    TIMED,
    engine_step,
    interleaved,
    load,
    machine,
    publish,
    sizes_arg,
    versions,
)

from swarm_env.cli import check_output, run_cli  # noqa: E402
from swarm_env.config import make_config  # noqa: E402
from swarm_env.sim.engine import SwarmEngine  # noqa: E402

N = 36
RESULTS = Path(__file__).with_name("RESULTS_TORCH.md")  # the committed record
SETTINGS = TIMED  # bench_env's: endless episodes, no ground, no envelope
MODES = ("eager", "default", "reduce-overhead")


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        import torch
        torch.cuda.synchronize()


def torch_engine(num_swarms: int, device: str, dtype: str, mode: str):
    """A reset torch-backend engine, compiled in ``mode``, and its timed step."""
    import torch
    engine = SwarmEngine(make_config(backend="torch", device=device, dtype=dtype, **SETTINGS),
                         num_swarms)
    if mode != "eager":
        engine.backend.compile(None if mode == "default" else mode, dynamic=True)
    engine.reset(seeds=0)
    gen = torch.Generator(device=device).manual_seed(0)
    pool = torch.rand((4, num_swarms, N, 3), generator=gen, device=device,
                      dtype=engine.backend.dtype) * 2 - 1
    count = [0]

    def step():
        engine.step(pool[count[0] % len(pool)], host=False)
        engine.observations(host=False)
        count[0] += 1
        _sync(device)

    return engine, step


def vmas_step(num_envs: int, device: str):
    """One VMAS ``navigation`` step, N = 36, ``num_envs`` envs on ``device``."""
    import vmas
    env = vmas.make_env("navigation", num_envs=num_envs, device=device,
                        continuous_actions=True, seed=0, n_agents=N, world_spawning_x=3,
                        world_spawning_y=3)
    actions = [env.get_random_action(agent) for agent in env.agents]

    def step():
        env.step(actions)
        _sync(device)

    return step


def check_peers(peers: list[str]) -> None:
    """Every requested peer must import: a missing one is an error, not a silent gap."""
    for peer in peers:
        try:
            importlib.import_module(peer)
        except ImportError as exc:
            raise SystemExit(f"bench_torch: peer {peer!r} was requested (--peers) but does "
                             f"not import: {exc}") from None


def timed(func, warmup: int = 2) -> tuple[float, object]:
    """Seconds of ``warmup`` calls of ``func`` (the first one compiles) and the last result."""
    t0 = time.perf_counter()
    for _ in range(warmup):
        out = func()
    return time.perf_counter() - t0, out


def breakdown(engine, device: str, steps: int = 3) -> dict[str, dict[str, float]]:
    """Milliseconds and kernel launches (GPU) or operator calls (CPU) per step, by phase."""
    import torch
    from torch.profiler import ProfilerActivity, profile
    backend, B = engine.backend, engine.num_swarms
    actions = torch.zeros((B, N, 3), dtype=backend.dtype, device=device)
    phases = {"prepare": lambda: backend.prepare(actions), "physics": backend.advance,
              "update": backend.update, "observations": lambda: engine.observations(
                  host=False)}
    gpu = device.startswith("cuda")
    out = {}
    for name, func in phases.items():
        func()
        _sync(device)
        t0 = time.perf_counter()
        for _ in range(steps):
            func()
        _sync(device)
        ms = (time.perf_counter() - t0) / steps * 1e3
        activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if gpu else [])
        with profile(activities=activities) as prof:
            func()
            _sync(device)
        events = prof.events()
        if gpu:
            launches = sum(1 for e in events if e.device_type.name == "CUDA")
        else:  # leaf aten operators: each is one kernel launch when run on a GPU
            launches = sum(1 for e in events if e.name.startswith("aten::") and not any(
                c.name.startswith("aten::") for c in e.cpu_children))
        out[name] = {"ms": ms, "launches": launches}
    return out


def main(argv=None) -> dict:
    """Run the benchmark (``--help``); returns the measured rates."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda", help="torch device (default cuda)")
    parser.add_argument("--dtype", default="float32", choices=("float32", "float64"))
    parser.add_argument("--sizes", type=sizes_arg, default=None,
                        help="batch sizes B (default 1024,4096,16384,65536 on cuda; "
                             "1,64,256 on cpu)")
    parser.add_argument("--compile", type=_modes, default=None,
                        help=f"torch modes among {','.join(MODES)} (default all on cuda, "
                             "eager on cpu)")
    parser.add_argument("--peers", default=None,
                        help="comma-separated peers among numba,vmas (default both on "
                             "cuda, numba on cpu); 'none' for none")
    parser.add_argument("--threads", type=int, default=None,
                        help="numba and torch CPU threads (default: the libraries' own)")
    parser.add_argument("--repeats", type=int, default=3, help="timed repeats per entry")
    parser.add_argument("--seconds", type=float, default=1.0,
                        help="target seconds per timed repeat of an entry")
    parser.add_argument("--quick", action="store_true", help="tiny CPU run (smoke test)")
    parser.add_argument("--output", type=Path, default=None,
                        help="markdown results file (default: a new file in runs/bench/; "
                             "--quick: none)")
    parser.add_argument("--update-record", action="store_true",
                        help="write the committed record bench/RESULTS_TORCH.md")
    args = parser.parse_args(argv)
    if args.repeats < 1 or args.seconds <= 0:
        parser.error("--repeats must be >= 1 and --seconds > 0")
    if args.update_record and args.output is not None:
        parser.error("--update-record writes bench/RESULTS_TORCH.md: give it or --output, "
                     "not both")
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    output = RESULTS if args.update_record else args.output if args.output is not None \
        else None if args.quick else RUNS / f"bench_torch-{stamp}.md"
    check_output(parser, "--output", None if output is None else str(output), suffix=".md")
    import torch
    if args.quick:
        args.device = "cpu"
    gpu = args.device.startswith("cuda")
    if gpu and not torch.cuda.is_available():
        raise SystemExit(f"bench_torch: --device {args.device} but torch {torch.__version__} "
                         "sees no CUDA device (docs/backends.md has the CUDA install line)")
    if args.quick:
        sizes, repeats, seconds = args.sizes or [2], 1, 0.05
    else:
        sizes = args.sizes or ([1024, 4096, 16384, 65536] if gpu else [1, 64, 256])
        repeats, seconds = args.repeats, args.seconds
    modes = args.compile or (list(MODES) if gpu else ["eager"])
    peers = (["numba", "vmas"] if gpu else ["numba"]) if args.peers is None else [
        p for p in args.peers.split(",") if p and p != "none"]
    unknown = set(peers) - {"numba", "vmas"}
    if unknown:
        parser.error(f"--peers: unknown {sorted(unknown)}; choose among numba, vmas")
    check_peers(peers)
    if args.threads is not None:
        import numba
        numba.set_num_threads(args.threads)
        torch.set_num_threads(args.threads)
    load_before, started = load(), time.perf_counter()

    rows, compile_s, first_engines = [], {}, {}
    for b in sizes:
        entries, row = {}, {"B": b}
        for mode in modes:
            try:
                engine, step = torch_engine(b, args.device, args.dtype, mode)
                compile_s[(mode, b)], _ = timed(step)
                entries[f"torch {mode}"] = step
                if b == sizes[0]:
                    first_engines[mode] = engine
            except torch.cuda.OutOfMemoryError:
                row[f"torch {mode}"] = "out of memory"
                torch.cuda.empty_cache()
            except Exception as exc:  # an experimental mode failing must not lose the run
                traceback.print_exc()
                row[f"torch {mode}"] = f"failed ({type(exc).__name__})"
        if "numba" in peers:
            entries["numba"] = engine_step(b, backend="numba")
        if "vmas" in peers:
            try:
                entries["vmas"] = vmas_step(b, args.device)
                entries["vmas"]()
            except torch.cuda.OutOfMemoryError:
                entries.pop("vmas", None)
                row["vmas"] = "out of memory"
                torch.cuda.empty_cache()
        t = interleaved(entries, repeats, seconds)
        row.update({name: b * N / value for name, value in t.items()})
        rows.append(row)
        print(row, flush=True)
    where = {mode: breakdown(engine, args.device) for mode, engine in first_engines.items()}
    elapsed = time.perf_counter() - started
    lines = report(rows, where, compile_s, modes, peers, args, argv, load_before, elapsed,
                   sizes[0])
    publish(lines, output)
    return {"rows": rows, "breakdown": where, "compile_s": compile_s}


def _modes(text: str) -> list[str]:
    modes = [m for m in text.split(",") if m]
    if not modes or set(modes) - set(MODES):
        raise argparse.ArgumentTypeError(f"--compile wants modes among {','.join(MODES)}; "
                                         f"got {text!r}")
    return modes


def _device_text(device: str) -> str:
    import torch
    if device.startswith("cuda"):
        p = torch.cuda.get_device_properties(torch.device(device))
        major, minor = torch.cuda.get_device_capability(torch.device(device))
        return (f"{p.name}, {p.total_memory / 2**30:.0f} GiB, compute capability "
                f"{major}.{minor}, CUDA {torch.version.cuda}")
    return "CPU"


def _fmt(x) -> str:
    return x if isinstance(x, str) else ("-" if x is None else f"{x:,.0f}")


def report(rows, where, compile_s, modes, peers, args, argv, load_before, elapsed,
           first_b) -> list[str]:
    """Markdown lines of the results."""
    import torch
    cmd = " ".join(["python bench/bench_torch.py", *(sys.argv[1:] if argv is None else argv)])
    threads = f"torch {torch.get_num_threads()} threads"
    if "numba" in peers:
        import numba
        threads = f"numba {numba.get_num_threads()} threads, " + threads
    names = [f"torch {m}" for m in modes] + peers
    out = [
        "# torch backend benchmark", "",
        f"Command: `{cmd}`  ",
        f"Date: {datetime.datetime.now().isoformat(timespec='seconds')}, run time "
        f"{elapsed:.0f} s  ",
        f"Machine: {machine()}; load average {load_before} before, {load()} after; "
        f"{threads}  ",
        f"Device: `{args.device}` ({_device_text(args.device)}), dtype {args.dtype}  ",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in versions().items()), "",
        "Agent-steps/s (B swarms x 36 agents per step / s), random actions, no deaths, no "
        f"strikes; medians of {args.repeats if not args.quick else 1} interleaved repeats. "
        "torch: engine.step(host=False) + observations(host=False); numba: the same on the "
        "host; vmas: navigation, 36 agents, env.step.", "",
        "| B | " + " | ".join(names) + " | " + " | ".join(
            f"{n} / {p}" for n in names if n.startswith("torch") for p in peers) + " |",
        "|---:|" + "---:|" * (len(names) + len(peers) * len(modes))]
    for r in rows:
        ratios = []
        for n in names:
            if not n.startswith("torch"):
                continue
            for p in peers:
                a, b = r.get(n), r.get(p)
                ok = isinstance(a, float) and isinstance(b, float)
                ratios.append(f"{a / b:.2f}x" if ok else "-")
        out.append(f"| {r['B']} | " + " | ".join(_fmt(r.get(n)) for n in names) + " | "
                   + " | ".join(ratios) + " |")
    if compile_s:
        out += ["", "First two steps (compilation included), seconds: " + ", ".join(
            f"{m} B={b}: {s:.1f}" for (m, b), s in compile_s.items())]
    gpu = args.device.startswith("cuda")
    for mode, phases in where.items():
        unit = "GPU kernels" if gpu else ("aten operator calls (GPU kernel launches in eager "
                                          "mode)" if mode == "eager" else "aten operator "
                                          "calls outside the compiled kernels")
        out += ["", f"## Where the time goes (torch {mode}, B = {first_b})", "",
                f"| phase | ms per step | {unit} per step |", "|---|---:|---:|"]
        for name, v in phases.items():
            out.append(f"| {name} | {v['ms']:.2f} | {v['launches']} |")
        total = sum(v["launches"] for v in phases.values())
        out.append(f"| total | {sum(v['ms'] for v in phases.values()):.2f} | {total} |")
    return out


if __name__ == "__main__":
    sys.exit(run_cli(main))
