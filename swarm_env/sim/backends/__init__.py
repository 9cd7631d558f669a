"""Backends of the batched engine: the per-step array work behind one interface.

``numpy`` is the readable reference, ``numba`` the compiled default (when numba is
installed), ``torch`` tensors on a CPU or a GPU (:mod:`.torch_backend`, imported only when
a config asks for it, so torch stays optional); :func:`make_backend` builds the one a
config asks for (``backend="auto"`` picks numba when it imports). See :mod:`.base` for the
interface a new backend implements.
"""

from __future__ import annotations

import importlib

from swarm_env.config import EnvConfig
from swarm_env.sim.backends.base import Backend, Grid
from swarm_env.sim.backends.numba_backend import NumbaBackend, numba_available
from swarm_env.sim.backends.numpy_backend import NumpyBackend

BACKENDS: dict[str, type[Backend]] = {"numpy": NumpyBackend, "numba": NumbaBackend}
LAZY_BACKENDS = {"torch": ("swarm_env.sim.backends.torch_backend", "TorchBackend")}


def resolve_backend(name: str) -> str:
    """The backend ``name`` stands for: ``auto`` is numba when importable, else numpy."""
    if name == "auto":
        return "numba" if numba_available() else "numpy"
    if name not in BACKENDS and name not in LAZY_BACKENDS:
        raise ValueError(f"unknown backend {name!r}: use 'auto' or one of "
                         f"{sorted([*BACKENDS, *LAZY_BACKENDS])}")
    return name


def backend_class(name: str) -> type[Backend]:
    """The class of backend ``name`` (importing the module of a lazy one, e.g. torch)."""
    name = resolve_backend(name)
    if name in LAZY_BACKENDS:
        module, attribute = LAZY_BACKENDS[name]
        return getattr(importlib.import_module(module), attribute)
    return BACKENDS[name]


def make_backend(config: EnvConfig, num_swarms: int, grid: Grid | None = None) -> Backend:
    """The backend of ``config.backend`` for ``num_swarms`` swarms."""
    cls = backend_class(config.backend)
    return cls(config, num_swarms, Grid.of(config) if grid is None else grid)


__all__ = ["BACKENDS", "LAZY_BACKENDS", "Backend", "Grid", "backend_class", "make_backend",
           "resolve_backend"]
