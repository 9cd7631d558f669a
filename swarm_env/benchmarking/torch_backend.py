"""Throughput of the torch backend next to numba and VMAS, and where its time goes.

Entries per batch size B (N = 36 agents, random actions, no episode ends while timing:
strikes off, and the ground and the flight envelope off so that random actions kill
nobody however long the timing runs; the rare branches, takeovers, topology changes and
repairs, therefore do not run):

- ``torch <mode>``: ``SwarmEngine.step(actions, host=False)`` plus
  ``observations(host=False)`` with ``backend="torch"`` on a device in a dtype (actions
  already on the device; results stay there, as a TorchRL env would use them), for each
  compile mode: ``eager``, ``default`` (``torch.compile`` of the step stages,
  ``TorchBackend.compile``) and ``reduce-overhead`` (the same with CUDA graphs);
- ``numba``: the same step and observations with the numba backend on this machine's CPU
  cores (host arrays);
- ``vmas``: VMAS ``navigation`` with 36 agents on the device (``world_spawning_x = y = 3``,
  as in :mod:`.env`), one ``env.step``.

Then, for the first B, where the time goes (:func:`breakdown`): milliseconds and kernels
(GPU) or operator calls (CPU, each one kernel launch on a GPU) per step in prepare,
physics, update and observations. On a GPU every timed call ends with
``torch.cuda.synchronize()``. :func:`report` writes the markdown of
``bench/RESULTS_TORCH.md``.
"""

from __future__ import annotations

import time
import traceback

from swarm_env.benchmarking.env import TIMED, engine_step, vmas_step
from swarm_env.benchmarking.harness import N, header, interleaved, warm_up
from swarm_env.config import make_config
from swarm_env.sim.engine import SwarmEngine

SETTINGS = TIMED  # endless episodes, no ground, no envelope
MODES = ("eager", "default", "reduce-overhead")
PEERS = ("numba", "vmas")
PEER_HINT = "pip install -e '.[bench]', or leave it out of --peers"


def sync(device: str) -> None:
    """Wait for the GPU when ``device`` is a CUDA device."""
    if device.startswith("cuda"):
        import torch
        torch.cuda.synchronize()


def check_device(device: str, dtype: str) -> None:
    """ValueError naming the device unless the torch backend can run on it in ``dtype``."""
    make_config(backend="torch", device=device, dtype=dtype)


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
        sync(device)

    return engine, step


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
        sync(device)
        t0 = time.perf_counter()
        for _ in range(steps):
            func()
        sync(device)
        ms = (time.perf_counter() - t0) / steps * 1e3
        activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if gpu else [])
        with profile(activities=activities) as prof:
            func()
            sync(device)
        events = prof.events()
        if gpu:
            launches = sum(1 for e in events if e.device_type.name == "CUDA")
        else:  # leaf aten operators: each is one kernel launch when run on a GPU
            launches = sum(1 for e in events if e.name.startswith("aten::") and not any(
                c.name.startswith("aten::") for c in e.cpu_children))
        out[name] = {"ms": ms, "launches": launches}
    return out


def measure(sizes: list[int], device: str, dtype: str, modes: list[str], peers: list[str],
            repeats: int, seconds: float) -> dict:
    """Agent-steps/s per entry and B (``rows``; a mode that fails or runs out of memory
    is a text cell, the rest of the run goes on), the seconds of the first two steps per
    mode and B (``compile_s``) and the :func:`breakdown` of the first B per mode."""
    import torch
    rows, compile_s, first_engines = [], {}, {}
    for b in sizes:
        entries, row = {}, {"B": b}
        for mode in modes:
            try:
                engine, step = torch_engine(b, device, dtype, mode)
                compile_s[(mode, b)], _ = warm_up(step)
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
                entries["vmas"] = vmas_step(b, device, hint=PEER_HINT)
                entries["vmas"]()
            except torch.cuda.OutOfMemoryError:
                entries.pop("vmas", None)
                row["vmas"] = "out of memory"
                torch.cuda.empty_cache()
        t = interleaved(entries, repeats, seconds)
        row.update({name: b * N / value for name, value in t.items()})
        rows.append(row)
        print(row, flush=True)
    where = {mode: breakdown(engine, device) for mode, engine in first_engines.items()}
    return {"rows": rows, "breakdown": where, "compile_s": compile_s}


def device_text(device: str) -> str:
    """The GPU's name, memory, compute capability and CUDA version; 'CPU' on the CPU."""
    import torch
    if device.startswith("cuda"):
        p = torch.cuda.get_device_properties(torch.device(device))
        major, minor = torch.cuda.get_device_capability(torch.device(device))
        return (f"{p.name}, {p.total_memory / 2**30:.0f} GiB, compute capability "
                f"{major}.{minor}, CUDA {torch.version.cuda}")
    return "CPU"


def _cell(x) -> str:
    return x if isinstance(x, str) else ("-" if x is None else f"{x:,.0f}")


def report(result: dict, modes: list[str], peers: list[str], device: str, dtype: str,
           repeats: int, command: str, load_before: str, elapsed: float) -> list[str]:
    """Markdown lines of the results of :func:`measure`."""
    import torch
    rows, where, compile_s = result["rows"], result["breakdown"], result["compile_s"]
    thread_text = f"torch {torch.get_num_threads()} threads"
    if "numba" in peers:
        import numba
        thread_text = f"numba {numba.get_num_threads()} threads, " + thread_text
    names = [f"torch {m}" for m in modes] + peers
    out = header("torch backend benchmark", command, elapsed, load_before, thread_text,
                 device=f"Device: `{device}` ({device_text(device)}), dtype {dtype}") + [
        "Agent-steps/s (B swarms x 36 agents per step / s), random actions, no deaths, no "
        f"strikes; medians of {repeats} interleaved repeats. "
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
        out.append(f"| {r['B']} | " + " | ".join(_cell(r.get(n)) for n in names) + " | "
                   + " | ".join(ratios) + " |")
    if compile_s:
        out += ["", "First two steps (compilation included), seconds: " + ", ".join(
            f"{m} B={b}: {s:.1f}" for (m, b), s in compile_s.items())]
    gpu = device.startswith("cuda")
    first_b = rows[0]["B"]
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
