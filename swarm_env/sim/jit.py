"""numba compilation with a disk cache that cannot serve stale or mismatched code.

numba's disk cache (``cache=True``) checks only the source file of the compiled function:
a kernel in ``physics.py`` that inlines ``dynamics.py`` functions would keep running the
old physics after ``dynamics.py`` changed (numba's documented limitation), and its index
ignores target options, so a ``parallel=True`` and a serial build of one function share
an entry (numba#6845). :func:`njit_cached` compiles a renamed copy of the function whose
name carries a hash of every swarm_env source that compiled code reads and the parallel
flag: the cache file name changes with them, and an old entry is simply never found again.
"""

from __future__ import annotations

import functools
import hashlib
import sys
import types
from pathlib import Path

try:  # numba is a core dependency, but the numpy path keeps working without it
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None

# Every module whose functions or constants end up inside compiled code.
SOURCES = ("dynamics.py", "coverage.py", "observation.py", "reward.py", "geometry.py",
           "physics.py", "jit.py", "comm.py", "local_observation.py",
           "backends/numba/kernels.py", "backends/numba/geometry.py",
           "backends/numba/comm.py", "backends/numba/backend.py")


@functools.cache
def source_stamp() -> str:
    """Short content hash of the swarm_env sources that compiled code depends on."""
    digest = hashlib.sha256()
    here = Path(__file__).resolve().parent  # swarm_env/sim
    for name in SOURCES:
        digest.update((here / name).read_bytes())
    return digest.hexdigest()[:12]


@functools.cache
def launch_threads() -> None:
    """Start numba's thread pool now, keeping torch's thread count as it was.

    Started lazily inside the first parallel kernel, numba's OpenMP layer leaves the OpenMP
    thread count, which torch shares, at numba's own count: a training process that set
    ``torch.set_num_threads(1)`` ran its networks on 2 threads from the first env step on,
    and two such processes on 2 cores stalled each other's every op (a tanh of the actor
    took 10x its time)."""
    torch = sys.modules.get("torch")
    before = torch.get_num_threads() if torch is not None else None
    from numba.np.ufunc.parallel import _launch_threads

    _launch_threads()
    if torch is not None and torch.get_num_threads() != before:
        torch.set_num_threads(before)


def njit_cached(func, parallel: bool = False, namespace: dict | None = None):
    """``func`` compiled by numba (``cache=True``) under a name salted with the sources.

    ``namespace`` replaces the function's globals (how the physics wires the compiled
    dynamics helpers to each other); by default the function keeps its module's globals.
    """
    if numba is None:
        raise RuntimeError("compiled kernels need numba: pip install numba")
    name = f"{func.__name__}_{'parallel' if parallel else 'serial'}_{source_stamp()}"
    clone = types.FunctionType(func.__code__, func.__globals__ if namespace is None else
                               namespace, name, func.__defaults__, func.__closure__)
    clone.__qualname__ = name
    if parallel:
        launch_threads()
    return numba.njit(cache=True, parallel=parallel)(clone)



def compile_in_place(namespace: dict, kernels, helpers=()) -> None:
    """Swap ``kernels`` and the functions named ``helpers`` in a module's ``namespace`` for
    their compiled builds (compiled lazily, on first call); without numba nothing changes."""
    if numba is None:
        return
    for name in helpers:
        namespace[name] = njit_cached(namespace[name])
    for func in kernels:
        namespace[func.__name__] = njit_cached(func)
