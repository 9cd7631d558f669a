"""Physics stepping of many UAVs at once: RK4 on eq. 2 with the eq. 21 inner loop.

:func:`integrate` advances ``(M, 12)`` states (``M`` = swarms x UAVs, flattened) by
``substeps`` RK4 steps of ``sim_dt`` with the command held (zero-order hold over the control
period). Two backends run the *same* model source from :mod:`swarm_env.sim.dynamics`:

- ``numpy``: vectorised over the UAVs, a Python loop over the substeps only;
- ``numba``: the same functions compiled and fused into one loop per UAV (parallel over
  UAVs from ``PARALLEL_FROM_UAVS`` on, serial below), JIT-compiled on first use and cached
  on disk (``NUMBA_CACHE_DIR`` to move the cache).

Dead UAVs (``alive == False``) are left untouched by both backends.
"""

from __future__ import annotations

import numpy as np

from swarm_env.sim import dynamics
from swarm_env.sim.jit import njit_cached, numba

_HELPERS = ("_sat", "_attitude_law", "_inputs", "_rates", "_axpy", "_rk4_combine",
            "_disturbance", "_energy", "_rk4_substep")


def numba_available() -> bool:
    """Whether the compiled backend can be used."""
    return numba is not None


def _integrate_numpy(state, cmd, alive, t, pcos, psin, mode, substeps, dt, amp, omega, p,
                     energy):
    idx = np.flatnonzero(alive)
    if idx.size == 0:
        return
    s = tuple(state[idx].T.copy())
    c = tuple(cmd[idx].T)
    pc, ps = pcos[idx].T, psin[idx].T
    t0 = t[idx]
    acc = np.zeros(idx.size)
    for k in range(substeps):
        s, de = dynamics._rk4_substep(s, c, mode, t0 + k * dt, dt, amp, omega, pc, ps, p)
        acc += de
    state[idx] = np.stack(s, axis=1)
    energy[idx] += acc


def _fused_kernel(state, cmd, alive, t, pcos, psin, mode, substeps, dt, amp, omega, p, energy):
    """All substeps of every alive UAV, one UAV per loop iteration (compiled by numba)."""
    for i in numba.prange(state.shape[0]):
        if not alive[i]:
            continue
        s = (state[i, 0], state[i, 1], state[i, 2], state[i, 3], state[i, 4],
             state[i, 5], state[i, 6], state[i, 7], state[i, 8], state[i, 9],
             state[i, 10], state[i, 11])
        c = (cmd[i, 0], cmd[i, 1], cmd[i, 2], cmd[i, 3])
        pc = pcos[i]
        ps = psin[i]
        acc = 0.0
        for k in range(substeps):
            s, de = _numba_substep(s, c, mode, t[i] + k * dt, dt, amp, omega, pc, ps, p)
            acc += de
        for j in range(12):
            state[i, j] = s[j]
        energy[i] += acc


_numba_substep = None  # the compiled dynamics._rk4_substep, set by _get_numba_kernel
_numba_kernels: dict[bool, object] = {}

# UAVs from which the parallel build pays for its thread start-up.
PARALLEL_FROM_UAVS = 1024


def _get_numba_kernel(parallel: bool = True):
    """Compile the dynamics helpers with numba, wired to each other, and the fused loop.

    The kernel is a module-level function (a closure would miss numba's disk cache and
    recompile in every process); :func:`swarm_env.sim.jit.njit_cached` keeps the cache of the
    parallel and the serial build apart and in step with ``dynamics.py``.
    """
    global _numba_substep
    if parallel not in _numba_kernels:
        if _numba_substep is None:
            namespace = dict(vars(dynamics))
            for name in _HELPERS:
                namespace[name] = njit_cached(getattr(dynamics, name), namespace=namespace)
            _numba_substep = namespace["_rk4_substep"]
        _numba_kernels[parallel] = njit_cached(_fused_kernel, parallel=parallel)
    return _numba_kernels[parallel]


def integrate(state: np.ndarray, cmd: np.ndarray, alive: np.ndarray, t: np.ndarray,
              phase_cos: np.ndarray, phase_sin: np.ndarray, mode: int, substeps: int,
              dt: float, amplitude: float, frequency: float, params: np.ndarray,
              energy: np.ndarray, backend: str = "numpy") -> None:
    """Advance UAV states in place by ``substeps`` RK4 steps of ``dt`` seconds.

    Shapes: ``state`` (M, 12) float64, ``cmd`` (M, 4) (see ``dynamics.MODE_*``),
    ``alive`` (M,) bool, ``t`` (M,) start time of each UAV's episode clock (s),
    ``phase_cos``/``phase_sin`` (M, 6) disturbance phases, ``energy`` (M,) accumulates
    the integral of ``|U|^2`` (m^2/s^3 and rad^2/s^3). ``params`` from ``dynamics.pack_params``.
    """
    args = (state, cmd, alive, t, phase_cos, phase_sin, int(mode), int(substeps), float(dt),
            float(amplitude), float(frequency), params, energy)
    if backend == "numba":
        _get_numba_kernel(state.shape[0] >= PARALLEL_FROM_UAVS)(*args)
    else:
        _integrate_numpy(*args)
