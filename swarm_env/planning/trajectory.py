"""Time-parametrised trajectories in the moving formation frame, batched over UAVs.

Frame convention (the same for every planner): the formation frame moves at the commanded
formation velocity ``v_f`` from the plan's origin; a frame position is ``(x, y)`` relative
to that origin and ``z`` relative to the nominal altitude ``z0``. A UAV at rest in the frame
flies at ``v_f`` in the world. The frame is inertial (constant velocity), so frame and world
accelerations are the same.

A trajectory is a cubic Hermite spline through knots ``(time, position, velocity)``; one
:class:`FrameTrajectories` holds M of them with the same number of knots K (shorter ones get
extra knots by exact midpoint splits), so evaluating all movers at a time is one array
expression. Smoothstep segments (``3 s^2 - 2 s^3``, zero velocity at both ends) are exact
cubic Hermite segments, which is what the straight-line and RRT planners produce.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SMOOTHSTEP_PEAK_SPEED = 1.5  # max of d/ds (3 s^2 - 2 s^3): peak speed = 1.5 L / T
SMOOTHSTEP_PEAK_ACCEL = 6.0  # max |d2/ds2|: peak acceleration = 6 L / T^2


@dataclass(frozen=True)
class FrameTrajectories:
    """M cubic Hermite trajectories in the formation frame (see the module docstring).

    ``times`` (M, K) seconds since the plan start, strictly increasing per row, first knot
    at 0; ``positions`` (M, K, 3) m and ``velocities`` (M, K, 3) m/s, frame-relative.
    Before the first knot a trajectory holds its first knot, after the last its last.
    """

    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray

    def __post_init__(self):
        times = np.asarray(self.times, dtype=float)
        pos = np.asarray(self.positions, dtype=float)
        vel = np.asarray(self.velocities, dtype=float)
        if times.ndim != 2 or times.shape[1] < 2:
            raise ValueError(f"times must have shape (M, K) with K >= 2, got {times.shape}")
        if pos.shape != (*times.shape, 3) or vel.shape != pos.shape:
            raise ValueError(f"positions and velocities must have shape {(*times.shape, 3)}, "
                             f"got {pos.shape} and {vel.shape}")
        if not (np.isfinite(times).all() and np.isfinite(pos).all() and np.isfinite(vel).all()):
            raise ValueError("trajectory knots must be finite")
        if np.any(np.diff(times, axis=1) <= 0):
            raise ValueError("knot times must be strictly increasing along each trajectory")
        for name, value in (("times", times), ("positions", pos), ("velocities", vel)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def count(self) -> int:
        """Number of trajectories M."""
        return self.times.shape[0]

    @property
    def durations(self) -> np.ndarray:
        """Time (s) at which each trajectory reaches its last knot, (M,)."""
        return self.times[:, -1]

    @property
    def starts(self) -> np.ndarray:
        """First knot positions (M, 3) m."""
        return self.positions[:, 0]

    @property
    def ends(self) -> np.ndarray:
        """Last knot positions (M, 3) m."""
        return self.positions[:, -1]

    def evaluate(self, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position (m), velocity (m/s), acceleration (m/s^2) at times ``tau`` (s).

        ``tau`` is a scalar (returns (M, 3) each) or an array (S,) (returns (S, M, 3) each).
        """
        tau = np.asarray(tau, dtype=float)
        scalar = tau.ndim == 0
        taus = tau.reshape(-1)
        t = self.times[None]  # (1, M, K)
        k = np.sum(t <= taus[:, None, None], axis=-1) - 1  # (S, M) segment index
        k = np.clip(k, 0, self.times.shape[1] - 2)
        m = np.arange(self.count)[None, :]
        t0, t1 = self.times[m, k], self.times[m, k + 1]
        h = t1 - t0
        u = np.clip((taus[:, None] - t0) / h, 0.0, 1.0)[..., None]
        p0, p1 = self.positions[m, k], self.positions[m, k + 1]
        v0, v1 = self.velocities[m, k], self.velocities[m, k + 1]
        hh = h[..., None]
        u2, u3 = u * u, u * u * u
        pos = ((2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * hh * v0
               + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * hh * v1)
        vel = ((6 * u2 - 6 * u) / hh * (p0 - p1) + (3 * u2 - 4 * u + 1) * v0
               + (3 * u2 - 2 * u) * v1)
        acc = ((12 * u - 6) / (hh * hh) * (p0 - p1) + (6 * u - 4) / hh * v0
               + (6 * u - 2) / hh * v1)
        before = (taus[:, None] < self.times[None, :, 0])[..., None]
        after = (taus[:, None] > self.times[None, :, -1])[..., None]
        outside = before | after
        vel = np.where(before, self.velocities[None, :, 0], np.where(after, self.velocities[
            None, :, -1], vel))
        acc = np.where(outside, 0.0, acc)
        if scalar:
            return pos[0], vel[0], acc[0]
        return pos, vel, acc

    def sample(self, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``count`` evenly spaced times over [0, longest duration] and the states there."""
        if count < 2:
            raise ValueError(f"sample needs count >= 2, got {count}")
        taus = np.linspace(0.0, float(self.durations.max()), count)
        return (taus, *self.evaluate(taus))

    def path_lengths(self, samples: int = 200) -> np.ndarray:
        """Length (m) of each trajectory's path in the frame, (M,), from dense samples."""
        _, pos, _, _ = self.sample(samples)
        return np.linalg.norm(np.diff(pos, axis=0), axis=-1).sum(axis=0)

    def subset(self, index) -> FrameTrajectories:
        """The trajectories selected by ``index`` (an int array or boolean mask)."""
        return FrameTrajectories(self.times[index], self.positions[index],
                                 self.velocities[index])

    @classmethod
    def stack(cls, knots: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> FrameTrajectories:
        """Batch per-trajectory knots ``(times (K_i,), positions (K_i, 3), velocities)``.

        Shorter trajectories get extra knots by splitting their longest segments at the
        midpoint, which leaves a cubic Hermite spline unchanged.
        """
        if not knots:
            raise ValueError("stack needs at least one trajectory")
        width = max(len(t) for t, _, _ in knots)
        times, pos, vel = [], [], []
        for t, p, v in knots:
            t, p, v = np.asarray(t, float), np.asarray(p, float), np.asarray(v, float)
            while len(t) < width:
                t, p, v = _split_longest_segment(t, p, v)
            times.append(t)
            pos.append(p)
            vel.append(v)
        return cls(np.stack(times), np.stack(pos), np.stack(vel))

    @classmethod
    def concatenate(cls, parts: list[FrameTrajectories]) -> FrameTrajectories:
        """One batch from several (padded to the widest)."""
        knots = [(p.times[i], p.positions[i], p.velocities[i])
                 for p in parts for i in range(p.count)]
        return cls.stack(knots)


def _split_longest_segment(t: np.ndarray, p: np.ndarray, v: np.ndarray):
    """Insert the exact midpoint knot of the longest segment of one Hermite spline."""
    k = int(np.argmax(np.diff(t)))
    h = t[k + 1] - t[k]
    mid_p = 0.5 * (p[k] + p[k + 1]) + h / 8.0 * (v[k] - v[k + 1])
    mid_v = 1.5 / h * (p[k + 1] - p[k]) - 0.25 * (v[k] + v[k + 1])
    return (np.insert(t, k + 1, t[k] + 0.5 * h), np.insert(p, k + 1, mid_p, axis=0),
            np.insert(v, k + 1, mid_v, axis=0))


def frame_speed_limit(direction: np.ndarray, formation_velocity, v_max: float) -> np.ndarray:
    """Largest frame speed (m/s) along unit ``direction`` (..., 3) keeping |world v| <= v_max.

    Solves ``|v_f + lam u| = v_max`` for lam > 0 (v_f horizontal). Raises ValueError when
    the formation itself flies at v_max or faster.
    """
    vf = np.zeros(3)
    vf[:2] = np.asarray(formation_velocity, dtype=float)[:2]
    if not np.dot(vf, vf) < v_max * v_max:
        raise ValueError(f"the formation speed {np.linalg.norm(vf):.3g} m/s must be below "
                         f"v_max = {v_max:.3g} m/s")
    along = np.asarray(direction, dtype=float) @ vf
    return -along + np.sqrt(along * along - vf @ vf + v_max * v_max)


def smoothstep_duration(delta: np.ndarray, formation_velocity, v_max: float,
                        a_max: float) -> np.ndarray:
    """Shortest smoothstep time (s) for frame displacements ``delta`` (..., 3) (m).

    The peak speed ``1.5 L / T`` must stay within :func:`frame_speed_limit` along the
    displacement, and the peak acceleration ``6 |delta_j| / T^2`` within ``a_max`` on
    every axis (eq. 34's box bound on u). Zero for a zero displacement.
    """
    delta = np.asarray(delta, dtype=float)
    length = np.linalg.norm(delta, axis=-1)
    unit = delta / np.where(length > 0, length, 1.0)[..., None]
    speed_time = SMOOTHSTEP_PEAK_SPEED * length / frame_speed_limit(unit, formation_velocity,
                                                                    v_max)
    accel_time = np.sqrt(SMOOTHSTEP_PEAK_ACCEL * np.abs(delta).max(axis=-1) / a_max)
    return np.where(length > 0, np.maximum(speed_time, accel_time), 0.0)


def smoothstep_knots(waypoints: np.ndarray, durations: np.ndarray,
                     t0: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Knots of a stop-at-every-waypoint path: waypoints (W, 3) m, segment durations (W-1,) s."""
    waypoints = np.asarray(waypoints, dtype=float)
    durations = np.asarray(durations, dtype=float)
    if waypoints.ndim != 2 or waypoints.shape[0] < 2 or durations.shape != (len(waypoints) - 1,):
        raise ValueError("smoothstep_knots needs waypoints (W >= 2, 3) and durations (W - 1,)")
    if np.any(durations <= 0):
        raise ValueError("segment durations must be > 0")
    times = t0 + np.concatenate([[0.0], np.cumsum(durations)])
    return times, waypoints, np.zeros_like(waypoints)


def straight_lines(starts: np.ndarray, goals: np.ndarray, duration: float) -> FrameTrajectories:
    """Synchronous smoothstep straight lines, starts (M, 3) to goals (M, 3) m, in ``duration`` s."""
    starts, goals = np.asarray(starts, float), np.asarray(goals, float)
    if not duration > 0:
        raise ValueError(f"duration must be > 0, got {duration!r}")
    m = starts.shape[0]
    times = np.tile([0.0, float(duration)], (m, 1))
    return FrameTrajectories(times, np.stack([starts, goals], axis=1), np.zeros((m, 2, 3)))
