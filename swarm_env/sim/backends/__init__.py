"""Backends of the batched engine: the per-step array work behind one interface.

One sub-package per backend, each exporting its :class:`~.base.Backend` subclass:

- :mod:`.numpy`: the readable, vectorised reference;
- :mod:`.numba`: compiled per-swarm kernels, the default when numba is installed;
- :mod:`.torch`: tensors on a CPU or a GPU (imports torch, so torch stays optional).

:data:`BACKENDS` is the registry, name -> (sub-package, class name); a backend's package is
imported only when a config asks for it. :func:`make_backend` builds the one a config asks
for (``backend="auto"`` picks numba when it imports). See :mod:`.base` for the interface a
new backend implements and docs/design.md, section 3, for what adding one takes.
"""

from __future__ import annotations

import importlib
from typing import NamedTuple

from swarm_env.config import EnvConfig
from swarm_env.parameters import BACKENDS as CONFIG_BACKENDS
from swarm_env.sim.backends.base import Backend, Grid
from swarm_env.sim.physics import numba_available


class BackendEntry(NamedTuple):
    """Where a backend lives: its sub-package and the Backend subclass it exports."""

    module: str
    attribute: str


BACKENDS: dict[str, BackendEntry] = {
    "numpy": BackendEntry("swarm_env.sim.backends.numpy", "NumpyBackend"),
    "numba": BackendEntry("swarm_env.sim.backends.numba", "NumbaBackend"),
    "torch": BackendEntry("swarm_env.sim.backends.torch", "TorchBackend"),
}
"""The backend registry: ``EnvConfig.backend`` name -> :class:`BackendEntry`."""

if {"auto", *BACKENDS} != set(CONFIG_BACKENDS):
    raise RuntimeError("the backend registry and parameters.BACKENDS disagree")


def resolve_backend(name: str) -> str:
    """The backend ``name`` stands for: ``auto`` is numba when importable, else numpy."""
    if name == "auto":
        return "numba" if numba_available() else "numpy"
    if name not in BACKENDS:
        raise ValueError(f"unknown backend {name!r}: use 'auto' or one of {sorted(BACKENDS)}")
    return name


def backend_class(name: str) -> type[Backend]:
    """The class of backend ``name`` (importing its sub-package on first use)."""
    entry = BACKENDS[resolve_backend(name)]
    return getattr(importlib.import_module(entry.module), entry.attribute)


def make_backend(config: EnvConfig, num_swarms: int, grid: Grid | None = None) -> Backend:
    """The backend of ``config.backend`` for ``num_swarms`` swarms."""
    cls = backend_class(config.backend)
    return cls(config, num_swarms, Grid.of(config) if grid is None else grid)


__all__ = ["BACKENDS", "Backend", "BackendEntry", "Grid", "backend_class", "make_backend",
           "numba_available", "resolve_backend"]
