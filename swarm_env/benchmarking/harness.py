"""The bench harness: timing, peers and the record every benchmark's results file keeps.

Timings are medians over repeats (:func:`interleaved`), or the best of a few for the
training benchmarks (:func:`best_rate`); compare the ratios of entries measured in the
same run rather than absolute numbers. :func:`require_peer` imports a peer a benchmark
asked for, or raises an ImportError that says how to install it or leave it out.
"""

from __future__ import annotations

import datetime
import importlib
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Mapping
from importlib import metadata
from pathlib import Path

N = 36
"""Agents per swarm in every benchmark (the paper's 6 x 6 formation)."""

VERSIONED = ("swarm-env", "numpy", "numba", "torch", "stable-baselines3", "supersuit",
             "pettingzoo", "mpe2", "vmas")
"""The packages whose versions a results file records by default."""


def interleaved(entries: Mapping[str, Callable[[], object]], repeats: int,
                seconds: float) -> dict[str, float]:
    """Median seconds per call of each ``entries`` callable, interleaved per repeat.

    Each callable is first timed once (warm-up) to pick how many calls fill ``seconds``.
    """
    calls = {}
    for name, func in entries.items():
        t0 = time.perf_counter()
        func()
        calls[name] = max(1, int(seconds / max(time.perf_counter() - t0, 1e-6)))
    samples: dict[str, list[float]] = {name: [] for name in entries}
    for _ in range(repeats):
        for name, func in entries.items():
            t0 = time.perf_counter()
            for _ in range(calls[name]):
                func()
            samples[name].append((time.perf_counter() - t0) / calls[name])
    return {name: statistics.median(s) for name, s in samples.items()}


def best_rate(fn: Callable[[], object], steps: int, repeats: int) -> tuple[float, float]:
    """Best of ``repeats`` runs of ``fn()`` (``steps`` env steps): (env-steps/s, CPU ms/step)."""
    best_wall, best_cpu = float("inf"), float("inf")
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), os.times()
        fn()
        c1 = os.times()
        best_wall = min(best_wall, time.perf_counter() - t0)
        best_cpu = min(best_cpu, c1.user + c1.system - c0.user - c0.system)
    return steps / best_wall, best_cpu / steps * 1e3


def warm_up(func: Callable[[], object], calls: int = 2) -> tuple[float, object]:
    """Seconds of ``calls`` calls of ``func`` (the first one compiles) and the last result."""
    t0 = time.perf_counter()
    for _ in range(calls):
        out = func()
    return time.perf_counter() - t0, out


def require_peer(name: str, hint: str = "pip install -e '.[bench]', or pass --no-peers"):
    """Import the peer module ``name``; an ImportError naming it and ``hint`` if it fails."""
    try:
        return importlib.import_module(name)
    except ImportError as exc:
        raise ImportError(f"the benchmark peer {name!r} was asked for but does not import "
                          f"({exc}): {hint}") from None


def set_threads(count: int) -> None:
    """Run numba and torch with ``count`` threads each."""
    import numba
    import torch
    numba.set_num_threads(count)
    torch.set_num_threads(count)


# ---------------------------------------------------------------------- the record
def versions(names=VERSIONED) -> dict[str, str]:
    """Python's and the installed versions of the packages ``names`` the numbers depend on."""
    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def machine() -> str:
    """CPU model, core count and OS of this machine."""
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} logical cores, {platform.system()} {platform.machine()}"


def load() -> str:
    """1-minute load average (how busy the machine was), or 'n/a'."""
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:
        return "n/a"


def threads() -> str:
    """Thread counts of numba and torch (the two parallel runtimes in play)."""
    import numba
    text = f"numba {numba.get_num_threads()} threads"
    if "torch" in sys.modules:
        text += f", torch {sys.modules['torch'].get_num_threads()} threads"
    return text


def fmt(x: float | None, digits: int = 0) -> str:
    """``x`` with thousands separators and ``digits`` decimals; '-' for None."""
    return "-" if x is None else f"{x:,.{digits}f}"


def command(script: str, argv: list[str] | None) -> str:
    """The command line of a run: ``python <script>`` and its arguments."""
    return " ".join([f"python {script}", *(sys.argv[1:] if argv is None else argv)])


def header(title: str, command_line: str, elapsed: float, load_before: str,
           thread_text: str, names=VERSIONED, device: str | None = None) -> list[str]:
    """The first lines of a results file: title, command, date and run time (s), machine
    with its load before and after and ``thread_text``, ``device`` (a line, when given)
    and the versions of ``names``; then a blank line."""
    lines = [f"# {title}", "",
             f"Command: `{command_line}`  ",
             f"Date: {datetime.datetime.now().isoformat(timespec='seconds')}, run time "
             f"{elapsed:.0f} s  ",
             f"Machine: {machine()}; load average {load_before} before, {load()} after; "
             f"{thread_text}  "]
    if device is not None:
        lines.append(f"{device}  ")
    return lines + ["Versions: " + ", ".join(f"{k} {v}" for k, v in versions(names).items()),
                    ""]


def results_path(name: str, record: Path, runs: Path, output: Path | None,
                 update_record: bool, quick: bool) -> Path | None:
    """Where a run's results go: the committed ``record`` if ``update_record``, else
    ``output``, else none for a quick run, else a new ``runs/<name>-<stamp>.md``."""
    if update_record:
        return record
    if output is not None:
        return output
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return None if quick else runs / f"{name}-{stamp}.md"


def publish(lines: list[str], output: Path | None) -> None:
    """Print the report and write it to ``output`` (when there is one)."""
    print("\n".join(lines))
    if output is not None:
        output.parent.mkdir(parents=True, exist_ok=True)
        output.write_text("\n".join(lines) + "\n")
        print(f"\nwritten to {output}")
