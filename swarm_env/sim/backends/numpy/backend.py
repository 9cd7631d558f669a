"""The numpy reference backend: the engine's per-step work as readable vectorised numpy.

Every quantity is computed over all swarms at once from the functions of
:mod:`swarm_env.sim.coverage`, :mod:`swarm_env.sim.links`, :mod:`swarm_env.sim.topology`,
:mod:`swarm_env.sim.observation` and :mod:`swarm_env.sim.reward`; the physics is
:func:`swarm_env.sim.physics.integrate` with the numpy integrator. This is the definition
that the compiled backend (:mod:`swarm_env.sim.backends.numba`) is tested against.
"""

from __future__ import annotations

import numpy as np

from swarm_env.sim import comm, dynamics, links, topology
from swarm_env.sim import coverage as cov
from swarm_env.sim.backends.base import CRASHED, OUT_OF_BOUNDS, Backend, StepOutput
from swarm_env.sim.observation_modes import OBSERVATION_MODES
from swarm_env.sim.reward import REWARD_TERMS, assigned_distance, repair_progress, reward_terms


class NumpyBackend(Backend):
    """Vectorised numpy reference of the per-step work (module docstring)."""

    name = "numpy"
    physics_backend = "numpy"

    def __init__(self, config, num_swarms, grid):
        super().__init__(config, num_swarms, grid)
        B, N = self.num_swarms, self.num_uavs
        self._formation_velocity = np.asarray(config.formation_velocity, dtype=float)
        self._max_speed = np.inf if config.max_speed is None else float(config.max_speed)
        # the adjacency the cached connectivity and cut vertices were computed for
        self._prev_adjacency = np.zeros((B, N, N), dtype=bool)

    # ------------------------------------------------------------------ the step
    def prepare(self, actions: np.ndarray) -> int:
        """See :meth:`Backend.prepare`."""
        alive = self.arrays.alive
        bad = alive & ~np.isfinite(actions).all(axis=-1)
        if bad.any():
            return int(np.argmax(bad))
        self.clipped[:] = np.where(alive[..., None], np.clip(actions, -1.0, 1.0), 0.0)
        self.commands[:] = self.physics_commands(self.clipped)
        self.receives[:] = alive
        self.repair_slot[:] = np.where(alive, self.geometry.assigned, -1)
        self.repair_before[:] = assigned_distance(self.geometry, self.repair_slot)
        return -1

    def physics_commands(self, actions: np.ndarray) -> np.ndarray:
        """Physics commands (B, N, 4) from clipped normalised actions (B, N, act_dim).

        ``acceleration``: the desired acceleration ``actions * accel_limits`` passes the
        speed limit ``max_speed`` (``dynamics._govern_speed``), then eq. 19 gives thrust and
        attitude. ``thrust_torque``: ``U1 = g (1 + a0)``, torques ``torque_limit * a1..3``.
        """
        cfg = self.config
        g = cfg.quad.gravity
        if self.mode == dynamics.MODE_ATTITUDE:
            accel = actions * np.array(cfg.accel_limits)
            vel = self.arrays.state[..., 3:5]
            accel[..., 0], accel[..., 1] = dynamics._govern_speed(
                accel[..., 0], accel[..., 1], vel[..., 0], vel[..., 1], self._max_speed,
                cfg.control_dt)
            thrust, roll, pitch = dynamics.desired_attitude(accel, g)
            return np.stack([thrust, roll, pitch, np.zeros_like(thrust)], axis=-1)
        cmd = np.empty(actions.shape[:-1] + (4,))
        cmd[..., 0] = g * (1.0 + actions[..., 0])
        cmd[..., 1:] = cfg.torque_limit * actions[..., 1:]
        return cmd

    def update(self) -> StepOutput:
        """See :meth:`Backend.update`."""
        cfg, a, g = self.config, self.arrays, self.geometry
        lost = self._envelope()
        origin, locked = cov.follow_origin(
            a.origin, self._formation_velocity * cfg.control_dt, a.state[..., :3],
            self.grid.offsets[a.slot_of], a.alive, cfg.spacing, a.frame_locked,
            frame_velocities=a.state[..., 3:5] - self._formation_velocity,
            lock_radius=cov.FRAME_LOCK_RADII * cfg.fill_radius)
        a.origin[:], a.frame_locked[:] = origin, locked
        self.refresh(np.arange(self.num_swarms))
        progress, left = repair_progress(self.repair_before, self.repair_slot, g, cfg.spacing,
                                         cfg.fill_radius)
        terms = reward_terms(g, self.clipped, cfg.reward, cfg.spacing, self.receives, progress,
                             left)
        self._accumulate()
        return StepOutput(sum(terms.values()), np.stack([terms[n] for n in REWARD_TERMS]),
                          lost)

    def _envelope(self) -> np.ndarray:
        """End the UAVs outside the flight envelope; their causes (B, N) int8 (0: none)."""
        cfg, a = self.config, self.arrays
        lost = np.zeros(a.alive.shape, dtype=np.int8)
        pos = a.state[..., :3]
        if cfg.ground_level is not None:
            lost[a.alive & (pos[..., 2] < cfg.ground_level)] = CRASHED
        if cfg.envelope_radius is not None:
            slot = (a.origin + self._formation_velocity * cfg.control_dt)[:, None, :] \
                + self.grid.offsets[a.slot_of]
            d2 = np.sum((pos[..., :2] - slot) ** 2, axis=-1) + (pos[..., 2] - cfg.altitude) ** 2
            lost[a.alive & (lost == 0) & (d2 > cfg.envelope_radius ** 2)] = OUT_OF_BOUNDS
        a.alive[lost > 0] = False
        return lost

    def _accumulate(self) -> None:
        """Add this step to the episode accumulators and update the restoration flags."""
        g, m, dt = self.geometry, self.metrics, self.config.control_dt
        np.minimum(m.min_distance, g.min_distance, out=m.min_distance)
        for name in ("messages_sent", "messages_delivered", "messages_dropped",
                     "messages_blocked"):
            getattr(m, name)[:] += getattr(g, name)
        m.partitions_sum[:] += g.partitions
        np.maximum(m.partitions_max, g.partitions, out=m.partitions_max)
        n_holes = g.holes.sum(axis=-1)
        m.hole_seconds[:] += n_holes * dt
        m.hole_seconds_after_strike[:] += np.where(self.arrays.time > m.first_strike_time,
                                                   n_holes * dt, 0.0)
        m.disconnected_seconds[:] += (~g.connected) * dt
        onsets = g.near & ~self.caches.prev_near
        m.collision_events[:] += onsets.sum(axis=(-1, -2)) // 2
        self.caches.prev_near[:] = g.near
        m.coverage_sum[:] += g.coverage
        m.formation_error_sum[:] += g.formation_error_pct
        restored = (n_holes == 0) & (g.coverage >= self.config.restored_coverage)
        m.restored_since[:] = np.where(restored, np.where(m.restored, m.restored_since,
                                                          self.arrays.time), np.inf)
        m.restored[:] = restored

    # ----------------------------------------------------------------- geometry
    def refresh(self, indices: np.ndarray) -> None:
        """See :meth:`Backend.refresh`."""
        cfg, a, g, idx = self.config, self.arrays, self.geometry, indices
        N, offsets = self.num_uavs, self.grid.offsets
        pos = a.state[idx, :, :3]
        alive = a.alive[idx]
        rel = pos.copy()
        rel[..., :2] -= a.origin[idx][:, None, :]
        filled, nearest, on_slot = cov.filled_slots(
            rel, alive, cfg.rows, cfg.cols, cfg.spacing, cfg.altitude, cfg.fill_radius,
            cfg.fill_altitude_tolerance)
        claims = (on_slot & (nearest != a.slot_of[idx])).any(axis=-1)
        for bl in np.flatnonzero(claims):  # rare: a UAV arrived on a new slot
            cov.claim_slots(a.slot_of[idx[bl]], alive[bl], nearest[bl], on_slot[bl])
        slot_of = a.slot_of[idx]
        target = cov.target_mask(alive.sum(axis=-1), self.grid.rank)
        coverage, best = cov.footprint_coverage(
            rel, alive, offsets, target, cfg.footprint_side, cfg.altitude,
            cfg.footprint_scales_with_altitude)
        dist = cov.pair_distances(pos, alive)
        near = dist < cfg.safe_distance
        jam = self.comm.jam[idx]
        jammed = comm.jammed(pos, jam, a.time[idx]) if jam.shape[1] else None
        adjacency = links.uav_links(slot_of, alive, cfg.rows, cfg.cols, pos, cfg.comm_radius,
                                    jammed)
        c = self.caches  # connectivity and cut vertices change only with the topology
        changed = np.any(adjacency != self._prev_adjacency[idx], axis=(1, 2)) | np.any(
            alive != c.prev_alive[idx], axis=1)
        if changed.any():
            ch = idx[changed]
            c.connected[ch] = topology.is_connected(adjacency[changed], alive[changed])
            c.cut[ch] = topology.cut_vertices(adjacency[changed], alive[changed])
            c.partitions[ch] = topology.components(adjacency[changed], alive[changed])
            self._prev_adjacency[ch] = adjacency[changed]
            c.prev_alive[ch] = alive[changed]
        owner = np.full((idx.size, N), -1, dtype=np.int64)
        bl, i = np.nonzero(alive)
        owner[bl, slot_of[bl, i]] = i
        slot_world = np.empty((idx.size, N, 3))
        slot_world[..., :2] = a.origin[idx][:, None, :] + offsets
        slot_world[..., 2] = cfg.altitude
        own = np.take_along_axis(slot_world, slot_of[..., None], axis=1)
        error = np.where(alive[..., None], pos - own, 0.0)
        g.pos[idx] = pos
        g.vel[idx] = a.state[idx, :, 3:6]
        g.att[idx] = a.state[idx, :, 6:9]
        g.rate[idx] = a.state[idx, :, 9:12]
        g.alive[idx] = alive
        g.slot_of[idx] = slot_of
        g.target[idx] = target
        g.holes[idx] = target & ~filled
        g.coverage[idx] = coverage
        g.best_overlap[idx] = best
        g.near[idx] = near
        g.near_count[idx] = near.sum(axis=-1)
        g.min_distance[idx] = dist.min(axis=(-1, -2))
        g.adjacency[idx] = adjacency
        g.connected[idx] = c.connected[idx]
        g.partitions[idx] = c.partitions[idx]
        g.cut[idx] = c.cut[idx] & alive
        g.owner[idx] = owner
        g.slot_world[idx] = slot_world
        g.slot_distance[idx] = np.linalg.norm(error, axis=-1)
        g.slot_distance_xy[idx] = distance_xy = np.linalg.norm(error[..., :2], axis=-1)
        in_target = np.take_along_axis(target, slot_of, axis=1) & alive
        total = np.sum(np.where(in_target, distance_xy, 0.0), axis=-1)
        g.formation_error_pct[idx] = (100.0 * total / np.maximum(in_target.sum(axis=-1), 1)
                                      / cfg.spacing)
        g.origin[idx] = a.origin[idx]
        g.time[idx] = a.time[idx]
        g.assigned[idx] = -1
        surplus = alive & ~np.take_along_axis(target, slot_of, axis=1)
        for bl in np.flatnonzero(surplus.any(axis=1)):  # swarms with repairs to do
            b = idx[bl]
            cov.assign_surplus(pos[bl], alive[bl], slot_of[bl], target[bl], owner[bl],
                               slot_world[bl], g.assigned[b])
        comm.exchange(self.comm, g, idx, a.steps, a.time, self.grid.neighbours,
                      self.comm_settings)

    def observe(self, indices: np.ndarray) -> np.ndarray:
        """See :meth:`Backend.observe`."""
        g = self.geometry
        if indices.size != self.num_swarms or np.any(indices != np.arange(self.num_swarms)):
            g = g.select(indices)
        return OBSERVATION_MODES[self.config.observation].build(g, self.grid, self.config)


__all__ = ["NumpyBackend"]
