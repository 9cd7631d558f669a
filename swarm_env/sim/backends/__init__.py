"""Backends of the batched engine: the per-step array work behind one interface.

``numpy`` is the readable reference, ``numba`` the compiled default (when numba is
installed); :func:`make_backend` builds the one a config asks for (``backend="auto"``
picks numba when it imports). See :mod:`.base` for the interface a new backend implements.
"""

from __future__ import annotations

from swarm_env.config import EnvConfig
from swarm_env.sim.backends.base import Backend, Grid
from swarm_env.sim.backends.numba_backend import NumbaBackend, numba_available
from swarm_env.sim.backends.numpy_backend import NumpyBackend

BACKENDS: dict[str, type[Backend]] = {"numpy": NumpyBackend, "numba": NumbaBackend}


def resolve_backend(name: str) -> str:
    """The backend ``name`` stands for: ``auto`` is numba when importable, else numpy."""
    if name == "auto":
        return "numba" if numba_available() else "numpy"
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}: use 'auto' or one of {sorted(BACKENDS)}")
    return name


def make_backend(config: EnvConfig, num_swarms: int, grid: Grid | None = None) -> Backend:
    """The backend of ``config.backend`` for ``num_swarms`` swarms."""
    cls = BACKENDS[resolve_backend(config.backend)]
    return cls(config, num_swarms, Grid.of(config) if grid is None else grid)


__all__ = ["BACKENDS", "Backend", "Grid", "make_backend", "resolve_backend"]
