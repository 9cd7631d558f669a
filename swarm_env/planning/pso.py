"""Particle swarm optimisation of eq. 34 with the paper's settings (Section IV).

Paper: 100 particles, 200 iterations, inertia weight 0.84, learning factor 2.03. The paper
gives no parametrisation, so ours is:

- **Decision vector** ``[T, c_1, ..., c_M]`` (1 + 3 M numbers): the common reconfiguration
  time T (s) and, per mover, the offset c_i (m, 3-D) of the control point of a quadratic
  Bezier path from its start a_i to its goal b_i, ``q_i = (a_i + b_i) / 2 + c_i``.
- **Trajectory**: every mover runs along its Bezier curve with the smoothstep time law
  ``s = 3 sigma^2 - 2 sigma^3``, ``sigma = t / T``, so it starts and stops at rest in the
  formation frame and reaches its goal exactly at T (eq. 34's h_i = 0 by construction).
- **Penalty method**: cost = T + ``penalty`` x (summed positive violations of the speed,
  per-axis acceleration, safety and communication constraints at ``samples`` times, per
  sample); a feasible particle costs exactly T. The speed and acceleration bounds are
  tightened by ``tightening`` (1%) in the penalty so the optimum, which rides on them,
  still holds between the samples.
- **Search box**: T in [0.5, 3] x the straight-line time, |c_i| <= ``detour`` per axis.
  With inertia 0.84 and c1 = c2 = 2.03 the plain PSO update is not convergent (the usual
  stability bound is c1 + c2 < 2 (1 + w) = 3.68 < 4.06), so velocities are clamped to
  ``velocity_clamp`` of each variable's range, as is standard for these settings, and
  positions are clipped to the box. Particles start uniformly in the box, from ``seed``.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from swarm_env.planning.problem import (
    PlanResult,
    ReconfigurationProblem,
    finish,
    violations,
)
from swarm_env.planning.straight import straight_line_duration
from swarm_env.planning.trajectory import FrameTrajectories
from swarm_env.validation import PlainFields, check_int, check_real, check_vector, fail


@dataclass(frozen=True)
class PSOSettings(PlainFields):
    """PSO hyper-parameters (paper values first) and our parametrisation's knobs."""

    particles: int = 100
    iterations: int = 200
    inertia: float = 0.84
    learning: float = 2.03  # c1 = c2
    velocity_clamp: float = 0.2  # fraction of each variable's range per iteration
    detour: float = 10.0  # m, bound on each Bezier control offset per axis
    duration_range: tuple[float, float] = (0.5, 3.0)  # x the straight-line time
    samples: int = 24  # time samples for the penalty
    knots: int = 17  # Hermite knots of the returned trajectories
    penalty: float = 1000.0  # cost (s) per unit of violation per sample
    tightening: float = 0.01  # bounds shrunk by this fraction in the penalty (sampling error)
    seed: int = 0

    def validate(self) -> PSOSettings:
        """Check every field; return self."""
        owner = "PSOSettings"
        for name in ("particles", "iterations", "samples", "knots"):
            check_int(owner, name, getattr(self, name), low=2)
        check_real(owner, "tightening", self.tightening, low=0.0, high=0.5, high_open=True)
        for name in ("inertia", "learning", "velocity_clamp", "detour", "penalty"):
            check_real(owner, name, getattr(self, name), low=0, low_open=True)
        lo, hi = check_vector(owner, "duration_range", self.duration_range, 2,
                              labels="low, high", low=0, low_open=True)
        if not lo < hi:
            fail(owner, "duration_range", "(low, high) with 0 < low < high",
                 self.duration_range)
        check_int(owner, "seed", self.seed, low=0)
        return self


def particle_swarm(cost: Callable[[np.ndarray], np.ndarray], lower: np.ndarray,
                   upper: np.ndarray, settings: PSOSettings,
                   rng: np.random.Generator) -> tuple[np.ndarray, float, np.ndarray]:
    """Minimise a batched ``cost`` ((P, D) -> (P,)) over the box [lower, upper] (D,).

    Global-best PSO with inertia ``w`` and learning factors ``c1 = c2``, velocity clamping
    and position clipping (module docstring). Returns the best point (D,), its cost and the
    best cost after every iteration (iterations,).
    """
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    if lower.shape != upper.shape or lower.ndim != 1 or np.any(upper <= lower):
        raise ValueError("particle_swarm needs 1-D bounds with upper > lower")
    s = settings
    dim = lower.size
    span = upper - lower
    vmax = s.velocity_clamp * span
    x = lower + rng.random((s.particles, dim)) * span
    v = rng.uniform(-1.0, 1.0, (s.particles, dim)) * vmax
    f = cost(x)
    best_x, best_f = x.copy(), f.copy()
    g = int(np.argmin(best_f))
    history = np.empty(s.iterations)
    for it in range(s.iterations):
        r1 = rng.random((s.particles, dim))
        r2 = rng.random((s.particles, dim))
        v = (s.inertia * v + s.learning * r1 * (best_x - x)
             + s.learning * r2 * (best_x[g] - x))
        v = np.clip(v, -vmax, vmax)
        x = np.clip(x + v, lower, upper)
        f = cost(x)
        better = f < best_f
        best_x[better], best_f[better] = x[better], f[better]
        g = int(np.argmin(best_f))
        history[it] = best_f[g]
    return best_x[g].copy(), float(best_f[g]), history


def bezier_states(starts: np.ndarray, goals: np.ndarray, controls: np.ndarray,
                  duration: np.ndarray, sigma: np.ndarray):
    """Frame position, velocity, acceleration (..., S, M, 3) on smoothstep-timed Bezier paths.

    ``starts``, ``goals`` (M, 3) m; ``controls`` (..., M, 3) control points (m);
    ``duration`` (...,) T (s); ``sigma`` (S,) normalised times t / T in [0, 1].
    """
    T = np.asarray(duration, dtype=float)[..., None, None, None]
    sg = np.asarray(sigma, dtype=float)[:, None, None]
    s = 3 * sg ** 2 - 2 * sg ** 3
    s_dot = 6 * sg * (1 - sg) / T
    s_ddot = (6 - 12 * sg) / (T * T)
    a, b = starts, goals
    q = np.asarray(controls, dtype=float)[..., None, :, :]
    pos = (1 - s) ** 2 * a + 2 * s * (1 - s) * q + s ** 2 * b
    d1 = 2 * (1 - s) * (q - a) + 2 * s * (b - q)
    d2 = 2 * (a - 2 * q + b)
    return pos, d1 * s_dot, d2 * s_dot ** 2 + d1 * s_ddot


def plan_pso(problem: ReconfigurationProblem, settings: PSOSettings | None = None) -> PlanResult:
    """Minimum-time trajectories for the movers by PSO on eq. 34 (module docstring)."""
    started = time.perf_counter()
    s = (settings or PSOSettings()).validate()
    p = problem
    m = p.count
    base = straight_line_duration(p)
    lower = np.concatenate([[s.duration_range[0] * base], np.full(3 * m, -s.detour)])
    upper = np.concatenate([[s.duration_range[1] * base], np.full(3 * m, s.detour)])
    midpoints = 0.5 * (p.starts + p.goals)
    sigma = np.linspace(0.0, 1.0, s.samples)
    tight = dataclasses.replace(p, v_max=p.v_max * (1 - s.tightening),
                                a_max=p.a_max * (1 - s.tightening))

    def cost(x: np.ndarray) -> np.ndarray:
        controls = midpoints + x[:, 1:].reshape(-1, m, 3)
        states = bezier_states(p.starts, p.goals, controls, x[:, 0], sigma)
        total = sum(violations(tight, *states).values())
        return x[:, 0] + s.penalty * total / s.samples

    rng = np.random.default_rng(s.seed)
    best, best_cost, history = particle_swarm(cost, lower, upper, s, rng)
    duration = float(best[0])
    controls = midpoints + best[1:].reshape(m, 3)
    knots_sigma = np.linspace(0.0, 1.0, s.knots)
    pos, vel, _ = bezier_states(p.starts, p.goals, controls, duration, knots_sigma)
    times = np.tile(knots_sigma * duration, (m, 1))
    trajectories = FrameTrajectories(times, np.swapaxes(pos, 0, 1), np.swapaxes(vel, 0, 1))
    return finish(p, trajectories, "pso", started, cost=best_cost,
                  straight_line_duration=base, evaluations=s.particles * (s.iterations + 1),
                  dimensions=int(lower.size), converged_cost=[float(history[k]) for k in (
                      0, s.iterations // 2, s.iterations - 1)])
