"""Repair planner of eq. 14-16: who repairs which hole, the intercept, the leap trajectory.

Eq. 14-16 are garbled in the text; what they compute is clear from the paper's own numbers
(eq. 33), docs/design.md section 4:

- The repair UAV comes from the **trailing edge** (opposite the direction of motion). In the
  env, the trailing slots are the ones that drop out of the target shape when UAVs are lost,
  so the candidates are the *surplus* UAVs that own them.
- It flies straight at ``v_max`` to **intercept the empty slot, which keeps moving with the
  formation**: ``|r0 + v_f t| = v_max t``, smallest positive root ``t_b`` (``r0`` = hole slot
  minus repair UAV, ``v_f`` the formation velocity); the heading ``theta_m`` follows.
- Altitude follows a parabolic **leap** ``z_d(t) = z0 + b t - a t^2`` with peak ``h`` that
  lands at ``t_b``: ``b = 4 h / t_b``, ``a = b / t_b``. Several repair UAVs get distinct
  leap heights so their paths are vertically separated.

For the paper's case (UAV 26 struck at slot (10, 40), repair UAV 1 at (0, 0), v_f = (4, 4),
v_max = 8 m/s, h = 20 m) this gives eq. 33: x_d = 4.628 t, y_d = 6.526 t,
z_d = -0.3184 t^2 + 5.0473 t + 100.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment


class NoInterceptError(ValueError):
    """No UAV flying at v_max can reach the (moving) slot, e.g. the formation outruns it."""


def intercept_time(r0: np.ndarray, v_f: np.ndarray, v_max: float) -> np.ndarray:
    """Smallest t > 0 with |r0 + v_f t| = v_max t (s), elementwise over (..., 2); inf if none.

    ``r0`` (..., 2) is the slot's position relative to the UAV (m) at t = 0, ``v_f`` (2,)
    the slot's velocity (m/s). When ``|v_f| < v_max`` a root always exists; when the
    formation is as fast or faster, only slots it moves towards the UAV can be caught.
    """
    r0 = np.asarray(r0, dtype=float)
    v_f = np.asarray(v_f, dtype=float)
    a = float(v_f @ v_f) - v_max * v_max
    b = 2.0 * (r0 @ v_f)
    c = np.einsum("...k,...k->...", r0, r0)
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = b * b - 4.0 * a * c
        root = np.sqrt(np.maximum(disc, 0.0))
        if abs(a) < 1e-12:
            candidates = np.stack([np.where(b < 0, -c / b, np.inf)] * 2)
        else:
            candidates = np.stack([(-b - root) / (2 * a), (-b + root) / (2 * a)])
    candidates = np.where((candidates > 0) & np.isfinite(candidates) & (disc >= 0),
                          candidates, np.inf)
    return np.where(c == 0.0, 0.0, candidates.min(axis=0))


@dataclass(frozen=True)
class RepairPlan:
    """A straight constant-velocity flight to a moving slot with a parabolic leap.

    ``start`` (3,) world position (m) at ``t_start`` (s; z is the nominal altitude the leap
    starts and ends at), ``velocity`` (2,) horizontal (m/s), ``duration`` t_b (s),
    ``leap_height`` h (m), ``slot_velocity`` (2,) the formation velocity the slot keeps after
    the arrival. ``uav`` and ``slot`` are 0-based indices.
    """

    uav: int
    slot: int
    t_start: float
    duration: float
    start: tuple[float, float, float]
    velocity: tuple[float, float]
    slot_velocity: tuple[float, float]
    leap_height: float

    @property
    def heading(self) -> float:
        """Flight heading theta_m (rad, from +x)."""
        return float(np.arctan2(self.velocity[1], self.velocity[0]))

    @property
    def leap_coefficients(self) -> tuple[float, float, float]:
        """(a, b, c) of z_d(tau) = -a tau^2 + b tau + c, tau = t - t_start (eq. 16)."""
        if self.duration <= 0:
            return 0.0, 0.0, float(self.start[2])
        b = 4.0 * self.leap_height / self.duration
        return b / self.duration, b, float(self.start[2])

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired position, velocity, acceleration (3,) each at time t (s).

        Before ``t_start`` the UAV is held at the start; after the arrival the reference
        rides with the slot at the formation velocity and the nominal altitude.
        """
        tau = min(max(t - self.t_start, 0.0), self.duration)
        after = max(t - self.t_start - self.duration, 0.0)
        a, b, c = self.leap_coefficients
        start, v, vf = np.asarray(self.start), np.asarray(self.velocity), np.asarray(
            self.slot_velocity)
        pos = np.empty(3)
        pos[:2] = start[:2] + v * tau + vf * after
        pos[2] = c + b * tau - a * tau * tau
        vel, acc = np.zeros(3), np.zeros(3)
        if t - self.t_start < self.duration:
            vel[:2], vel[2], acc[2] = v, b - 2 * a * tau, -2 * a
        else:
            vel[:2] = vf
        return pos, vel, acc

    def to_dict(self) -> dict:
        """JSON-friendly description: t_b, heading, leap height and the eq. 33 polynomials."""
        a, b, c = self.leap_coefficients
        return {
            "uav": f"uav_{self.uav + 1}",
            "slot": self.slot + 1,
            "t_start": self.t_start,
            "t_b": self.duration,
            "heading_rad": self.heading,
            "heading_deg": float(np.degrees(self.heading)),
            "speed": float(np.hypot(*self.velocity)),
            "leap_height": self.leap_height,
            "xd": [float(self.velocity[0]), float(self.start[0])],
            "yd": [float(self.velocity[1]), float(self.start[1])],
            "zd": [-a, b, c],
            "polynomials": (f"xd = {self.velocity[0]:.4g} t + {self.start[0]:.4g}; "
                            f"yd = {self.velocity[1]:.4g} t + {self.start[1]:.4g}; "
                            f"zd = {-a:.4g} t^2 + {b:.5g} t + {c:.5g}"),
        }


def plan_repair(uav: int, slot: int, t_start: float, uav_position: np.ndarray,
                slot_position: np.ndarray, slot_velocity: np.ndarray, v_max: float,
                leap_height: float, duration: float | None = None,
                max_climb_rate: float | None = None) -> RepairPlan:
    """Plan the eq. 15-16 flight of ``uav`` to ``slot`` (positions (3,) world, m, at t_start).

    With ``duration=None`` the flight is the minimum-time intercept at ``v_max`` (t_b);
    a longer ``duration`` flies slower on a straight line to arrive exactly then. The leap
    starts and ends at the slot's altitude; with ``max_climb_rate`` (m/s) its height is
    capped so the initial climb rate ``4 h / t_b`` stays within it (short flights get low
    leaps). Raises NoInterceptError when no intercept exists.
    """
    r0 = np.asarray(slot_position[:2], float) - np.asarray(uav_position[:2], float)
    vf = np.asarray(slot_velocity, float)
    t_b = float(intercept_time(r0, vf, v_max))
    if not np.isfinite(t_b):
        raise NoInterceptError(
            f"uav_{uav + 1} cannot reach slot {slot + 1}: the slot moves at "
            f"{np.hypot(*vf):.2f} m/s and the UAV flies at most {v_max:.2f} m/s")
    if duration is not None:
        if duration < t_b - 1e-9:
            raise ValueError(f"duration {duration:.3f} s is below the minimum time "
                             f"{t_b:.3f} s at v_max")
        t_b = float(duration)
    velocity = (r0 + vf * t_b) / t_b if t_b > 0 else vf
    if max_climb_rate is not None:
        leap_height = min(leap_height, max_climb_rate * t_b / 4.0)
    start = (float(uav_position[0]), float(uav_position[1]), float(slot_position[2]))
    return RepairPlan(uav=int(uav), slot=int(slot), t_start=float(t_start), duration=t_b,
                      start=start, velocity=(float(velocity[0]), float(velocity[1])),
                      slot_velocity=(float(vf[0]), float(vf[1])),
                      leap_height=float(leap_height))


def bottleneck_assignment(cost: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Assign every column (hole) a distinct row (UAV) minimising the largest cost, then the sum.

    ``cost`` (R, C) with R >= C, inf where an edge is impossible. Returns (rows, cols).
    Raises NoInterceptError when no complete assignment exists.
    """
    cost = np.asarray(cost, dtype=float)
    n_rows, n_cols = cost.shape
    if n_cols == 0:
        return np.zeros(0, int), np.zeros(0, int)
    if n_rows < n_cols:
        raise NoInterceptError(f"{n_cols} holes but only {n_rows} candidate UAVs")
    levels = np.unique(cost[np.isfinite(cost)])

    def feasible(limit: float) -> bool:
        allowed = np.where(cost <= limit, 0.0, 1.0)
        rows, cols = linear_sum_assignment(allowed)
        return bool(allowed[rows, cols].sum() == 0)

    if levels.size == 0 or not feasible(levels[-1]):
        raise NoInterceptError("no assignment reaches every hole")
    lo, hi = 0, levels.size - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if feasible(levels[mid]):
            hi = mid
        else:
            lo = mid + 1
    big = 1e9 + levels.max() * cost.size
    capped = np.where(cost <= levels[lo], cost, big)
    rows, cols = linear_sum_assignment(capped)
    order = np.argsort(cols)
    return rows[order], cols[order]


def assign_repairs(uavs: np.ndarray, uav_positions: np.ndarray, slots: np.ndarray,
                   slot_positions: np.ndarray, slot_velocity: np.ndarray, t_start: float,
                   v_max: float, leap_height: float, leap_step: float,
                   max_climb_rate: float | None = None) -> list[RepairPlan]:
    """Plans for several holes at once minimising the longest repair time (eq. 15 per pair).

    ``uavs`` (R,) candidate indices with positions (R, 3); ``slots`` (C,) holes with world
    positions (C, 3). With fewer candidates than holes, every candidate gets a hole (the
    set of holes repaired now is chosen to minimise the longest repair time). Leap heights
    are distinct: ``leap_height + k * leap_step`` for the k-th shortest flight (capped by
    ``max_climb_rate``, see :func:`plan_repair`). Raises NoInterceptError if some hole
    cannot be reached.
    """
    uavs, slots = np.asarray(uavs, int), np.asarray(slots, int)
    r0 = slot_positions[None, :, :2] - uav_positions[:, None, :2]
    times = intercept_time(r0, slot_velocity, v_max)
    if len(uavs) >= len(slots):
        rows, cols = bottleneck_assignment(times)
    else:
        cols, rows = bottleneck_assignment(times.T)
    order = np.argsort(times[rows, cols], kind="stable")
    return [plan_repair(uavs[rows[i]], slots[cols[i]], t_start, uav_positions[rows[i]],
                        slot_positions[cols[i]], slot_velocity, v_max,
                        leap_height + rank * leap_step, max_climb_rate=max_climb_rate)
            for rank, i in enumerate(order)]
