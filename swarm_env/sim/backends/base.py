"""The backend seam: one interface for the engine's per-step array work.

:class:`swarm_env.sim.engine.SwarmEngine` orchestrates an episode (seeding, strikes, the
strike log, episode metrics as Python numbers) and leaves every array operation to a
:class:`Backend`, which owns the per-swarm arrays and does, per control step:

1. :meth:`Backend.prepare`: validate, clip and mask the actions, turn them into physics
   commands and note who is rewarded and which hole each repair UAV flies to; no state
   changes, so a rejected step leaves everything as it was;
2. :meth:`Backend.advance`: the physics substeps with the commands held, the clocks;
3. (the engine fires due strikes: :meth:`Backend.kill`);
4. :meth:`Backend.update`: formation frame, slot takeovers, geometry, rewards, episode
   accumulators and the restoration flags;

plus :meth:`Backend.reset` of some swarms, :meth:`Backend.observe` and
:meth:`Backend.global_state`. Three implementations: :mod:`.numpy` (the readable,
vectorised reference), :mod:`.numba` (compiled kernels, one pass over memory
per step) and :mod:`.torch` (tensors on a CPU or GPU, ``backend="torch"``). They
fill the same arrays with the same numbers to float rounding (``tests/test_kernels.py``,
``tests/test_torch_backend.py``). A new backend subclasses :class:`Backend`, allocates its
arrays in :meth:`Backend.allocate` (and its scratch in ``_allocate_scratch``) and
implements the abstract methods; the engine does not change. :mod:`.torch` does so
with tensors on a device: there :meth:`Backend.to_host`, :meth:`Backend.host_view`,
:meth:`Backend.host_metrics` and :attr:`Backend.view` are where arrays leave the device.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar, NamedTuple

import numpy as np

from swarm_env.config import EnvConfig
from swarm_env.sim import coverage, dynamics, physics, topology
from swarm_env.sim.comm import (
    CommSettings,
    CommState,
    allocate_comm,
    jam_table,
    knowledge_bytes,
    reset_comm,
)
from swarm_env.sim.geometry import Geometry, allocate_geometry, read_only
from swarm_env.sim.observation import build_state, state_dim
from swarm_env.sim.observation_modes import OBSERVATION_MODES
from swarm_env.sim.reward import REWARD_TERMS

MAX_KNOWLEDGE_BYTES = 4 * 2 ** 30
"""Largest memory (bytes) of the knowledge tables of one engine (own tables and those in
flight, ``comm.knowledge_bytes``): more swarms or a longer latency raise a ValueError."""


class Grid(NamedTuple):
    """Static layout of the formation grid of a config (S = N slots)."""

    offsets: np.ndarray  # (S, 2) m, slot offsets E from slot 0
    neighbours: np.ndarray  # (S, 4) int, grid neighbour per direction +x, -x, +y, -y (-1: none)
    rank: np.ndarray  # (S,) int, position in the trailing order (0 = trailing corner)
    rank_fraction: np.ndarray  # (S,) rank / (S - 1)
    trailing_order: np.ndarray  # (S,) slots, trailing edge first
    heading: np.ndarray  # (2,) unit heading of the formation velocity

    @classmethod
    def of(cls, config: EnvConfig) -> Grid:
        """The grid of ``config``."""
        offsets = topology.slot_offsets(config.rows, config.cols, config.spacing)
        heading = coverage.heading_of(config.formation_velocity)
        order = coverage.trailing_order(offsets, heading)
        rank = np.empty(len(offsets), dtype=np.int64)
        rank[order] = np.arange(len(offsets))
        return cls(offsets, topology.grid_neighbours(config.rows, config.cols), rank,
                   rank / max(len(offsets) - 1, 1), order, heading)


class SwarmArrays(NamedTuple):
    """The state of B swarms that persists between steps."""

    state: np.ndarray  # (B, N, 12) see swarm_env.sim.dynamics
    alive: np.ndarray  # (B, N) bool
    slot_of: np.ndarray  # (B, N) int, owned slot (the last one when dead)
    origin: np.ndarray  # (B, 2) m, formation frame origin
    frame_locked: np.ndarray  # (B,) bool, see coverage.follow_origin
    steps: np.ndarray  # (B,) int, control steps since the reset
    time: np.ndarray  # (B,) s, steps * control_dt
    phase_cos: np.ndarray  # (B, N, 6) cos of the disturbance phases
    phase_sin: np.ndarray  # (B, N, 6)
    energy: np.ndarray  # (B, N) integral of |U|^2
    last_action: np.ndarray  # (B, N, act_dim) clipped actions of the last step


class Accumulators(NamedTuple):
    """Episode metrics accumulated step by step, per swarm (B,)."""

    hole_seconds: np.ndarray  # slot-seconds of holes
    hole_seconds_after_strike: np.ndarray  # the same from the step after the first strike
    first_strike_time: np.ndarray  # s, inf before any strike hit
    disconnected_seconds: np.ndarray  # seconds with a split graph
    min_distance: np.ndarray  # m, smallest pair distance so far
    collision_events: np.ndarray  # int, onsets of pairs closer than safe_distance
    coverage_sum: np.ndarray  # sum of per-step coverage
    formation_error_sum: np.ndarray  # sum of per-step formation_error_pct
    restored: np.ndarray  # bool, no hole and coverage >= restored_coverage at the last step
    restored_since: np.ndarray  # s, start of the current restored stretch, inf when not
    messages_sent: np.ndarray  # int, messages over the steps (Geometry.messages_*)
    messages_delivered: np.ndarray  # int
    messages_dropped: np.ndarray  # int
    messages_blocked: np.ndarray  # int
    partitions_sum: np.ndarray  # int, sum of the per-step partitions
    partitions_max: np.ndarray  # int, most partitions at a step

    def start_over(self, indices) -> None:
        """Zero the sums of the swarms ``indices`` (numpy indices or a torch index tensor);
        ``min_distance`` is set by the geometry refresh that follows."""
        for acc in (self.hole_seconds, self.hole_seconds_after_strike,
                    self.disconnected_seconds, self.collision_events, self.coverage_sum,
                    self.formation_error_sum, self.messages_sent, self.messages_delivered,
                    self.messages_dropped, self.messages_blocked, self.partitions_sum,
                    self.partitions_max):
            acc[indices] = 0
        self.first_strike_time[indices] = float("inf")
        self.restored[indices] = False
        self.restored_since[indices] = float("inf")


class Caches(NamedTuple):
    """What the next step compares with: the topology it was computed for, close pairs."""

    prev_alive: np.ndarray  # (B, N) bool, alive set the topology cache is for
    prev_near: np.ndarray  # (B, N, N) bool, close pairs of the last step (collision onsets)
    connected: np.ndarray  # (B,) bool, cached connectivity of the communication graph
    cut: np.ndarray  # (B, N) bool, cached cut vertices
    partitions: np.ndarray  # (B,) int, cached connected components


# Why a UAV died, per UAV (int8): the codes of StepOutput.lost and SwarmEngine.death_cause.
DEATH_CAUSES = ("alive", "struck", "crashed", "out_of_bounds")
STRUCK, CRASHED, OUT_OF_BOUNDS = 1, 2, 3


class StepOutput(NamedTuple):
    """Rewards of one step (B swarms, N UAVs, T reward terms) and the envelope's losses."""

    rewards: np.ndarray  # (B, N), zero for UAVs dead before the step
    terms: np.ndarray  # (T, B, N) weighted terms in REWARD_TERMS order
    lost: np.ndarray  # (B, N) int8: CRASHED or OUT_OF_BOUNDS for UAVs the envelope ended


class Backend(ABC):
    """Per-step array work of a :class:`~swarm_env.sim.engine.SwarmEngine` (module doc)."""

    name: ClassVar[str] = ""

    def __init__(self, config: EnvConfig, num_swarms: int, grid: Grid):
        self.config = config
        self.grid = grid
        self.num_swarms = B = num_swarms
        self.num_uavs = N = config.num_uavs
        self.act_dim = config.act_dim
        self.mode = (dynamics.MODE_ATTITUDE if config.action_mode == "acceleration"
                     else dynamics.MODE_DIRECT)
        self.params = dynamics.pack_params(config.quad, config.attitude)
        self.horizon = config.max_cycles * config.control_dt
        self.knowledge = config.tracks_knowledge
        if self.knowledge and knowledge_bytes(B, N, config.comm.latency) > MAX_KNOWLEDGE_BYTES:
            raise ValueError(
                f"the knowledge tables of {B} swarms of {N} UAVs with comm.latency="
                f"{config.comm.latency} need {knowledge_bytes(B, N, config.comm.latency)/2**30:.1f}"
                f" GiB, more than {MAX_KNOWLEDGE_BYTES / 2**30:g} GiB: use fewer swarms "
                "(num_swarms), a shorter latency or comm.knowledge=False")
        self.obs_dim = OBSERVATION_MODES[config.observation].dim
        self.comm_settings = CommSettings.of(config)
        self.arrays, self.metrics, self.caches, self.geometry = self.allocate(B, N)
        self.comm = self.allocate_comm(B, N)
        self._allocate_scratch(B, N)

    def _allocate_scratch(self, B: int, N: int) -> None:
        """The scratch of the step in progress: written by prepare(), read by advance() and
        update() (override with :meth:`allocate` to put it on a device)."""
        self._view = read_only(self.geometry)
        self.clipped = np.zeros((B, N, self.act_dim))
        self.commands = np.zeros((B, N, 4))
        self.receives = np.zeros((B, N), dtype=bool)  # alive at the start of the step
        self.repair_slot = np.full((B, N), -1, dtype=np.int64)  # hole each UAV flies to
        self.repair_before = np.zeros((B, N))  # its distance (m) at the start of the step

    def allocate(self, B: int, N: int) -> tuple[SwarmArrays, Accumulators, Caches, Geometry]:
        """Zeroed arrays of B swarms (override to put them elsewhere, e.g. on a device)."""
        arrays = SwarmArrays(
            state=np.zeros((B, N, 12)), alive=np.ones((B, N), dtype=bool),
            slot_of=np.tile(np.arange(N), (B, 1)), origin=np.zeros((B, 2)),
            frame_locked=np.zeros(B, dtype=bool), steps=np.zeros(B, dtype=np.int64),
            time=np.zeros(B), phase_cos=np.ones((B, N, 6)), phase_sin=np.zeros((B, N, 6)),
            energy=np.zeros((B, N)), last_action=np.zeros((B, N, self.act_dim)))
        metrics = Accumulators(
            hole_seconds=np.zeros(B), hole_seconds_after_strike=np.zeros(B),
            first_strike_time=np.full(B, np.inf), disconnected_seconds=np.zeros(B),
            min_distance=np.full(B, np.inf), collision_events=np.zeros(B, dtype=np.int64),
            coverage_sum=np.zeros(B), formation_error_sum=np.zeros(B),
            restored=np.zeros(B, dtype=bool), restored_since=np.full(B, np.inf),
            **{name: np.zeros(B, dtype=np.int64) for name in COUNTED})
        caches = Caches(prev_alive=np.zeros((B, N), dtype=bool),
                        prev_near=np.zeros((B, N, N), dtype=bool),
                        connected=np.ones(B, dtype=bool), cut=np.zeros((B, N), dtype=bool),
                        partitions=np.ones(B, dtype=np.int64))
        return arrays, metrics, caches, allocate_geometry(B, N, self.knowledge)

    def allocate_comm(self, B: int, N: int) -> CommState:
        """The message state of B swarms (:class:`~swarm_env.sim.comm.CommState`, numpy)."""
        return allocate_comm(B, N, self.config.comm.latency, self.knowledge)

    def set_jamming(self, indices: np.ndarray, events_per_swarm) -> None:
        """The jamming zones (``JamEvent`` sequences, one per swarm of ``indices``) of the
        episodes that start; the table grows when a swarm has more zones than it holds."""
        table = jam_table(events_per_swarm)
        jam = self.comm.jam
        if table.shape[1] > jam.shape[1]:
            grown = np.zeros((jam.shape[0], table.shape[1], jam.shape[2]))
            grown[:, :jam.shape[1]] = jam
            self.comm = self.comm._replace(jam=grown)
            jam = grown
        jam[indices] = 0.0
        jam[indices, :table.shape[1]] = table

    def set_keys(self, indices: np.ndarray, keys: np.ndarray) -> None:
        """The packet-loss keys (uint64, one per swarm of ``indices``) of the new episodes."""
        self.comm.key[indices] = keys

    # ------------------------------------------------------------------ the step
    @abstractmethod
    def prepare(self, actions: np.ndarray) -> int:
        """Clip and mask ``actions`` (B, N, act_dim), make the physics commands, note the
        rewarded UAVs and repair targets; return the flat index ``b * N + i`` of the first
        alive UAV with a non-finite action, or -1. Changes no state."""

    physics_backend: ClassVar[str] = "numpy"  # the integrator of swarm_env.sim.physics

    def advance(self) -> None:
        """Run the physics of one control step with the prepared commands (eq. 2 with the
        eq. 19-21 attitude loop, ``substeps`` RK4 steps); advance the clocks."""
        cfg, a = self.config, self.arrays
        B, N = self.num_swarms, self.num_uavs
        a.last_action[:] = self.clipped
        physics.integrate(
            a.state.reshape(B * N, 12), self.commands.reshape(B * N, 4), a.alive.reshape(-1),
            np.repeat(a.time, N), a.phase_cos.reshape(B * N, 6), a.phase_sin.reshape(B * N, 6),
            self.mode, cfg.substeps, cfg.sim_dt, cfg.quad.disturbance_amplitude,
            cfg.quad.disturbance_frequency, self.params, a.energy.reshape(-1),
            self.physics_backend)
        a.steps[:] += 1
        a.time[:] = a.steps * cfg.control_dt

    @abstractmethod
    def update(self) -> StepOutput:
        """After the physics and the strikes: the flight envelope (UAVs below
        ``ground_level`` or farther than ``envelope_radius`` from their slot die), frame,
        takeovers, geometry, rewards, metrics."""

    @abstractmethod
    def refresh(self, indices: np.ndarray) -> None:
        """Recompute the geometry of the swarms ``indices`` (after a reset)."""

    @abstractmethod
    def observe(self, indices: np.ndarray) -> np.ndarray:
        """Observations (len(indices), N, OBS_DIM) float32 of the swarms ``indices``."""

    # ------------------------------------------------------------ shared pieces
    def reset(self, indices: np.ndarray, states: np.ndarray, phase_cos: np.ndarray,
              phase_sin: np.ndarray) -> None:
        """New episodes for the swarms ``indices``: initial 12-states (k, N, 12) and
        disturbance phases (k, N, 6); clocks, accumulators and geometry start over."""
        a, m, N = self.arrays, self.metrics, self.num_uavs
        a.state[indices] = states
        a.phase_cos[indices], a.phase_sin[indices] = phase_cos, phase_sin
        a.alive[indices] = True
        a.slot_of[indices] = np.arange(N)
        a.steps[indices] = 0
        a.time[indices] = 0.0
        a.energy[indices] = 0.0
        a.last_action[indices] = 0.0
        a.origin[indices] = (states[..., :2] - self.grid.offsets).mean(axis=1)
        a.frame_locked[indices] = False
        m.start_over(indices)
        self.caches.prev_alive[indices] = False  # the refresh rebuilds the topology cache
        reset_comm(self.comm, self.geometry, indices, a.origin[indices])
        self.refresh(indices)
        self.caches.prev_near[indices] = self.geometry.near[indices]  # no onset at the start
        m.min_distance[indices] = self.geometry.min_distance[indices]

    def kill(self, b: int, uavs: np.ndarray) -> None:
        """UAVs ``uavs`` of swarm ``b`` are destroyed; its restoration is checked anew."""
        self.arrays.alive[b, uavs] = False
        self.metrics.restored[b] = False
        self.metrics.first_strike_time[b] = min(self.metrics.first_strike_time[b],
                                                self.arrays.time[b])

    def global_state(self) -> np.ndarray:
        """Global state (B, state_dim) float32 (layout in :mod:`swarm_env.sim.observation`)."""
        cfg = self.config
        return build_state(self.geometry, np.asarray(cfg.formation_velocity, dtype=float),
                           self.grid.offsets, cfg.spacing, cfg.altitude, self.horizon)

    def step_flags(self, lost, max_cycles: int):
        """(died (B, N), truncated (B,), done (B,), cause (B, N) int8) of the step just
        updated, as this backend's own arrays: ``SwarmEngine.step(..., host=False)``.

        Died: alive at the start of the step and not now (struck or ended by the envelope);
        cause: the envelope's ``lost`` code, else STRUCK for the died.
        """
        alive = self.arrays.alive
        died = self.receives & ~alive
        cause = np.where(lost > 0, lost, np.where(died, STRUCK, 0)).astype(np.int8)
        truncated = self.arrays.steps >= max_cycles
        return died, truncated, truncated | ~alive.any(axis=-1), cause

    # ------------------------------------------------------------ host access
    @property
    def view(self) -> Geometry:
        """The geometry as read-only host arrays (``SwarmEngine.geometry``): live views."""
        return self._view

    def to_host(self, x) -> np.ndarray:
        """``x`` as a numpy array in host memory (the identity for numpy arrays)."""
        return np.asarray(x)

    def host_view(self, x) -> np.ndarray:
        """A persistent array (``arrays``, ``metrics``, ...) for host readers: the array
        itself here; a device backend returns a host view or copy (``TorchBackend``)."""
        return x

    def host_metrics(self) -> Accumulators:
        """The episode accumulators as host arrays (the arrays themselves here)."""
        return self.metrics

    def native(self, x) -> bool:
        """Whether ``SwarmEngine.step`` may hand ``x`` to :meth:`prepare` as it is; False
        here: host actions always pass ``real_array`` (the torch backend takes tensors)."""
        return False

    @property
    def state_dim(self) -> int:
        """Length of the global state vector."""
        return state_dim(self.num_uavs, self.num_uavs)

    reward_terms = REWARD_TERMS


COUNTED = ("messages_sent", "messages_delivered", "messages_dropped", "messages_blocked",
           "partitions_sum", "partitions_max")
"""The integer accumulators of the communication model (:class:`Accumulators`)."""


__all__ = ["COUNTED", "CRASHED", "DEATH_CAUSES", "MAX_KNOWLEDGE_BYTES", "OUT_OF_BOUNDS",
           "STRUCK", "Accumulators", "Backend", "Caches", "Grid", "StepOutput", "SwarmArrays"]
