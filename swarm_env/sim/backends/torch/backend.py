"""The torch backend: the numpy reference's per-step work as torch tensor operations.

``backend="torch"`` with ``device`` (``"cpu"``, ``"cuda"``, ``"cuda:1"``, ...) and ``dtype``
(``"float64"`` or ``"float32"``). Every per-swarm array lives on the device as a tensor
(bool and int64 where the reference has them; per-UAV floats in ``dtype``; the episode
accumulators and clocks, which are per swarm, in float64); a step is a fixed sequence of
vectorised operations over all swarms, with no Python loop over swarms or UAVs
(:mod:`.step`). The physics is ``dynamics.py``'s own code run on tensors
(:mod:`.ops`); the geometry, observations and rewards mirror the reference functions
(:mod:`.geometry`, :mod:`.outputs`). float64 matches :mod:`swarm_env.sim.backends.numpy` to
rounding (``tests/test_torch_backend.py``). :meth:`TorchBackend.compile` compiles the
stages with ``torch.compile``.

Host and device. The clocks (``SwarmArrays.steps``, ``time``) are numpy arrays on the host,
where the engine schedules the strikes, mirrored on the device (``clock_steps``,
``clock_time``) by the same arithmetic; everything else stays on the device. What crosses
per step is what the engine asks for: whether the actions are finite (one bool), the
death causes of the step and the alive mask ((B, N) bytes each), one bool per rare event
(a slot takeover, a topology change, repairs due) and, for the swarms a strike hits, their
alive mask, slots and positions. Host arrays handed in (actions, initial states) are
copied to the device. Host views and copies: :mod:`.host`.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from swarm_env.sim.backends.base import (
    COUNTED,
    STRUCK,
    Accumulators,
    Backend,
    Caches,
    StepOutput,
    SwarmArrays,
)
from swarm_env.sim.backends.torch import geometry as tg
from swarm_env.sim.backends.torch.host import HostAccess
from swarm_env.sim.backends.torch.ops import DTYPES, device_of
from swarm_env.sim.backends.torch.step import STAGES, Stages
from swarm_env.sim.comm import CommState, allocate_comm, jam_table
from swarm_env.sim.geometry import GEOMETRY_FIELDS, Geometry, field_sizes

_FLOAT64_FIELDS = {"time"}  # geometry fields kept in float64 whatever the dtype


class TorchBackend(HostAccess, Backend):
    """torch tensors on ``config.device`` in ``config.dtype`` (module docstring)."""

    name = "torch"

    def __init__(self, config, num_swarms, grid):
        self.device = device_of(config.torch_device)
        self.dtype = DTYPES[config.torch_dtype]
        super().__init__(config, num_swarms, grid)
        B, N, dev = self.num_swarms, self.num_uavs, self.device
        self.clock_steps = torch.zeros(B, dtype=torch.long, device=dev)  # device clocks
        self.clock_time = torch.zeros(B, dtype=torch.float64, device=dev)
        self._prev_adjacency = torch.zeros((B, N, N), dtype=torch.bool, device=dev)
        self.stages = Stages(config, grid, dev, self.dtype)
        self._run = {name: getattr(self.stages, name) for name in STAGES}  # all-swarm calls
        self.compiled: str | None = None  # the torch.compile mode, None: eager
        self._persistent = {t.data_ptr() for group in (self.arrays, self.metrics, self.caches,
                                                       self.geometry) for t in group
                            if isinstance(t, torch.Tensor)}
        self._init_host()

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
            restored_since=full(math.inf, B, dtype=d64),
            **{name: zeros(B, dtype=torch.long) for name in COUNTED})
        caches = Caches(prev_alive=zeros(B, N, dtype=torch.bool),
                        prev_near=zeros(B, N, N, dtype=torch.bool),
                        connected=full(True, B, dtype=torch.bool),
                        cut=zeros(B, N, dtype=torch.bool),
                        partitions=full(1, B, dtype=torch.long))
        sizes = field_sizes(B, N)  # no knowledge tables on torch (K = 0)
        kinds = {bool: torch.bool, np.int64: torch.long, float: f}
        geometry = Geometry(*(
            zeros(*(sizes[d] for d in shape), dtype=d64 if name in _FLOAT64_FIELDS
                  else kinds[kind]) for name, shape, kind, _ in GEOMETRY_FIELDS))
        return arrays, metrics, caches, geometry

    def allocate_comm(self, B: int, N: int) -> CommState:
        """The torch backend has the perfect links only (``EnvConfig.validate``): of the
        message state it keeps the plan origin and the jamming zones, on the device."""
        host = allocate_comm(B, N, 0, False)
        return host._replace(plan_start=torch.zeros((B, 2), dtype=self.dtype,
                                                    device=self.device),
                             jam=torch.zeros((B, 0, host.jam.shape[2]), dtype=self.dtype,
                                             device=self.device))

    def set_jamming(self, indices, events_per_swarm) -> None:
        """See :meth:`Backend.set_jamming` (the table on the device)."""
        table = torch.as_tensor(jam_table(events_per_swarm), dtype=self.dtype,
                                device=self.device)
        jam = self.comm.jam
        if table.shape[1] > jam.shape[1]:
            grown = torch.zeros((jam.shape[0], table.shape[1], jam.shape[2]),
                                dtype=self.dtype, device=self.device)
            grown[:, :jam.shape[1]] = jam
            self.comm = self.comm._replace(jam=grown)
            jam = grown
        idx = torch.as_tensor(np.asarray(indices), dtype=torch.long, device=self.device)
        jam[idx] = 0.0
        jam[idx, :table.shape[1]] = table

    def _allocate_scratch(self, B, N) -> None:
        """The step's scratch, on the device."""
        dev, f = self.device, self.dtype
        self.clipped = torch.zeros((B, N, self.act_dim), dtype=f, device=dev)
        self.commands = torch.zeros((B, N, 4), dtype=f, device=dev)
        self.receives = torch.zeros((B, N), dtype=torch.bool, device=dev)
        self.repair_slot = torch.full((B, N), -1, dtype=torch.long, device=dev)
        self.repair_before = torch.zeros((B, N), dtype=f, device=dev)

    def compile(self, mode: str | None = None, stages=STAGES, dynamic: bool = False) -> None:
        """Compile the step's ``stages`` (:mod:`.step`) with ``torch.compile(mode=...)``
        (``"reduce-overhead"``: CUDA graphs on a GPU). Each stage compiles on its first
        call (seconds to minutes) and then runs as fused kernels; calls on a subset of the
        swarms (after resets) stay eager. ``dynamic=True`` compiles once for any B (one
        compilation serves several engines). Results equal the eager ones to rounding."""
        for name in stages:
            self._run[name] = torch.compile(getattr(self.stages, name), mode=mode,
                                            dynamic=dynamic, fullgraph=True)
        self.compiled = mode or "default"

    def _fresh(self, x: torch.Tensor) -> torch.Tensor:
        """An output handed to the caller: a CUDA-graph output is overwritten by the next
        replay, so it is cloned in ``reduce-overhead`` mode."""
        return x.clone() if self.compiled == "reduce-overhead" else x

    # ------------------------------------------------------------------ the step
    def prepare(self, actions) -> int:
        """See :meth:`Backend.prepare` (``actions`` may be a tensor or a host array)."""
        if isinstance(actions, np.ndarray) and not actions.flags.writeable:
            actions = actions.copy()  # torch warns about (and never writes) read-only memory
        actions = torch.as_tensor(actions, dtype=self.dtype, device=self.device)
        a = self.arrays
        bad = a.alive & ~torch.isfinite(actions).all(-1)
        if bad.any():
            return int(torch.nonzero(bad.flatten())[0])
        if self.compiled == "reduce-overhead":
            torch.compiler.cudagraph_mark_step_begin()
        clipped, commands, repair_slot, before = self._run["commands"](
            actions, a.alive, a.state, self.geometry.assigned, self.geometry)
        for target, value in ((self.clipped, clipped), (self.commands, commands),
                              (self.receives, a.alive), (self.repair_slot, repair_slot),
                              (self.repair_before, before)):
            target.copy_(value)
        return -1

    def advance(self) -> None:
        """See :meth:`Backend.advance`."""
        cfg, a = self.config, self.arrays
        a.last_action.copy_(self.clipped)
        state, energy = self.stages.physics(a.state, self.commands, a.alive, self.clock_time,
                                            a.phase_cos, a.phase_sin, a.energy,
                                            self._run["substep"])
        a.state.copy_(state)
        a.energy.copy_(energy)
        a.steps[:] += 1
        a.time[:] = a.steps * cfg.control_dt
        self.clock_steps += 1
        self.clock_time.copy_(self.clock_steps.to(torch.float64) * cfg.control_dt)
        self._version += 1

    def update(self) -> StepOutput:
        """See :meth:`Backend.update`."""
        a = self.arrays
        lost, alive, origin, locked = self._run["frame"](a.state, a.alive, a.slot_of, a.origin,
                                                         a.frame_locked)
        for target, value in ((a.alive, alive), (a.origin, origin), (a.frame_locked, locked)):
            target.copy_(value)
        self._refresh(None)
        terms, rewards, metrics = self._run["outputs"](
            self.geometry, self.clipped, self.receives, self.repair_slot, self.repair_before,
            self.metrics, self.caches.prev_near, self.clock_time)
        for target, value in zip(self.metrics, metrics):
            target.copy_(value)
        self.caches.prev_near.copy_(self.geometry.near)
        self._version += 1
        return StepOutput(self._fresh(rewards), self._fresh(terms), self._fresh(lost))

    # ----------------------------------------------------------------- geometry
    def refresh(self, indices) -> None:
        """See :meth:`Backend.refresh`."""
        self._refresh(torch.as_tensor(np.asarray(indices), dtype=torch.long,
                                      device=self.device))
        self._version += 1

    def _refresh(self, idx: torch.Tensor | None) -> None:
        """``NumpyBackend.refresh`` of the swarms ``idx`` (None: all, the stages as built
        or compiled; a subset: eager), with the rare parts for the swarms that need them."""
        a, g, c = self.arrays, self.geometry, self.caches
        run = self._run if idx is None else {name: getattr(self.stages, name) for name in STAGES}

        def pick(x):
            return x if idx is None else x[idx]

        def put(target, value):
            if idx is None:
                target.copy_(value)
            else:
                target[idx] = value

        state, alive, origin = pick(a.state), pick(a.alive), pick(a.origin)
        slot_of = pick(a.slot_of).clone()
        rel, filled, nearest, on_slot, claims = run["slots"](state, alive, origin, slot_of)
        if claims.any():  # rare: a UAV arrived on a new slot (topology reconstruction)
            k = torch.nonzero(claims).flatten()
            sub = slot_of[k]
            tg.claim_slots(sub, alive[k], nearest[k], on_slot[k])
            slot_of[k] = sub
            put(a.slot_of, slot_of)
        target, coverage, best, dist, adjacency, changed = run["shape"](
            state, alive, slot_of, rel, pick(self._prev_adjacency), pick(c.prev_alive),
            pick(self.comm.jam), pick(self.clock_time))
        if changed.any():  # connectivity and cut vertices change only with the links
            k = torch.nonzero(changed).flatten()
            rows = k if idx is None else idx[k]
            connected, cut = tg.connectivity(adjacency[k], alive[k])
            c.connected[rows] = connected
            c.cut[rows] = cut
            c.partitions[rows] = tg.components(adjacency[k], alive[k])
            self._prev_adjacency[rows] = adjacency[k]
            c.prev_alive[rows] = alive[k]
        rest, surplus = run["finish"](state, alive, slot_of, origin, target, filled, dist,
                                      pick(c.cut), adjacency, pick(self.comm.plan_start),
                                      pick(self.clock_time))
        values = {"pos": state[..., :3], "vel": state[..., 3:6], "att": state[..., 6:9],
                  "rate": state[..., 9:12], "alive": alive, "slot_of": slot_of,
                  "target": target, "coverage": coverage, "best_overlap": best,
                  "adjacency": adjacency, "connected": pick(c.connected), "origin": origin,
                  "time": pick(self.clock_time), "partitions": pick(c.partitions),
                  "known_owner": pick(g.known_owner), "known_time": pick(g.known_time),
                  **rest}
        for name in Geometry._fields:
            if name != "assigned":
                put(getattr(g, name), values[name])
        assigned = torch.full_like(slot_of, -1)
        if surplus.any():  # swarms with repairs to do: match their surplus UAVs to holes
            k = torch.nonzero(surplus).flatten()
            pos = state[..., :3]
            assigned[k] = tg.assign_surplus(pos[k], alive[k], slot_of[k], target[k],
                                            rest["owner"][k], rest["slot_world"][k])
        put(g.assigned, assigned)

    def observe(self, indices) -> torch.Tensor:
        """See :meth:`Backend.observe`: a float32 tensor on the device."""
        idx = np.asarray(indices)
        if idx.size == self.num_swarms and np.all(idx == np.arange(self.num_swarms)):
            return self._fresh(self._run["observations"](self.geometry))
        subset = torch.as_tensor(idx, dtype=torch.long, device=self.device)
        return self.stages.observations(self.geometry.select(subset))

    def global_state(self) -> torch.Tensor:
        """See :meth:`Backend.global_state`: a float32 tensor on the device."""
        return self._fresh(self._run["state"](self.geometry))

    # ------------------------------------------------------------ shared pieces
    def reset(self, indices, states, phase_cos, phase_sin) -> None:
        """See :meth:`Backend.reset` (the host arrays are copied to the device)."""
        a, m, c, N = self.arrays, self.metrics, self.caches, self.num_uavs
        indices = np.asarray(indices)
        idx = torch.as_tensor(indices, dtype=torch.long, device=self.device)

        def tensor(x):
            return torch.tensor(np.asarray(x), dtype=self.dtype, device=self.device)

        a.state[idx] = tensor(states)
        a.phase_cos[idx], a.phase_sin[idx] = tensor(phase_cos), tensor(phase_sin)
        a.alive[idx] = True
        a.slot_of[idx] = torch.arange(N, device=self.device)
        a.steps[indices] = 0
        a.time[indices] = 0.0
        self.clock_steps[idx] = 0
        self.clock_time[idx] = 0.0
        a.energy[idx] = 0.0
        a.last_action[idx] = 0.0
        # the reference's own mean, on the host (where the states come from)
        a.origin[idx] = tensor((np.asarray(states)[..., :2] - self.grid.offsets).mean(axis=1))
        self.comm.plan_start[idx] = a.origin[idx]
        a.frame_locked[idx] = False
        m.start_over(idx)
        c.prev_alive[idx] = False  # the refresh rebuilds the topology cache
        self._refresh(idx)
        c.prev_near[idx] = self.geometry.near[idx]  # no onset at the start
        m.min_distance[idx] = self.geometry.min_distance[idx].to(torch.float64)
        self._version += 1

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

    def native(self, x) -> bool:
        """Real tensors go to :meth:`prepare` as they are (no host round trip)."""
        return isinstance(x, torch.Tensor) and not (x.is_complex() or x.is_quantized)


__all__ = ["TorchBackend"]
