"""The torch backend's step as fixed-shape, functional stages (each can be compiled).

:class:`Stages` holds a config's constants and splits one control step into pure
functions of tensors with shapes fixed by B and N: no host synchronisation, no in-place
writes to their inputs, no data-dependent shapes. The backend (:mod:`.backend`)
calls them in order, writes their results into its persistent tensors and runs the rare,
data-dependent parts in between (slot takeovers, connectivity and cut vertices, the
surplus matching). So ``torch.compile`` can compile each stage once per batch size
(:meth:`TorchBackend.compile`): inductor fuses a stage's hundreds of element-wise
operations into a few kernels, and in ``mode="reduce-overhead"`` replays them as CUDA
graphs (which need exactly that: static shapes, no mutated inputs, no synchronisation).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from swarm_env.sim import coverage as cov
from swarm_env.sim import dynamics, topology
from swarm_env.sim.backends.base import CRASHED, OUT_OF_BOUNDS
from swarm_env.sim.backends.torch import geometry as tg
from swarm_env.sim.backends.torch import outputs as to
from swarm_env.sim.backends.torch.ops import desired_attitude, govern_speed, rk4_substep

Tensor = torch.Tensor


class Stages:
    """One config's step stages on one device and float type (module docstring)."""

    def __init__(self, config, grid, device: torch.device, dtype: torch.dtype):
        self.config = cfg = config
        self.dtype = dtype

        def tensor(x, kind=dtype):
            return torch.tensor(np.asarray(x), dtype=kind, device=device)

        self.mode = (dynamics.MODE_ATTITUDE if cfg.action_mode == "acceleration"
                     else dynamics.MODE_DIRECT)
        self.params = tuple(float(x) for x in dynamics.pack_params(cfg.quad, cfg.attitude))
        self.offsets = tensor(grid.offsets)
        self.rank = tensor(grid.rank, torch.long)
        self.rank_fraction = tensor(grid.rank_fraction)
        self.neighbours = tensor(grid.neighbours, torch.long)
        self.slot_adjacency = tensor(topology.slot_adjacency(cfg.rows, cfg.cols), torch.bool)
        fv = np.asarray(cfg.formation_velocity, dtype=float)
        self.formation_velocity = tensor(fv)
        self.frame_step = tensor(fv * cfg.control_dt)  # numpy's product, then cast
        self.max_speed = math.inf if cfg.max_speed is None else float(cfg.max_speed)
        self.horizon = cfg.max_cycles * cfg.control_dt

    # ------------------------------------------------------------ prepare, physics
    def commands(self, actions, alive, state, assigned, g):
        """``NumpyBackend.prepare`` after the finiteness check: clipped actions, physics
        commands (``physics_commands``), repair targets and their distances."""
        clipped = torch.where(alive[..., None], actions.clamp(-1.0, 1.0), 0.0)
        repair_slot = torch.where(alive, assigned, -1)
        return (clipped, self.physics_commands(clipped, state), repair_slot,
                to.assigned_distance(g, repair_slot))

    def physics_commands(self, actions, state):
        """``NumpyBackend.physics_commands``: (B, N, 4) from clipped actions."""
        cfg = self.config
        g = cfg.quad.gravity
        if self.mode == dynamics.MODE_ATTITUDE:
            ax, ay = govern_speed(actions[..., 0] * cfg.accel_limit_xy,
                                  actions[..., 1] * cfg.accel_limit_xy, state[..., 3],
                                  state[..., 4], self.max_speed, cfg.control_dt)
            thrust, roll, pitch = desired_attitude(ax, ay, actions[..., 2] * cfg.accel_limit_z
                                                   + g, 0.0, 1.0)
            return torch.stack([thrust, roll, pitch, torch.zeros_like(thrust)], dim=-1)
        return torch.cat([g * (1.0 + actions[..., :1]), cfg.torque_limit * actions[..., 1:]],
                         dim=-1)

    def substep(self, state, cmd, t, phase_cos, phase_sin):
        """One RK4 step of ``sim_dt`` from times ``t`` (B, 1): ``dynamics._rk4_substep``
        itself on tensors (:mod:`.ops`); the new (B, N, 12) state and the integral of
        |U|^2. The stage that ``torch.compile`` fuses (once, then called ``substeps``
        times per control step)."""
        cfg = self.config
        s, de = rk4_substep(tuple(state.unbind(-1)), tuple(cmd.unbind(-1)), self.mode, t,
                            cfg.sim_dt, cfg.quad.disturbance_amplitude,
                            cfg.quad.disturbance_frequency, tuple(phase_cos.unbind(-1)),
                            tuple(phase_sin.unbind(-1)), self.params)
        return torch.stack(s, dim=-1), de

    def physics(self, state, cmd, alive, time, phase_cos, phase_sin, energy, substep=None):
        """``physics.integrate``: ``substeps`` calls of ``substep`` (or the compiled one);
        the new state and energy. Every UAV is integrated, the dead ones then restored (the
        numpy integrator skips them, with the same result)."""
        cfg = self.config
        substep = substep or self.substep
        t = time.to(state.dtype)[:, None]
        s, acc = state, torch.zeros_like(energy)
        for k in range(cfg.substeps):
            s, de = substep(s, cmd, t + k * cfg.sim_dt, phase_cos, phase_sin)
            acc = acc + de
        return (torch.where(alive[..., None], s, state),
                torch.where(alive, energy + acc, energy))

    # ----------------------------------------------------------------- update
    def frame(self, state, alive, slot_of, origin, locked):
        """``NumpyBackend._envelope`` then ``coverage.follow_origin``: the causes (B, N) int8
        of the UAVs the envelope ends, the alive mask after it, the new frame."""
        cfg = self.config
        pos = state[..., :3]
        offsets = self.offsets[slot_of]
        crashed = torch.zeros_like(alive)
        out = torch.zeros_like(alive)
        if cfg.ground_level is not None:
            crashed = alive & (pos[..., 2] < cfg.ground_level)
        if cfg.envelope_radius is not None:
            gap = pos[..., :2] - ((origin + self.frame_step)[:, None, :] + offsets)
            dz = pos[..., 2] - cfg.altitude
            d2 = (gap[..., 0] * gap[..., 0] + gap[..., 1] * gap[..., 1]) + dz * dz
            out = alive & ~crashed & (d2 > cfg.envelope_radius ** 2)
        lost = torch.where(crashed, CRASHED, torch.where(out, OUT_OF_BOUNDS, 0)).to(torch.int8)
        alive = alive & (lost == 0)
        origin, locked = tg.follow_origin(
            origin, self.frame_step, pos, offsets, alive, cfg.spacing, locked,
            state[..., 3:5] - self.formation_velocity, cov.FRAME_LOCK_RADII * cfg.fill_radius,
            cov.FRAME_HOLD_SPEED)
        return lost, alive, origin, locked

    def slots(self, state, alive, origin, slot_of):
        """Frame positions, filled slots, each UAV's nearest slot, and who claims one."""
        cfg = self.config
        pos = state[..., :3]
        rel = torch.cat([pos[..., :2] - origin[:, None, :], pos[..., 2:]], dim=-1)
        filled, nearest, on_slot = tg.filled_slots(
            rel, alive, cfg.rows, cfg.cols, cfg.spacing, cfg.altitude, cfg.fill_radius,
            cfg.fill_altitude_tolerance)
        return rel, filled, nearest, on_slot, (on_slot & (nearest != slot_of)).any(-1)

    def shape(self, state, alive, slot_of, rel, prev_adjacency, prev_alive, jam, time):
        """Target shape, coverage, pair distances, links (``jam`` (K, Z, 7) the jamming
        zones, ``time`` (K,) s) and whether the links changed."""
        cfg = self.config
        target = tg.target_mask(alive.sum(-1), self.rank)
        coverage, best = tg.footprint_coverage(
            rel, alive, self.offsets, target, cfg.footprint_side, cfg.altitude,
            cfg.footprint_scales_with_altitude)
        dist, d2 = tg.pair_distances(state[..., :3], alive)
        adjacency = tg.uav_links(slot_of, alive, self.slot_adjacency, d2, cfg.comm_radius,
                                 tg.jammed(state[..., :3], jam, time))
        changed = (adjacency != prev_adjacency).any(-1).any(-1) | (alive != prev_alive).any(-1)
        return target, coverage, best, dist, adjacency, changed

    def finish(self, state, alive, slot_of, origin, target, filled, dist, cut, adjacency,
               plan_start, time):
        """The rest of the geometry, in ``Geometry`` names (the heard fields of the perfect
        links), and which swarms have surplus UAVs (repairs to match)."""
        cfg = self.config
        pos = state[..., :3]
        K, N = alive.shape
        spare = torch.full((K, N + 1), -1, dtype=torch.long, device=pos.device)
        owner = spare.scatter(1, torch.where(alive, slot_of, N),
                              torch.arange(N, device=pos.device).expand(K, N))[:, :N]
        slot_world = torch.cat([origin[:, None, :] + self.offsets,
                                torch.full((K, N, 1), cfg.altitude, dtype=pos.dtype,
                                           device=pos.device)], dim=-1)
        error = torch.where(alive[..., None], pos - tg.gather_rows(slot_world, slot_of), 0.0)
        distance_xy = torch.sqrt(error[..., 0] * error[..., 0] + error[..., 1] * error[..., 1])
        in_target = torch.gather(target, 1, slot_of) & alive
        total = torch.where(in_target, distance_xy, 0.0).sum(-1)
        near = dist < cfg.safe_distance
        out = {"holes": target & ~filled, "near": near, "near_count": near.sum(-1),
               "min_distance": dist.amin((-1, -2)), "cut": cut & alive, "owner": owner,
               "slot_world": slot_world, "slot_distance": torch.sqrt((error * error).sum(-1)),
               "slot_distance_xy": distance_xy,
               "formation_error_pct": 100.0 * total / in_target.sum(-1).clamp_min(1).to(
                   pos.dtype) / cfg.spacing,
               "plan_origin": plan_start + self.formation_velocity * time.to(pos.dtype)[:, None],
               **tg.perfect_heard(pos, state[..., 3:6], alive, slot_of, owner, adjacency,
                                  self.neighbours)}
        return out, (alive & ~torch.gather(target, 1, slot_of)).any(-1)

    def outputs(self, g, clipped, receives, repair_slot, repair_before, m, prev_near, time):
        """Reward terms (T, B, N), rewards (B, N) and the accumulators after this step
        (``NumpyBackend._accumulate``), as a new :class:`~.base.Accumulators`."""
        cfg, dt, f64 = self.config, self.config.control_dt, torch.float64
        progress, left = to.repair_progress(repair_before, repair_slot, g, cfg.spacing,
                                            cfg.fill_radius)
        terms, rewards = to.reward_terms(g, clipped, cfg.reward, cfg.spacing, receives,
                                         progress, left)
        n_holes = g.holes.sum(-1)
        hole_time = n_holes.to(f64) * dt
        onsets = g.near & ~prev_near
        restored = (n_holes == 0) & (g.coverage >= cfg.restored_coverage)
        m = m._replace(
            min_distance=torch.minimum(m.min_distance, g.min_distance.to(f64)),
            hole_seconds=m.hole_seconds + hole_time,
            hole_seconds_after_strike=m.hole_seconds_after_strike + torch.where(
                time > m.first_strike_time, hole_time, 0.0),
            disconnected_seconds=m.disconnected_seconds + (~g.connected).to(f64) * dt,
            collision_events=m.collision_events + onsets.sum((-1, -2)) // 2,
            coverage_sum=m.coverage_sum + g.coverage.to(f64),
            formation_error_sum=m.formation_error_sum + g.formation_error_pct.to(f64),
            restored=restored,
            restored_since=torch.where(restored, torch.where(m.restored, m.restored_since,
                                                             time), math.inf),
            messages_sent=m.messages_sent + g.messages_sent,
            messages_delivered=m.messages_delivered + g.messages_delivered,
            messages_dropped=m.messages_dropped + g.messages_dropped,
            messages_blocked=m.messages_blocked + g.messages_blocked,
            partitions_sum=m.partitions_sum + g.partitions,
            partitions_max=torch.maximum(m.partitions_max, g.partitions))
        return terms, rewards, m

    # --------------------------------------------------------------- outputs
    def observations(self, g):
        """``observation.build_observations`` (B, N, OBS_DIM) float32."""
        return to.build_observations(g, self.rank_fraction, self.neighbours,
                                     self.formation_velocity, self.config.spacing,
                                     self.config.obs_clip)

    def state(self, g):
        """``observation.build_state`` (B, state_dim) float32."""
        cfg = self.config
        return to.build_state(g, self.formation_velocity, self.offsets, cfg.spacing,
                              cfg.altitude, self.horizon)


STAGES = ("commands", "substep", "frame", "slots", "shape", "finish", "outputs",
          "observations", "state")
"""The stages :meth:`TorchBackend.compile` compiles (each called on all B swarms)."""

__all__ = ["STAGES", "Stages"]
