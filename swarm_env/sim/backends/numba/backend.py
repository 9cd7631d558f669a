"""The numba backend: the per-step work as compiled kernels, one ``prange`` loop over swarms.

The drivers below run the per-swarm kernels of :mod:`.kernels` and :mod:`.geometry` for
every swarm; the physics is the fused compiled integrator of :mod:`swarm_env.sim.physics`.
Every driver exists twice from one source: a ``parallel=True`` build for many swarms (from
``PARALLEL_FROM`` on) and a serial build for a few, where starting threads costs more than
the work. Kernels are compiled on first use and cached on disk
(:func:`swarm_env.sim.jit.njit_cached`; ``NUMBA_CACHE_DIR`` moves the cache).
``tests/test_kernels.py`` checks that this backend and the numpy reference
(:mod:`swarm_env.sim.backends.numpy`) give the same trajectories, observations, rewards and
metrics.
"""

from __future__ import annotations

import numpy as np

from swarm_env.sim import dynamics
from swarm_env.sim.backends.base import Backend, StepOutput
from swarm_env.sim.backends.numba import kernels as nk
from swarm_env.sim.backends.numba.comm import (
    LOCAL_BLOCKS,
    accumulate_comm,
    exchange,
    observe_local,
)
from swarm_env.sim.backends.numba.geometry import refresh, update_origin
from swarm_env.sim.backends.numba.kernels import (
    accumulate,
    envelope,
    observe,
    prepare,
    rewards,
)
from swarm_env.sim.jit import njit_cached, numba
from swarm_env.sim.local_observation import LOCAL_OBS_SLICES
from swarm_env.sim.observation import OBS_SLICES
from swarm_env.sim.reward import REWARD_TERMS

# Swarms from which the parallel build of a driver pays for its thread start-up.
PARALLEL_FROM = 32


def pack_constants(config) -> np.ndarray:
    """Float64 vector of the config values the kernels read (layout: ``kernels.C_*``)."""
    c = np.zeros(nk.NUM_CONSTANTS)
    c[nk.C_ROWS], c[nk.C_COLS] = config.rows, config.cols
    c[nk.C_SPACING], c[nk.C_ALTITUDE] = config.spacing, config.altitude
    c[nk.C_FILL_RADIUS], c[nk.C_FILL_TOL] = config.fill_radius, config.fill_altitude_tolerance
    c[nk.C_SIDE] = config.footprint_side
    c[nk.C_SCALES] = 1.0 if config.footprint_scales_with_altitude else 0.0
    c[nk.C_SAFE] = config.safe_distance
    c[nk.C_COMM] = -1.0 if config.comm_radius is None else config.comm_radius
    c[nk.C_DT], c[nk.C_RESTORED] = config.control_dt, config.restored_coverage
    c[nk.C_OBS_CLIP] = config.obs_clip
    c[nk.C_FVX], c[nk.C_FVY] = config.formation_velocity
    c[nk.C_MODE] = (dynamics.MODE_ATTITUDE if config.action_mode == "acceleration"
                    else dynamics.MODE_DIRECT)
    c[nk.C_ACCEL_XY], c[nk.C_ACCEL_Z] = config.accel_limit_xy, config.accel_limit_z
    c[nk.C_GRAVITY], c[nk.C_TORQUE] = config.quad.gravity, config.torque_limit
    c[nk.C_MAX_SPEED] = np.inf if config.max_speed is None else config.max_speed
    c[nk.C_GROUND] = -np.inf if config.ground_level is None else config.ground_level
    c[nk.C_ENVELOPE] = np.inf if config.envelope_radius is None else config.envelope_radius
    c[nk.C_LOSS], c[nk.C_LATENCY] = config.comm.packet_loss, config.comm.latency
    c[nk.C_HOLD] = config.comm.hold
    c[nk.C_SENSE] = config.comm.sensing_range(config.spacing)
    c[nk.C_KNOWLEDGE] = 1.0 if config.tracks_knowledge else 0.0
    for k, name in enumerate(REWARD_TERMS):
        c[nk.C_WEIGHTS + k] = getattr(config.reward, name)
    return c


def observation_layout() -> np.ndarray:
    """Start index of each block of ``kernels.OBS_BLOCKS`` in the observation, int64."""
    starts = np.array([OBS_SLICES[name].start for name in nk.OBS_BLOCKS], dtype=np.int64)
    nbr = [OBS_SLICES[f"neighbour_{d}"].start for d in ("+x", "-x", "+y", "-y")]
    if np.any(np.diff(nbr) != nk.NEIGHBOUR_BLOCK) or OBS_SLICES["nearest_hole"].stop != \
            starts[nk.O_HOLE] + 4:
        raise RuntimeError("observation layout no longer matches swarm_env.sim.backends")
    return starts


def local_layout() -> np.ndarray:
    """Start index of each block of ``comm.LOCAL_BLOCKS`` in the local observation."""
    return np.array([LOCAL_OBS_SLICES[name].start for name in LOCAL_BLOCKS], dtype=np.int64)


# ----------------------------------------------------------------------------- drivers
def _prepare_driver(actions, alive, state, g, c, clipped, cmd, receives, repair_slot,
                    repair_before):
    """Prepared step of all swarms; flat index of the first bad UAV or -1."""
    first_bad = np.empty(alive.shape[0], dtype=np.int64)
    for b in numba.prange(alive.shape[0]):
        first_bad[b] = prepare(b, actions, alive, state, g, c, clipped, cmd, receives,
                               repair_slot, repair_before)
    for b in range(alive.shape[0]):
        if first_bad[b] >= 0:
            return b * alive.shape[1] + first_bad[b]
    return -1


def _update_driver(a, m, caches, g, links, cm, c, offsets, rank, neighbours, clipped,
                   receives, repair_slot, repair_before, terms, out, lost):
    """After the physics and strikes: envelope, frame, geometry, rewards, accumulators."""
    step_x = c[nk.C_FVX] * c[nk.C_DT]
    step_y = c[nk.C_FVY] * c[nk.C_DT]
    for b in numba.prange(a.alive.shape[0]):
        envelope(b, a.state, a.alive, a.slot_of, a.origin, offsets, c, lost)
        update_origin(b, a.state, a.alive, a.slot_of, offsets, a.origin, a.frame_locked,
                      step_x, step_y, c)
        n_holes = refresh(b, a.state, a.alive, a.slot_of, a.origin, a.time, c, offsets, rank,
                          neighbours, g, links, caches.prev_alive, caches.connected,
                          caches.cut, caches.partitions, cm.jam)
        exchange(b, a.steps, a.time, g, links, neighbours, cm, c)
        rewards(b, g, c, clipped, receives, repair_slot, repair_before, terms, out)
        accumulate(b, g, c, n_holes, a.time, caches.prev_near, m.min_distance,
                   m.hole_seconds, m.hole_seconds_after_strike, m.first_strike_time,
                   m.disconnected_seconds, m.collision_events, m.coverage_sum,
                   m.formation_error_sum, m.restored, m.restored_since)
        accumulate_comm(b, g, m)


def _refresh_driver(indices, a, caches, g, links, cm, c, offsets, rank, neighbours):
    """Geometry of the swarms ``indices`` (after a reset)."""
    for k in numba.prange(indices.shape[0]):
        refresh(indices[k], a.state, a.alive, a.slot_of, a.origin, a.time, c, offsets, rank,
                neighbours, g, links, caches.prev_alive, caches.connected, caches.cut,
                caches.partitions, cm.jam)
        exchange(indices[k], a.steps, a.time, g, links, neighbours, cm, c)


def _observe_driver(indices, g, c, layout, rank_fraction, neighbours, out):
    """Observations of the swarms ``indices`` into ``out`` (len(indices), N, OBS_DIM)."""
    for k in numba.prange(indices.shape[0]):
        observe(indices[k], k, g, c, layout, rank_fraction, neighbours, out)


def _observe_local_driver(indices, g, c, layout, rank, rank_fraction, offsets, out):
    """Local observations of the swarms ``indices`` into ``out`` (len(indices), N, dim)."""
    for k in numba.prange(indices.shape[0]):
        observe_local(indices[k], k, g, c, layout, rank, rank_fraction, offsets, out)


_DRIVERS = {"prepare": _prepare_driver, "update": _update_driver,
            "refresh": _refresh_driver, "observe": _observe_driver,
            "observe_local": _observe_local_driver}
_compiled: dict[tuple[str, bool], object] = {}


def driver(name: str, num_swarms: int):
    """The compiled driver ``name`` (prepare/update/refresh/observe/observe_local),
    parallel for many."""
    parallel = num_swarms >= PARALLEL_FROM
    key = (name, parallel)
    if key not in _compiled:
        if numba is None:
            raise RuntimeError("the numba backend needs numba: pip install numba")
        _compiled[key] = njit_cached(_DRIVERS[name], parallel=parallel)
    return _compiled[key]


class NumbaBackend(Backend):
    """Compiled per-step work (module docstring); the default when numba is installed."""

    name = "numba"
    physics_backend = "numba"

    def __init__(self, config, num_swarms, grid):
        if numba is None:
            raise ValueError("backend='numba' needs numba: pip install numba")
        super().__init__(config, num_swarms, grid)
        B, N = self.num_swarms, self.num_uavs
        self._constants = pack_constants(config)
        self._layout = observation_layout()
        self._local_layout = local_layout()
        # each UAV's linked UAV per grid direction at the last refresh (-2: not computed)
        self._links = np.full((B, N, 4), -2, dtype=np.int64)
        self._terms = np.zeros((len(REWARD_TERMS), B, N))
        self._rewards = np.zeros((B, N))
        self._all = np.arange(B)

    def prepare(self, actions: np.ndarray) -> int:
        """See :meth:`Backend.prepare`."""
        a = self.arrays
        return driver("prepare", self.num_swarms)(
            actions, a.alive, a.state, self.geometry, self._constants, self.clipped,
            self.commands, self.receives, self.repair_slot, self.repair_before)

    def update(self) -> StepOutput:
        """See :meth:`Backend.update`."""
        terms, out = np.empty_like(self._terms), np.empty_like(self._rewards)
        lost = np.empty((self.num_swarms, self.num_uavs), dtype=np.int8)
        grid = self.grid
        driver("update", self.num_swarms)(
            self.arrays, self.metrics, self.caches, self.geometry, self._links, self.comm,
            self._constants, grid.offsets, grid.rank, grid.neighbours, self.clipped,
            self.receives, self.repair_slot, self.repair_before, terms, out, lost)
        return StepOutput(out, terms, lost)

    def refresh(self, indices: np.ndarray) -> None:
        """See :meth:`Backend.refresh`."""
        grid = self.grid
        driver("refresh", indices.size)(
            indices, self.arrays, self.caches, self.geometry, self._links, self.comm,
            self._constants, grid.offsets, grid.rank, grid.neighbours)

    def observe(self, indices: np.ndarray) -> np.ndarray:
        """See :meth:`Backend.observe`."""
        out = np.empty((indices.size, self.num_uavs, self.obs_dim), dtype=np.float32)
        grid = self.grid
        if self.config.observation == "local":
            driver("observe_local", indices.size)(indices, self.geometry, self._constants,
                                                  self._local_layout, grid.rank,
                                                  grid.rank_fraction, grid.offsets, out)
        else:
            driver("observe", indices.size)(indices, self.geometry, self._constants,
                                            self._layout, grid.rank_fraction,
                                            grid.neighbours, out)
        return out


__all__ = ["PARALLEL_FROM", "NumbaBackend", "driver", "local_layout", "observation_layout",
           "pack_constants"]
