"""Throughput of the communication model and the local observation against the global one.

Entries per batch size B (N = 36, random actions, no episode ends while timing; one
engine ``step`` plus ``observations`` each: :func:`swarm_env.benchmarking.env.engine_step`):

- ``global``: the defaults (perfect links, the global observation), the reference;
- ``local``: ``observation="local"``, so the knowledge tables flood the swarm every step
  (latency 0);
- ``degraded``: the local observation over lossy, late links (packet loss 0.3, latency 5,
  hold 5: knowledge tables in flight) with a jamming zone over part of the formation.

The goal (issue 23): engine steps/s with the local observation at least 0.5x the global
observation's at B = 1024. :func:`measure` times the entries of one B interleaved
(:mod:`.harness`), :func:`report` writes the markdown of ``bench/RESULTS_COMM.md``.
"""

from __future__ import annotations

from swarm_env.benchmarking.env import engine_step
from swarm_env.benchmarking.harness import fmt, header, interleaved

JAM = {"time": 0.0, "duration": 1e6, "centre": (25.0, 25.0), "radius": 12.0,
       "velocity": (4.0, 4.0)}  # over the middle of the formation, flying with it
MODES = {
    "global": {},
    "local": {"observation": "local"},
    "degraded": {"observation": "local",
                 "comm": {"packet_loss": 0.3, "latency": 5, "hold": 5},
                 "strikes": {"jamming": [JAM]}},
}
"""Entry name -> the ``make_config`` keywords on top of the timed settings."""
GOAL = 0.5  # local / global engine steps/s at B = 1024


def comm_step(num_swarms: int, mode: str, backend: str = "auto"):
    """One batched ``step`` plus ``observations`` of ``num_swarms`` swarms in ``mode``."""
    return engine_step(num_swarms, backend, **MODES[mode])


def measure(sizes: list[int], repeats: int, seconds: float,
            modes=tuple(MODES)) -> list[dict]:
    """One row per batch size B: env-steps/s of each mode and each mode / global."""
    rows = []
    for b in sizes:
        t = interleaved({mode: comm_step(b, mode) for mode in modes}, repeats, seconds)
        row = {"B": b, **{mode: b / t[mode] for mode in modes}}
        row.update({f"{mode}/global": t["global"] / t[mode] for mode in modes
                    if mode != "global" and "global" in t})
        rows.append(row)
    return rows


def report(rows: list[dict], command: str, repeats: int, load_before: str, elapsed: float,
           thread_text: str) -> list[str]:
    """Markdown lines of the table (``bench/RESULTS_COMM.md``)."""
    modes = [m for m in MODES if m in rows[0]]
    out = header("swarm-env communication benchmark", command, elapsed, load_before,
                 thread_text) + [
        "Random actions, N = 36 agents, engine step + observations, no episode ends while "
        f"timing; medians of {repeats} interleaved repeats. `global`: the defaults; `local`: "
        "observation='local' (knowledge flooded every step); `degraded`: local over packet "
        "loss 0.3, latency 5, hold 5 and a jamming zone over the formation's middle.",
        "",
        "| B | " + " | ".join(f"{m} env-steps/s" for m in modes) + " | "
        + " | ".join(f"{m} / global" for m in modes if m != "global") + " |",
        "|---:|" + "---:|" * (2 * len(modes) - 1)]
    for r in rows:
        out.append(f"| {r['B']} | " + " | ".join(fmt(r[m]) for m in modes) + " | "
                   + " | ".join(f"{r[f'{m}/global']:.2f}x" for m in modes if m != "global")
                   + " |")
    out += ["", f"Goal: local / global >= {GOAL}x at B = 1024."]
    return out


__all__ = ["GOAL", "MODES", "comm_step", "measure", "report"]
