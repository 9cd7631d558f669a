"""The torch backend: the numpy reference's per-step work as torch tensor operations.

``backend="torch"`` with ``device`` (``"cpu"``, ``"cuda"``, ``"cuda:1"``, ...) and ``dtype``
(``"float64"`` or ``"float32"``). Every per-swarm array lives on the device as a tensor
(bool and int64 where the reference has them; per-UAV floats in ``dtype``; the episode
accumulators, which are per swarm, always in float64); the step is a fixed sequence of
vectorised operations over all swarms, with no Python loop over swarms or UAVs. The
physics is ``dynamics.py``'s own code run on tensors (:mod:`.torch_ops`); the geometry,
observations and rewards mirror the reference functions (:mod:`.torch_geometry`,
:mod:`.torch_outputs`). float64 matches :mod:`.numpy_backend` to rounding
(``tests/test_torch_backend.py``).

Host and device. The clocks (``SwarmArrays.steps``, ``time``) are numpy arrays on the host,
where the engine schedules the strikes, with a device copy the physics reads; everything
else stays on the device. What crosses per step is what the engine asks for: a check
that the actions are finite (one bool), the death causes of the step and the alive mask
((B, N) bytes each), one bool per rare event (slot takeovers, a topology change, repairs
due) and, for the swarms a strike hits, their alive mask, slots and positions. Host
arrays handed to the backend (actions, initial states) are copied to the device.
``to_host`` copies a device tensor to host memory (on the CPU it is a free view of the
same memory); ``view`` (the engine's ``geometry``), :meth:`TorchBackend.host_view` and
:meth:`host_metrics` give host arrays: live views on the CPU, read-only copies on a GPU
that are taken again only after the device arrays changed.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from swarm_env.sim import coverage as cov
from swarm_env.sim import dynamics, topology
from swarm_env.sim.backends import torch_geometry as tg
from swarm_env.sim.backends import torch_outputs as to
from swarm_env.sim.backends.base import (
    CRASHED,
    OUT_OF_BOUNDS,
    STRUCK,
    Accumulators,
    Backend,
    Caches,
    StepOutput,
    SwarmArrays,
)
from swarm_env.sim.backends.torch_ops import (
    DTYPES,
    desired_attitude,
    device_of,
    govern_speed,
    integrate,
)
from swarm_env.sim.geometry import GEOMETRY_FIELDS, Geometry, read_only

_FLOAT64_FIELDS = {"time"}  # geometry fields kept in float64 whatever the dtype


class TorchBackend(Backend):
    """torch tensors on ``config.device`` in ``config.dtype`` (module docstring)."""

    name = "torch"

    def __init__(self, config, num_swarms, grid):
        self.device = device_of(config.torch_device)
        self.dtype = DTYPES[config.torch_dtype]
        self._version = 0  # bumped whenever the device arrays change (host copies follow)
        self._host_cache: dict[tuple, tuple[int, np.ndarray]] = {}
        super().__init__(config, num_swarms, grid)
        B, N, dev = self.num_swarms, self.num_uavs, self.device
        self.clock_steps = torch.zeros(B, dtype=torch.long, device=dev)  # device clocks
        self.clock_time = torch.zeros(B, dtype=torch.float64, device=dev)
        self._prev_adjacency = torch.zeros((B, N, N), dtype=torch.bool, device=dev)
        self._params = tuple(float(x) for x in self.params)
        self._offsets = self._tensor(grid.offsets)
        self._rank = self._tensor(grid.rank, torch.long)
        self._rank_fraction = self._tensor(grid.rank_fraction)
        self._neighbours = self._tensor(grid.neighbours, torch.long)
        self._slot_adjacency = self._tensor(topology.slot_adjacency(config.rows, config.cols),
                                            torch.bool)
        fv = np.asarray(config.formation_velocity, dtype=float)
        self._formation_velocity = self._tensor(fv)
        self._frame_step = self._tensor(fv * config.control_dt)  # numpy's product, then cast
        self._max_speed = math.inf if config.max_speed is None else float(config.max_speed)
        self._all = torch.arange(B, device=dev)
        self._persistent = {t.data_ptr() for group in (self.arrays, self.metrics, self.caches,
                                                       self.geometry) for t in group
                            if isinstance(t, torch.Tensor)}

    def _tensor(self, x, dtype=None) -> torch.Tensor:
        """A copy of host data ``x`` on the device (floats in ``dtype`` by default)."""
        return torch.tensor(np.asarray(x), dtype=dtype or self.dtype, device=self.device)

    # ------------------------------------------------------------ allocation
    def allocate(self, B, N):
        """Zeroed tensors on the device (clocks: numpy on the host, see the module doc)."""
        dev, f, d64 = self.device, self.dtype, torch.float64

        def zeros(*shape, dtype=f):
            return torch.zeros(shape, dtype=dtype, device=dev)

        def full(value, *shape, dtype=f):
            return torch.full(shape, value, dtype=dtype, device=dev)

        arrays = SwarmArrays(
            state=zeros(B, N, 12), alive=full(True, B, N, dtype=torch.bool),
            slot_of=torch.arange(N, device=dev).repeat(B, 1), origin=zeros(B, 2),
            frame_locked=zeros(B, dtype=torch.bool), steps=np.zeros(B, dtype=np.int64),
            time=np.zeros(B), phase_cos=full(1.0, B, N, 6), phase_sin=zeros(B, N, 6),
            energy=zeros(B, N), last_action=zeros(B, N, self.act_dim))
        metrics = Accumulators(
            hole_seconds=zeros(B, dtype=d64), hole_seconds_after_strike=zeros(B, dtype=d64),
            first_strike_time=full(math.inf, B, dtype=d64),
            disconnected_seconds=zeros(B, dtype=d64), min_distance=full(math.inf, B, dtype=d64),
            collision_events=zeros(B, dtype=torch.long), coverage_sum=zeros(B, dtype=d64),
            formation_error_sum=zeros(B, dtype=d64), restored=zeros(B, dtype=torch.bool),
            restored_since=full(math.inf, B, dtype=d64))
        caches = Caches(prev_alive=zeros(B, N, dtype=torch.bool),
                        prev_near=zeros(B, N, N, dtype=torch.bool),
                        connected=full(True, B, dtype=torch.bool),
                        cut=zeros(B, N, dtype=torch.bool))
        sizes = {"B": B, "N": N, "S": N, "2": 2, "3": 3}
        kinds = {bool: torch.bool, np.int64: torch.long, float: f}
        geometry = Geometry(*(
            zeros(*(sizes[d] for d in shape), dtype=d64 if name in _FLOAT64_FIELDS
                  else kinds[kind]) for name, shape, kind, _ in GEOMETRY_FIELDS))
        return arrays, metrics, caches, geometry

    def _allocate_scratch(self, B, N) -> None:
        """The step's scratch on the device; the host view of the geometry on the CPU."""
        dev, f = self.device, self.dtype
        self.clipped = torch.zeros((B, N, self.act_dim), dtype=f, device=dev)
        self.commands = torch.zeros((B, N, 4), dtype=f, device=dev)
        self.receives = torch.zeros((B, N), dtype=torch.bool, device=dev)
        self.repair_slot = torch.full((B, N), -1, dtype=torch.long, device=dev)
        self.repair_before = torch.zeros((B, N), dtype=f, device=dev)
        self._cpu_view = read_only(Geometry(*(self.to_host(x) for x in self.geometry))) \
            if dev.type == "cpu" else None

    # ------------------------------------------------------------------ the step
    def prepare(self, actions) -> int:
        """See :meth:`Backend.prepare` (``actions`` may be a tensor or a host array)."""
        if isinstance(actions, np.ndarray) and not actions.flags.writeable:
            actions = actions.copy()  # torch warns about (and never writes) read-only memory
        actions = torch.as_tensor(actions, dtype=self.dtype, device=self.device)
        alive = self.arrays.alive
        bad = alive & ~torch.isfinite(actions).all(-1)
        if bad.any():
            return int(torch.nonzero(bad.flatten())[0])
        self.clipped.copy_(torch.where(alive[..., None], actions.clamp(-1.0, 1.0), 0.0))
        self.commands.copy_(self.physics_commands(self.clipped))
        self.receives.copy_(alive)
        self.repair_slot.copy_(torch.where(alive, self.geometry.assigned, -1))
        self.repair_before.copy_(to.assigned_distance(self.geometry, self.repair_slot))
        return -1

    def physics_commands(self, actions: torch.Tensor) -> torch.Tensor:
        """``NumpyBackend.physics_commands`` on tensors: (B, N, 4) from clipped actions."""
        cfg = self.config
        g = cfg.quad.gravity
        if self.mode == dynamics.MODE_ATTITUDE:
            vel = self.arrays.state[..., 3:5]
            ax, ay = govern_speed(actions[..., 0] * cfg.accel_limit_xy,
                                  actions[..., 1] * cfg.accel_limit_xy, vel[..., 0],
                                  vel[..., 1], self._max_speed, cfg.control_dt)
            thrust, roll, pitch = desired_attitude(ax, ay, actions[..., 2] * cfg.accel_limit_z
                                                   + g, 0.0, 1.0)
            return torch.stack([thrust, roll, pitch, torch.zeros_like(thrust)], dim=-1)
        return torch.cat([g * (1.0 + actions[..., :1]), cfg.torque_limit * actions[..., 1:]],
                         dim=-1)

    def advance(self) -> None:
        """See :meth:`Backend.advance`."""
        cfg, a = self.config, self.arrays
        a.last_action.copy_(self.clipped)
        integrate(a.state, self.commands, a.alive, self.clock_time.to(self.dtype)[:, None],
                  a.phase_cos, a.phase_sin, self.mode, cfg.substeps, cfg.sim_dt,
                  cfg.quad.disturbance_amplitude, cfg.quad.disturbance_frequency,
                  self._params, a.energy)
        a.steps[:] += 1
        a.time[:] = a.steps * cfg.control_dt
        self.clock_steps += 1
        self.clock_time.copy_(self.clock_steps.to(torch.float64) * cfg.control_dt)
        self._version += 1

    def update(self) -> StepOutput:
        """See :meth:`Backend.update`."""
        cfg, a, g = self.config, self.arrays, self.geometry
        lost = self._envelope()
        origin, locked = tg.follow_origin(
            a.origin, self._frame_step, a.state[..., :3], self._offsets[a.slot_of], a.alive,
            cfg.spacing, a.frame_locked, a.state[..., 3:5] - self._formation_velocity,
            cov.FRAME_LOCK_RADII * cfg.fill_radius, cov.FRAME_HOLD_SPEED)
        a.origin.copy_(origin)
        a.frame_locked.copy_(locked)
        self._refresh(None)
        progress = to.repair_progress(self.repair_before, self.repair_slot, g, cfg.spacing,
                                      cfg.fill_radius)
        terms, rewards = to.reward_terms(g, self.clipped, cfg.reward, cfg.spacing,
                                         self.receives, progress)
        self._accumulate()
        return StepOutput(rewards, terms, lost)

    def _envelope(self) -> torch.Tensor:
        """``NumpyBackend._envelope``: end the UAVs outside the envelope; causes (B, N) int8."""
        cfg, a = self.config, self.arrays
        pos = a.state[..., :3]
        crashed = torch.zeros_like(a.alive)
        out = torch.zeros_like(a.alive)
        if cfg.ground_level is not None:
            crashed = a.alive & (pos[..., 2] < cfg.ground_level)
        if cfg.envelope_radius is not None:
            slot = (a.origin + self._frame_step)[:, None, :] + self._offsets[a.slot_of]
            gap = pos[..., :2] - slot
            dz = pos[..., 2] - cfg.altitude
            d2 = (gap[..., 0] * gap[..., 0] + gap[..., 1] * gap[..., 1]) + dz * dz
            out = a.alive & ~crashed & (d2 > cfg.envelope_radius ** 2)
        lost = torch.where(crashed, CRASHED, torch.where(out, OUT_OF_BOUNDS, 0)).to(torch.int8)
        a.alive.logical_and_(lost == 0)
        return lost

    def _accumulate(self) -> None:
        """``NumpyBackend._accumulate``: the episode accumulators and restoration flags."""
        g, m, dt = self.geometry, self.metrics, self.config.control_dt
        time = self.clock_time
        torch.minimum(m.min_distance, g.min_distance.to(torch.float64), out=m.min_distance)
        n_holes = g.holes.sum(-1)
        hole_time = n_holes.to(torch.float64) * dt
        m.hole_seconds.add_(hole_time)
        m.hole_seconds_after_strike.add_(torch.where(time > m.first_strike_time, hole_time,
                                                     0.0))
        m.disconnected_seconds.add_((~g.connected).to(torch.float64) * dt)
        onsets = g.near & ~self.caches.prev_near
        m.collision_events.add_(onsets.sum((-1, -2)) // 2)
        self.caches.prev_near.copy_(g.near)
        m.coverage_sum.add_(g.coverage.to(torch.float64))
        m.formation_error_sum.add_(g.formation_error_pct.to(torch.float64))
        restored = (n_holes == 0) & (g.coverage >= self.config.restored_coverage)
        m.restored_since.copy_(torch.where(
            restored, torch.where(m.restored, m.restored_since, time), math.inf))
        m.restored.copy_(restored)

    # ----------------------------------------------------------------- geometry
    def refresh(self, indices) -> None:
        """See :meth:`Backend.refresh`."""
        self._refresh(torch.as_tensor(np.asarray(indices), dtype=torch.long,
                                      device=self.device))

    def _refresh(self, idx: torch.Tensor | None) -> None:
        """``NumpyBackend.refresh`` of the swarms ``idx`` (None: all, without gathers)."""
        cfg, a, g, c = self.config, self.arrays, self.geometry, self.caches

        def pick(x):
            return x if idx is None else x[idx]

        def put(target, value):
            if idx is None:
                target.copy_(value)
            else:
                target[idx] = value

        pos = pick(a.state)[..., :3]
        alive = pick(a.alive)
        origin = pick(a.origin)
        slot_of = pick(a.slot_of)
        rel = torch.cat([pos[..., :2] - origin[:, None, :], pos[..., 2:]], dim=-1)
        filled, nearest, on_slot = tg.filled_slots(
            rel, alive, cfg.rows, cfg.cols, cfg.spacing, cfg.altitude, cfg.fill_radius,
            cfg.fill_altitude_tolerance)
        claims = (on_slot & (nearest != slot_of)).any(-1)
        if claims.any():  # rare: a UAV arrived on a new slot
            k = torch.nonzero(claims).flatten()
            sub = slot_of[k]
            tg.claim_slots(sub, alive[k], nearest[k], on_slot[k])
            slot_of = slot_of.clone() if idx is None else slot_of
            slot_of[k] = sub
            put(a.slot_of, slot_of)
        target = tg.target_mask(alive.sum(-1), self._rank)
        coverage, best = tg.footprint_coverage(
            rel, alive, self._offsets, target, cfg.footprint_side, cfg.altitude,
            cfg.footprint_scales_with_altitude)
        dist, d2 = tg.pair_distances(pos, alive)
        near = dist < cfg.safe_distance
        adjacency = tg.uav_adjacency(slot_of, alive, self._slot_adjacency, d2, cfg.comm_radius)
        changed = (adjacency != pick(self._prev_adjacency)).any(-1).any(-1) | (
            alive != pick(c.prev_alive)).any(-1)
        if changed.any():  # connectivity and cut vertices change only with the links
            k = torch.nonzero(changed).flatten()
            rows = k if idx is None else idx[k]
            connected, cut = tg.connectivity(adjacency[k], alive[k])
            c.connected[rows] = connected
            c.cut[rows] = cut
            self._prev_adjacency[rows] = adjacency[k]
            c.prev_alive[rows] = alive[k]
        N, S = self.num_uavs, self.num_uavs
        K = alive.shape[0]
        spare = torch.full((K, S + 1), -1, dtype=torch.long, device=self.device)
        owner = spare.scatter_(1, torch.where(alive, slot_of, S),
                               torch.arange(N, device=self.device).expand(K, N))[:, :S]
        slot_world = torch.cat([origin[:, None, :] + self._offsets,
                                torch.full((K, S, 1), cfg.altitude, dtype=self.dtype,
                                           device=self.device)], dim=-1)
        error = torch.where(alive[..., None], pos - tg.gather_rows(slot_world, slot_of), 0.0)
        distance_xy = torch.sqrt(error[..., 0] * error[..., 0] + error[..., 1] * error[..., 1])
        in_target = torch.gather(target, 1, slot_of) & alive
        total = torch.where(in_target, distance_xy, 0.0).sum(-1)
        for name, value in (
                ("pos", pos), ("vel", pick(a.state)[..., 3:6]), ("att", pick(a.state)[..., 6:9]),
                ("rate", pick(a.state)[..., 9:12]), ("alive", alive), ("slot_of", slot_of),
                ("target", target), ("holes", target & ~filled), ("coverage", coverage),
                ("best_overlap", best), ("near", near), ("near_count", near.sum(-1)),
                ("min_distance", dist.amin((-1, -2))), ("adjacency", adjacency),
                ("connected", pick(c.connected)), ("cut", pick(c.cut) & alive),
                ("owner", owner), ("slot_world", slot_world),
                ("slot_distance", torch.sqrt((error * error).sum(-1))),
                ("slot_distance_xy", distance_xy),
                ("formation_error_pct", 100.0 * total / in_target.sum(-1).clamp_min(1).to(
                    self.dtype) / cfg.spacing),
                ("origin", origin), ("time", pick(self.clock_time))):
            put(getattr(g, name), value)
        surplus = (alive & ~torch.gather(target, 1, slot_of)).any(-1)
        assigned = torch.full((K, N), -1, dtype=torch.long, device=self.device)
        if surplus.any():  # swarms with repairs to do
            k = torch.nonzero(surplus).flatten()
            assigned[k] = tg.assign_surplus(pos[k], alive[k], slot_of[k], target[k],
                                            owner[k], slot_world[k])
        put(g.assigned, assigned)
        self._version += 1

    def observe(self, indices) -> torch.Tensor:
        """See :meth:`Backend.observe`: a float32 tensor on the device."""
        g = self.geometry
        idx = np.asarray(indices)
        if idx.size != self.num_swarms or np.any(idx != np.arange(self.num_swarms)):
            g = g.select(torch.as_tensor(idx, dtype=torch.long, device=self.device))
        return to.build_observations(g, self._rank_fraction, self._neighbours,
                                     self._formation_velocity, self.config.spacing,
                                     self.config.obs_clip)

    def global_state(self) -> torch.Tensor:
        """See :meth:`Backend.global_state`: a float32 tensor on the device."""
        cfg = self.config
        return to.build_state(self.geometry, self._formation_velocity, self._offsets,
                              cfg.spacing, cfg.altitude, self.horizon)

    # ------------------------------------------------------------ shared pieces
    def reset(self, indices, states, phase_cos, phase_sin) -> None:
        """See :meth:`Backend.reset` (the host arrays are copied to the device)."""
        a, m, c, N = self.arrays, self.metrics, self.caches, self.num_uavs
        indices = np.asarray(indices)
        idx = torch.as_tensor(indices, dtype=torch.long, device=self.device)
        a.state[idx] = self._tensor(states)
        a.phase_cos[idx], a.phase_sin[idx] = self._tensor(phase_cos), self._tensor(phase_sin)
        a.alive[idx] = True
        a.slot_of[idx] = torch.arange(N, device=self.device)
        a.steps[indices] = 0
        a.time[indices] = 0.0
        self.clock_steps[idx] = 0
        self.clock_time[idx] = 0.0
        a.energy[idx] = 0.0
        a.last_action[idx] = 0.0
        a.origin[idx] = self._tensor((np.asarray(states)[..., :2] - self.grid.offsets).mean(1))
        a.frame_locked[idx] = False
        for acc in (m.hole_seconds, m.hole_seconds_after_strike, m.disconnected_seconds,
                    m.collision_events, m.coverage_sum, m.formation_error_sum):
            acc[idx] = 0
        m.first_strike_time[idx] = math.inf
        m.restored[idx] = False
        m.restored_since[idx] = math.inf
        c.prev_alive[idx] = False  # the refresh rebuilds the topology cache
        self._refresh(idx)
        c.prev_near[idx] = self.geometry.near[idx]  # no onset at the start
        m.min_distance[idx] = self.geometry.min_distance[idx].to(torch.float64)

    def kill(self, b: int, uavs) -> None:
        """See :meth:`Backend.kill`."""
        self.arrays.alive[b, torch.as_tensor(np.asarray(uavs), dtype=torch.long,
                                             device=self.device)] = False
        self.metrics.restored[b] = False
        self.metrics.first_strike_time[b:b + 1].clamp_(max=float(self.arrays.time[b]))
        self._version += 1

    def step_flags(self, lost, max_cycles: int):
        """See :meth:`Backend.step_flags`: device tensors, computed on the device."""
        alive = self.arrays.alive
        died = self.receives & ~alive
        cause = torch.where(lost > 0, lost, torch.where(died, STRUCK, 0).to(torch.int8))
        truncated = self.clock_steps >= max_cycles
        return died, truncated, truncated | ~alive.any(-1), cause

    # ------------------------------------------------------------ host access
    def to_host(self, x) -> np.ndarray:
        """``x`` in host memory: a view on the CPU, a copy from a GPU (numpy passes)."""
        if not isinstance(x, torch.Tensor):
            return np.asarray(x)
        return x.detach().cpu().numpy()

    def host_view(self, x) -> np.ndarray:
        """A persistent array ``x`` for host readers: on the CPU the live, writable view;
        on a GPU a read-only copy, taken again only when the device arrays changed."""
        if not isinstance(x, torch.Tensor) or self.device.type == "cpu":
            return self.to_host(x)
        if x.data_ptr() not in self._persistent:  # a temporary: its address may be reused
            return self._read_only(self.to_host(x))
        key = (x.data_ptr(), tuple(x.shape), x.stride(), x.dtype)
        hit = self._host_cache.get(key)
        if hit is None or hit[0] != self._version:
            hit = (self._version, self._read_only(self.to_host(x)))
            self._host_cache[key] = hit
        return hit[1]

    @staticmethod
    def _read_only(arr: np.ndarray) -> np.ndarray:
        arr.flags.writeable = False
        return arr

    @property
    def view(self) -> Geometry:
        """Read-only host geometry: live views on the CPU, a fresh-when-stale copy on a GPU."""
        if self._cpu_view is not None:
            return self._cpu_view
        return Geometry(*(self.host_view(x) for x in self.geometry))

    def host_metrics(self) -> Accumulators:
        """The accumulators as host arrays (see :meth:`host_view`)."""
        return Accumulators(*(self.host_view(x) for x in self.metrics))

    def native(self, x) -> bool:
        """Real tensors go to :meth:`prepare` as they are (no host round trip)."""
        return isinstance(x, torch.Tensor) and not (x.is_complex() or x.is_quantized)


__all__ = ["TorchBackend"]
