"""Batched swarm engine: B independent swarms stepped by one set of array operations.

Every array has a leading swarm axis ``B`` and a UAV axis ``N``. ``swarm_env.parallel_env``
is the ``B = 1`` case of this engine; the SB3 vector env runs it with large ``B``. The
engine knows nothing of PettingZoo: it takes normalised actions ``(B, N, act_dim)`` in
[-1, 1] and returns arrays.

One control step (``control_dt``): hold the commands, run ``substeps`` RK4 physics steps
(:mod:`swarm_env.sim.physics`), advance the clocks, fire due strikes, update the formation
frame, let UAVs that arrived on a vacant slot take it over (topology reconstruction),
recompute topology, holes and coverage, then rewards and episode metrics.

Two implementations of the per-step work after the physics, chosen by ``config.backend``
(the same switch as the physics): ``numpy`` runs the readable, vectorised reference code
of :mod:`swarm_env.sim.coverage`, :mod:`swarm_env.sim.topology`,
:mod:`swarm_env.sim.observation` and
:mod:`swarm_env.sim.reward`; ``numba`` (the default when installed) runs their compiled
counterparts in :mod:`swarm_env.sim.kernels`, one ``prange`` loop over swarms. Both give the
same results to float rounding (``tests/test_kernels.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swarm_env.config import EnvConfig
from swarm_env.sim import coverage as cov
from swarm_env.sim import dynamics, kernels, physics, topology
from swarm_env.sim.initial import initial_states
from swarm_env.sim.observation import OBS_DIM, build_observations, build_state, state_dim
from swarm_env.sim.reward import REWARD_TERMS, assigned_distance, repair_progress, reward_terms
from swarm_env.sim.strikes import StrikeProcess


@dataclass
class StepResult:
    """What one engine step returns (B swarms, N UAVs)."""

    rewards: np.ndarray  # (B, N) float, zero for agents dead before the step
    terms: dict[str, np.ndarray]  # reward term name -> (B, N), weighted
    died: np.ndarray  # (B, N) bool, struck during this step
    truncated: np.ndarray  # (B,) bool, time limit reached
    done: np.ndarray  # (B,) bool, episode over (time limit or no UAV left)


class SwarmEngine:
    """B swarms of N quadrotors under strikes; see the module docstring."""

    def __init__(self, config: EnvConfig, num_swarms: int = 1):
        if not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig, got {type(config).__name__}")
        config.validate()
        if not isinstance(num_swarms, (int, np.integer)) or num_swarms < 1:
            raise ValueError(f"num_swarms must be an integer >= 1 (got {num_swarms!r})")
        self.config = cfg = config
        self.num_swarms = B = int(num_swarms)
        self.num_uavs = N = cfg.num_uavs
        self.offsets = topology.slot_offsets(cfg.rows, cfg.cols, cfg.spacing)
        self.neighbours = topology.grid_neighbours(cfg.rows, cfg.cols)
        self.formation_velocity = np.asarray(cfg.formation_velocity, dtype=float)
        self.heading = cov.heading_of(self.formation_velocity)
        order = cov.trailing_order(self.offsets, self.heading)
        self.rank = np.empty(N, dtype=np.int64)
        self.rank[order] = np.arange(N)
        self.trailing_order = order
        self.params = dynamics.pack_params(cfg.quad, cfg.attitude)
        self.backend = physics.resolve_backend(cfg.backend)
        self.mode = dynamics.MODE_ATTITUDE if cfg.action_mode == "acceleration" else \
            dynamics.MODE_DIRECT
        self.act_dim = 3 if cfg.action_mode == "acceleration" else 4
        self.obs_dim = OBS_DIM
        self.state_dim = state_dim(N, N)
        self.max_cycles = cfg.max_cycles
        self.horizon = cfg.max_cycles * cfg.control_dt

        self.state = np.zeros((B, N, 12))
        self.alive = np.ones((B, N), dtype=bool)
        self.slot_of = np.tile(np.arange(N), (B, 1))
        self.time = np.zeros(B)
        self.steps = np.zeros(B, dtype=np.int64)
        self.origin = np.zeros((B, 2))
        self.frame_locked = np.zeros(B, dtype=bool)  # see coverage.follow_origin
        self.phase_cos = np.ones((B, N, 6))
        self.phase_sin = np.zeros((B, N, 6))
        self.energy = np.zeros((B, N))
        self.last_action = np.zeros((B, N, self.act_dim))
        self._rngs: list[np.random.Generator | None] = [None] * B
        self.strikes = [StrikeProcess(cfg.strikes, cfg.rows, cfg.cols,
                                      self.offsets @ self.heading, self.horizon)
                        for _ in range(B)]
        self._prev_adjacency = np.zeros((B, N, N), dtype=bool)  # topology cache (numpy)
        self._prev_links = np.full((B, N, 4), -2, dtype=np.int64)  # topology cache (numba)
        self._cut = np.zeros((B, N), dtype=bool)
        self._connected = np.ones(B, dtype=bool)
        self._prev_alive = np.zeros((B, N), dtype=bool)
        self._prev_near = np.zeros((B, N, N), dtype=bool)
        self.hole_seconds = np.zeros(B)
        self.disconnected_seconds = np.zeros(B)
        self.episode_min_distance = np.full(B, np.inf)
        self.collision_events = np.zeros(B, dtype=np.int64)
        self.coverage_sum = np.zeros(B)
        self.formation_error_sum = np.zeros(B)
        self.strike_log: list[list[dict]] = [[] for _ in range(B)]
        # strikes whose reconfiguration time is not final yet, and the restored flag
        self._open_strikes: list[list[int]] = [[] for _ in range(B)]
        self._n_open = np.zeros(B, dtype=np.int64)
        self._restored = np.ones(B, dtype=bool)
        self._next_strike = np.full(B, np.inf)
        self.geo = _empty_geometry(B, N)
        self._compiled = self.backend == "numba"
        if self._compiled:
            self._geometry = kernels.Geometry(**self.geo)
            self._constants = kernels.pack_constants(cfg)
            self._obs_layout = kernels.observation_layout()
            self._command_constants = kernels.pack_command_constants(cfg)
        self._rank_fraction = self.rank / max(N - 1, 1)
        self._max_speed = np.inf if cfg.max_speed is None else float(cfg.max_speed)
        self._started = False

    # ------------------------------------------------------------------ reset
    def reset(self, seeds=None, indices=None) -> None:
        """Start new episodes for the swarms ``indices`` (all by default).

        ``seeds``: None, one int (swarm ``k`` of ``indices`` gets ``seed + k``), or a
        sequence of ints/None per swarm. A swarm without a seed keeps drawing from its
        generator (fresh entropy on its first reset), as Gymnasium does.
        """
        idx = np.arange(self.num_swarms) if indices is None else self._swarm_indices(indices)
        if seeds is None or isinstance(seeds, (int, np.integer)):
            seed_list = [None if seeds is None else int(seeds) + k for k in range(idx.size)]
        else:
            seed_list = list(seeds)
            if len(seed_list) != idx.size:
                raise ValueError(f"got {len(seed_list)} seeds for {idx.size} swarms")
        cfg, N = self.config, self.num_uavs
        for b, seed in zip(idx, seed_list):
            if seed is not None:
                self._rngs[b] = np.random.default_rng(seed)
            elif self._rngs[b] is None:
                self._rngs[b] = np.random.default_rng()
            rng = self._rngs[b]
            if cfg.disturbance_phase == "random":
                phase = rng.uniform(0.0, 2.0 * np.pi, (N, 6))
            else:
                phase = np.zeros((N, 6))
            self.phase_cos[b], self.phase_sin[b] = np.cos(phase), np.sin(phase)
            self.state[b] = initial_states(cfg, self.offsets, rng)
            self.strikes[b].reset(rng)
            self._next_strike[b] = self.strikes[b].next_time
        self.alive[idx] = True
        self.slot_of[idx] = np.arange(N)
        self.time[idx] = 0.0
        self.steps[idx] = 0
        self.energy[idx] = 0.0
        self.last_action[idx] = 0.0
        rel = self.state[idx, :, :2] - self.offsets
        self.origin[idx] = rel.mean(axis=1)
        self.frame_locked[idx] = False
        self._prev_alive[idx] = False  # force the topology cache to recompute
        self._reset_metrics(idx)
        self._refresh(idx)
        self._prev_near[idx] = self.geo["near"][idx]
        self.episode_min_distance[idx] = self.geo["min_distance"][idx]
        self._started = True

    def _swarm_indices(self, indices) -> np.ndarray:
        """Validated 1-D int64 array of swarm numbers; ValueError when out of range."""
        idx = np.atleast_1d(np.asarray(indices))
        if idx.ndim != 1 or (idx.size and idx.dtype.kind not in "iu"):
            raise ValueError(f"swarm indices must be a 1-D sequence of integers, got {indices!r}")
        idx = idx.astype(np.int64)
        if idx.size and (idx.min() < 0 or idx.max() >= self.num_swarms):
            raise ValueError(f"swarm indices must be in 0..{self.num_swarms - 1}")
        return idx

    # ------------------------------------------------------------------- step
    def step(self, actions: np.ndarray) -> StepResult:
        """Advance every swarm by one control step with normalised actions (B, N, act_dim).

        Raises ValueError, before changing anything, for a wrong shape, a non-finite action
        of an alive UAV, or a swarm whose episode is over (reset it first). Finite actions
        are clipped to [-1, 1]; actions of dead UAVs are ignored.
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(actions, dtype=float)
        expected = (self.num_swarms, self.num_uavs, self.act_dim)
        if a.shape != expected:
            raise ValueError(f"actions must have shape {expected}, got {a.shape}")
        cfg = self.config
        B, N = self.num_swarms, self.num_uavs
        if self._compiled:
            clipped = np.empty_like(a)
            cmd = np.empty((B, N, 4))
            bad = kernels.driver("prepare", B)(a, self.alive, self.state,
                                               self._command_constants, clipped, cmd)
        else:
            flags = self.alive & ~np.isfinite(a).all(axis=-1)
            bad = int(np.argmax(flags)) if flags.any() else -1
        if bad >= 0:
            b, i = divmod(bad, N)
            raise ValueError(f"non-finite action for uav_{i + 1} in swarm {b}: {a[b, i]}")
        finished = self.finished()
        if finished.any():
            raise ValueError(f"swarm(s) {np.flatnonzero(finished).tolist()} finished their "
                             "episode; reset them before stepping")
        if not self._compiled:
            clipped = np.where(self.alive[..., None], np.clip(a, -1.0, 1.0), 0.0)
            cmd = self.commands(clipped)
        a = self.last_action = clipped
        receives = self.alive.copy()
        assigned = np.where(receives, self.geo["assigned"], -1)
        repair_before = assigned_distance(self.geo, assigned)
        physics.integrate(
            self.state.reshape(B * N, 12), cmd.reshape(B * N, 4),
            self.alive.reshape(-1), np.repeat(self.time, N), self.phase_cos.reshape(B * N, 6),
            self.phase_sin.reshape(B * N, 6), self.mode, cfg.substeps, cfg.sim_dt,
            cfg.quad.disturbance_amplitude, cfg.quad.disturbance_frequency, self.params,
            self.energy.reshape(-1), self.backend)
        self.steps += 1
        self.time = self.steps * cfg.control_dt
        died = self._fire_strikes()
        if self._compiled:
            weighted = np.empty((len(REWARD_TERMS), B, N))
            rewards = np.empty((B, N))
            restored = np.empty(B, dtype=bool)
            kernels.driver("step", B)(
                self.state, self.alive, self.slot_of, self.origin, self.frame_locked,
                self.time, self._constants, self.offsets, self.rank, self.neighbours,
                self._geometry, self._prev_links, self._prev_alive, self._connected, self._cut,
                a, receives, weighted, rewards, self._prev_near, self.episode_min_distance,
                self.hole_seconds, self.disconnected_seconds, self.collision_events,
                self.coverage_sum, self.formation_error_sum, restored)
            terms = dict(zip(REWARD_TERMS, weighted))
            progress = repair_progress(repair_before, assigned, self.geo, cfg.spacing,
                                       cfg.fill_radius)
            terms["repair"] = cfg.reward.repair * progress
            rewards += terms["repair"]
        else:
            offsets_of_uav = self.offsets[self.slot_of]
            self.origin, self.frame_locked = cov.follow_origin(
                self.origin, self.formation_velocity * cfg.control_dt, self.state[..., :3],
                offsets_of_uav, self.alive, cfg.spacing, self.frame_locked,
                frame_velocities=self.state[..., 3:5] - self.formation_velocity,
                lock_radius=cov.FRAME_LOCK_RADII * cfg.fill_radius)
            self._refresh(np.arange(B))
            progress = repair_progress(repair_before, assigned, self.geo, cfg.spacing,
                                       cfg.fill_radius)
            terms = reward_terms(self.geo, a, cfg.reward, cfg.spacing, receives, progress)
            rewards = sum(terms.values())
            restored = self._update_metrics()
        self._log_restored(restored)
        truncated = self.steps >= self.max_cycles
        done = truncated | ~self.alive.any(axis=-1)
        return StepResult(rewards, terms, died, truncated, done)

    def finished(self) -> np.ndarray:
        """Swarms whose episode is over (time limit or no UAV left), (B,) bool."""
        return (self.steps >= self.max_cycles) | ~self.alive.any(axis=-1)

    def commands(self, actions: np.ndarray) -> np.ndarray:
        """Physics commands (B, N, 4) from clipped normalised actions (see README).

        In ``acceleration`` mode the commanded acceleration passes the speed limit
        ``max_speed`` (``dynamics._govern_speed``) before eq. 19 turns it into attitude.
        """
        cfg = self.config
        g = cfg.quad.gravity
        if self.mode == dynamics.MODE_ATTITUDE:
            limits = np.array(cfg.accel_limits)
            accel = actions * limits
            vel = self.state[..., 3:5]
            accel[..., 0], accel[..., 1] = dynamics._govern_speed(
                accel[..., 0], accel[..., 1], vel[..., 0], vel[..., 1], self._max_speed,
                cfg.control_dt)
            thrust, roll, pitch = dynamics.desired_attitude(accel, g)
            return np.stack([thrust, roll, pitch, np.zeros_like(thrust)], axis=-1)
        cmd = np.empty(actions.shape[:-1] + (4,))
        cmd[..., 0] = g * (1.0 + actions[..., 0])
        cmd[..., 1:] = cfg.torque_limit * actions[..., 1:]
        return cmd

    # ---------------------------------------------------------------- strikes
    def _fire_strikes(self) -> np.ndarray:
        died = np.zeros((self.num_swarms, self.num_uavs), dtype=bool)
        due = np.flatnonzero(self._next_strike <= self.time + 1e-9)
        for b in due:
            hit = self.strikes[b].fire(self.time[b], self.alive[b], self.slot_of[b],
                                       self.state[b, :, :3])
            self._next_strike[b] = self.strikes[b].next_time
            if hit.size == 0:
                continue
            died[b, hit] = True
            self.alive[b, hit] = False
            self.strike_log[b].append({
                "time": float(self.time[b]),
                "uavs": [f"uav_{i + 1}" for i in hit],
                "positions": self.state[b, hit, :3].tolist(),
                "reconfiguration_time": None,
            })
            log = self.strike_log[b]
            # strikes restored before this one are final; this one opens a new repair
            self._open_strikes[b] = [k for k in self._open_strikes[b]
                                     if log[k]["reconfiguration_time"] is None]
            self._open_strikes[b].append(len(log) - 1)
            self._n_open[b] = len(self._open_strikes[b])
            self._restored[b] = False  # the next metrics update re-checks restoration
        return died

    # --------------------------------------------------------------- geometry
    def _claim_slots(self, idx, nearest, on_slot) -> None:
        """Topology reconstruction (``coverage.claim_slots``) of the swarms with a claim."""
        claims = (on_slot & (nearest != self.slot_of[idx])).any(axis=-1)
        for bl in np.flatnonzero(claims):  # rare: a UAV arrived on a new slot
            b = idx[bl]
            cov.claim_slots(self.slot_of[b], self.alive[b], nearest[bl], on_slot[bl])

    def _refresh(self, idx: np.ndarray) -> None:
        """Recompute topology, holes, coverage and distances for swarms ``idx``."""
        if self._compiled:
            kernels.driver("refresh", idx.size)(
                idx, self.state, self.alive, self.slot_of, self.origin, self.time,
                self._constants, self.offsets, self.rank, self.neighbours, self._geometry,
                self._prev_links, self._prev_alive, self._connected, self._cut)
            return
        cfg = self.config
        N = self.num_uavs
        pos = self.state[idx, :, :3]
        alive = self.alive[idx]
        rel = pos.copy()
        rel[..., :2] -= self.origin[idx][:, None, :]
        filled, nearest, on_slot = cov.filled_slots(
            rel, alive, cfg.rows, cfg.cols, cfg.spacing, cfg.altitude, cfg.fill_radius,
            cfg.fill_altitude_tolerance)
        self._claim_slots(idx, nearest, on_slot)
        slot_of = self.slot_of[idx]
        target = cov.target_mask(alive.sum(axis=-1), self.rank)
        holes = target & ~filled
        coverage, best = cov.footprint_coverage(
            rel, alive, self.offsets, target, cfg.footprint_side, cfg.altitude,
            cfg.footprint_scales_with_altitude)
        dist = cov.pair_distances(pos, alive)
        near = dist < cfg.safe_distance
        adjacency = topology.uav_adjacency(slot_of, alive, cfg.rows, cfg.cols, pos,
                                           cfg.comm_radius)
        # Connectivity and cut vertices depend on the topology only: recompute on change.
        changed = np.any(adjacency != self._prev_adjacency[idx], axis=(1, 2)) | np.any(
            alive != self._prev_alive[idx], axis=1)
        if changed.any():
            ch = idx[changed]
            self._connected[ch] = topology.is_connected(adjacency[changed], alive[changed])
            self._cut[ch] = topology.cut_vertices(adjacency[changed], alive[changed])
            self._prev_adjacency[ch] = adjacency[changed]
            self._prev_alive[ch] = alive[changed]
        connected = self._connected[idx]
        slot = slot_of
        owner = np.full((idx.size, N), -1, dtype=np.int64)
        bl, i = np.nonzero(alive)
        owner[bl, slot[bl, i]] = i
        slot_world = np.empty((idx.size, N, 3))
        slot_world[..., :2] = self.origin[idx][:, None, :] + self.offsets
        slot_world[..., 2] = cfg.altitude
        own = np.take_along_axis(slot_world, slot[..., None], axis=1)
        error = np.where(alive[..., None], pos - own, 0.0)
        g = self.geo
        g["pos"][idx] = pos
        g["vel"][idx] = self.state[idx, :, 3:6]
        g["att"][idx] = self.state[idx, :, 6:9]
        g["rate"][idx] = self.state[idx, :, 9:12]
        g["alive"][idx] = alive
        g["slot_of"][idx] = slot_of
        g["target"][idx] = target
        g["holes"][idx] = holes
        g["coverage"][idx] = coverage
        g["best_overlap"][idx] = best
        g["near"][idx] = near
        g["near_count"][idx] = near.sum(axis=-1)
        g["min_distance"][idx] = dist.min(axis=(-1, -2))
        g["adjacency"][idx] = adjacency
        g["connected"][idx] = connected
        g["cut"][idx] = self._cut[idx] & alive
        g["owner"][idx] = owner
        g["slot_world"][idx] = slot_world
        g["slot_distance"][idx] = np.linalg.norm(error, axis=-1)
        g["slot_distance_xy"][idx] = distance_xy = np.linalg.norm(error[..., :2], axis=-1)
        slot_in_target = np.take_along_axis(target, slot_of, axis=1)
        in_target = slot_in_target & alive
        total = np.sum(np.where(in_target, distance_xy, 0.0), axis=-1)
        g["formation_error_pct"][idx] = (100.0 * total / np.maximum(in_target.sum(axis=-1), 1)
                                         / cfg.spacing)
        g["origin"][idx] = self.origin[idx]
        g["time"][idx] = self.time[idx]
        g["assigned"][idx] = -1
        surplus = alive & ~slot_in_target
        for bl in np.flatnonzero(surplus.any(axis=1)):  # swarms with repairs to do
            b = idx[bl]
            cov.assign_surplus(pos[bl], alive[bl], slot_of[bl], target[bl], owner[bl],
                               slot_world[bl], g["assigned"][b])

    def observations(self, indices=None) -> np.ndarray:
        """Per-agent observations (B, N, obs_dim) float32 (a dead UAV sees its frozen state).

        With ``indices`` (swarm numbers), only those swarms: (len(indices), N, obs_dim).
        """
        idx = np.arange(self.num_swarms) if indices is None else self._swarm_indices(indices)
        if self._compiled:
            out = np.empty((idx.size, self.num_uavs, self.obs_dim), dtype=np.float32)
            kernels.driver("observe", idx.size)(
                idx, self._geometry, self._constants, self._obs_layout, self._rank_fraction,
                self.neighbours, out)
            return out
        geo = self.geo if indices is None else {k: v[idx] for k, v in self.geo.items()}
        g = dict(geo, rank=self._rank_fraction, neighbours=self.neighbours,
                 formation_velocity=self.formation_velocity)
        return build_observations(g, self.config.spacing, self.config.obs_clip)

    def global_state(self) -> np.ndarray:
        """Global state (B, state_dim) float32 (layout in :mod:`swarm_env.sim.observation`)."""
        g = dict(self.geo, formation_velocity=self.formation_velocity)
        return build_state(g, self.offsets, self.config.spacing, self.config.altitude,
                           self.horizon)

    # ---------------------------------------------------------------- metrics
    def _reset_metrics(self, idx: np.ndarray) -> None:
        self.hole_seconds[idx] = 0.0
        self.disconnected_seconds[idx] = 0.0
        self.episode_min_distance[idx] = np.inf
        self.collision_events[idx] = 0
        self.coverage_sum[idx] = 0.0
        self.formation_error_sum[idx] = 0.0
        self._n_open[idx] = 0
        for b in idx:
            self.strike_log[b] = []
            self._open_strikes[b] = []

    def formation_error_pct(self) -> np.ndarray:
        """Mean horizontal distance of UAVs in target slots to their slot, % of spacing (B,)."""
        return self.geo["formation_error_pct"].copy()

    def _update_metrics(self) -> np.ndarray:
        """Accumulate the episode metrics of a step (numpy path); return the restored swarms.

        A swarm is restored when it has no hole and its coverage is at least
        ``restored_coverage``; (B,) bool.
        """
        g, dt = self.geo, self.config.control_dt
        np.minimum(self.episode_min_distance, g["min_distance"], out=self.episode_min_distance)
        n_holes = g["holes"].sum(axis=-1)
        self.hole_seconds += n_holes * dt
        self.disconnected_seconds += (~g["connected"]) * dt
        onsets = g["near"] & ~self._prev_near
        self.collision_events += onsets.sum(axis=(-1, -2)) // 2
        self._prev_near[:] = g["near"]
        self.coverage_sum += g["coverage"]
        self.formation_error_sum += g["formation_error_pct"]
        return (n_holes == 0) & (g["coverage"] >= self.config.restored_coverage)

    def _log_restored(self, restored: np.ndarray) -> None:
        """Update the reconfiguration times from this step's restored flags (B,) bool.

        A strike's reconfiguration time runs until the target shape is hole-free with
        coverage >= ``restored_coverage`` and stays so (until the next strike or the end):
        a restoration that is lost again is undone. Loops only over swarms that changed.
        """
        for b in np.flatnonzero((restored != self._restored) & (self._n_open > 0)):
            now = bool(restored[b])
            for k in self._open_strikes[b]:
                rec = self.strike_log[b][k]
                rec["reconfiguration_time"] = float(self.time[b] - rec["time"]) if now \
                    else None
        self._restored[:] = restored

    def step_metrics(self, b: int) -> dict:
        """Per-step metrics of swarm ``b`` (plain Python numbers)."""
        g = self.geo
        return {
            "time": float(self.time[b]),
            "coverage": float(g["coverage"][b]),
            "holes": int(g["holes"][b].sum()),
            "connected": bool(g["connected"][b]),
            "num_alive": int(self.alive[b].sum()),
            "min_distance": float(g["min_distance"][b]),
            "formation_error_pct": float(g["formation_error_pct"][b]),
        }

    def episode_metrics(self, b: int) -> dict:
        """Episode metrics of swarm ``b`` so far (README, 'Metrics')."""
        steps = max(int(self.steps[b]), 1)
        strikes = [{k: v for k, v in rec.items() if k != "positions"}
                   for rec in self.strike_log[b]]
        times = [r["reconfiguration_time"] for r in strikes
                 if r["reconfiguration_time"] is not None]
        return {
            "length": int(self.steps[b]),
            "time": float(self.time[b]),
            "hole_seconds": float(self.hole_seconds[b]),
            "disconnected_seconds": float(self.disconnected_seconds[b]),
            "min_distance": float(self.episode_min_distance[b]),
            "collision_events": int(self.collision_events[b]),
            "energy": float(self.energy[b].sum()),
            "coverage_mean": float(self.coverage_sum[b] / steps),
            "coverage_final": float(self.geo["coverage"][b]),
            "formation_error_pct": float(self.geo["formation_error_pct"][b]),
            "formation_error_pct_mean": float(self.formation_error_sum[b] / steps),
            "uavs_lost": int(self.num_uavs - self.alive[b].sum()),
            "strikes": strikes,
            "reconfiguration_time_mean": float(np.mean(times)) if times else float("nan"),
            "unrestored_strikes": len(strikes) - len(times),
        }


def _empty_geometry(B: int, N: int) -> dict[str, np.ndarray]:
    """Preallocated per-step geometry arrays (see SwarmEngine._refresh), in the order of
    ``kernels.GEOMETRY_FIELDS``."""
    f, i, b = float, np.int64, bool
    spec = {
        "pos": ((B, N, 3), f), "vel": ((B, N, 3), f), "att": ((B, N, 3), f),
        "rate": ((B, N, 3), f), "alive": ((B, N), b), "slot_of": ((B, N), i),
        "target": ((B, N), b), "holes": ((B, N), b), "coverage": ((B,), f),
        "best_overlap": ((B, N), f), "near": ((B, N, N), b), "near_count": ((B, N), i),
        "min_distance": ((B,), f), "adjacency": ((B, N, N), b), "connected": ((B,), b),
        "cut": ((B, N), b), "owner": ((B, N), i), "slot_world": ((B, N, 3), f),
        "slot_distance": ((B, N), f), "slot_distance_xy": ((B, N), f),
        "formation_error_pct": ((B,), f), "origin": ((B, 2), f), "time": ((B,), f),
        "assigned": ((B, N), i),
    }
    assert tuple(spec) == kernels.GEOMETRY_FIELDS
    return {k: np.zeros(shape, dtype=dt) for k, (shape, dt) in spec.items()}


__all__ = ["REWARD_TERMS", "StepResult", "SwarmEngine"]
