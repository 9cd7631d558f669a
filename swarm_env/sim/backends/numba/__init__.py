"""The numba backend: compiled per-swarm kernels, one ``prange`` loop over swarms per step.

:mod:`.backend` (the drivers and :class:`NumbaBackend`), :mod:`.kernels` (actions,
envelope, rewards, accumulators, observations) and :mod:`.geometry` (frame, slot
takeovers, links, coverage); compiled on first use and cached on disk
(:func:`swarm_env.sim.jit.njit_cached`).
"""

from swarm_env.sim.backends.numba.backend import (
    PARALLEL_FROM,
    NumbaBackend,
    driver,
    observation_layout,
    pack_constants,
)

__all__ = ["PARALLEL_FROM", "NumbaBackend", "driver", "observation_layout", "pack_constants"]
