"""Direct-collocation minimum-time solve of eq. 34 with scipy, standing in for GPOPS.

GPOPS (the paper's tool) is a MATLAB pseudo-spectral solver; ours is trapezoidal direct
collocation on K uniform nodes, solved by ``scipy.optimize.minimize``:

- **Variables**: T and, per mover and node, position p_k, velocity v_k (frame, at rest and
  on start/goal at the first and last node, so those are not variables) and acceleration
  u_k, with eq. 34's box bound ``|u_j| <= a_max`` as variable bounds.
- **Equality constraints** (the dynamics x' = v, v' = u), ``h = T / (K - 1)``:
  ``p_(k+1) - p_k = h (v_k + v_(k+1)) / 2`` and ``v_(k+1) - v_k = h (u_k + u_(k+1)) / 2``.
- **Inequality constraints** at the interior nodes: world speed
  ``v_max^2 - |v_f + v_k|^2 >= 0``; safety ``|p_i - p_j|^2 - D_safe^2 >= 0`` for the pairs
  of movers, and of a mover and a UAV that stays, whose paths come within
  ``neighbourhood`` metres (straight paths first, then the solution's paths in further
  rounds of constraint generation; farther pairs are left out to keep the problem small);
  radio ``D_comm^2 - |p_i - p_partner|^2 >= 0`` with each mover's nearest other UAV at
  that node in the previous solution as its partner (a smooth, conservative stand-in for
  "within D_comm of some UAV", re-chosen every round).
- **Objective** T; analytic sparse Jacobians; warm start from the synchronised straight
  lines (:mod:`swarm_env.planning.straight`), as GPOPS also needs a guess.

The solver is ``SLSQP`` (dense; fine up to a few hundred variables) or ``trust-constr``
(sparse Jacobians, quasi-Newton Hessians). A wall-time limit stops the solve and keeps the
last iterate; the returned trajectories are the cubic Hermite splines through the nodes'
(p, v), checked densely by :func:`swarm_env.planning.problem.check_plan`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.optimize import Bounds, NonlinearConstraint, minimize

from swarm_env.planning.problem import (
    CONSTRAINT_TOLERANCE,
    PlanResult,
    ReconfigurationProblem,
    check_plan,
    finish,
)
from swarm_env.planning.straight import straight_line_duration
from swarm_env.planning.trajectory import FrameTrajectories
from swarm_env.validation import PlainFields, check_choice, check_int, check_real

METHODS = ("SLSQP", "trust-constr")


@dataclass(frozen=True)
class CollocationSettings(PlainFields):
    """Collocation grid, solver and budget."""

    nodes: int = 10
    method: str = "trust-constr"
    max_iterations: int = 200
    tolerance: float = 1e-4
    time_limit: float = 60.0  # s of solver wall time, then the last iterate is used
    neighbourhood: float = 12.0  # m, pairs whose paths stay farther are left out
    rounds: int = 4  # constraint-generation rounds (see plan_collocation)
    max_variables: int = 20_000  # refuse bigger problems (memory) with a clear error

    def validate(self) -> CollocationSettings:
        """Check every field; return self."""
        owner = "CollocationSettings"
        check_int(owner, "nodes", self.nodes, low=3)
        check_choice(owner, "method", self.method, METHODS)
        for name in ("max_iterations", "max_variables", "rounds"):
            check_int(owner, name, getattr(self, name), low=1)
        for name in ("tolerance", "time_limit", "neighbourhood"):
            check_real(owner, name, getattr(self, name), low=0, low_open=True)
        return self


def segment_distance(a0: np.ndarray, a1: np.ndarray, b0: np.ndarray,
                     b1: np.ndarray) -> np.ndarray:
    """Smallest distance (m) between segments a0-a1 and b0-b1, batched over (..., 3).

    Sampled at 21 points per segment (exact enough for pruning constraint pairs).
    """
    s = np.linspace(0.0, 1.0, 21)[:, None]
    pa = a0[..., None, :] + s * (a1 - a0)[..., None, :]  # (..., 21, 3)
    pb = b0[..., None, :] + s * (b1 - b0)[..., None, :]
    d = np.linalg.norm(pa[..., :, None, :] - pb[..., None, :, :], axis=-1)
    return d.min(axis=(-1, -2))


def straight_path_pairs(problem: ReconfigurationProblem, reach: float):
    """Mover pairs (i, j) and mover-obstacle pairs (i, o) whose straight paths come within
    ``reach`` metres: ``((i, j), (i, o))`` index arrays."""
    a, b = problem.starts, problem.goals
    ii, jj = np.triu_indices(problem.count, 1)
    close = segment_distance(a[ii], b[ii], a[jj], b[jj]) < reach
    mi, oi = np.meshgrid(np.arange(problem.count), np.arange(problem.obstacles.shape[0]),
                         indexing="ij")
    mi, oi = mi.reshape(-1), oi.reshape(-1)
    o = problem.obstacles[oi]
    near = segment_distance(a[mi], b[mi], o, o) < reach
    return (ii[close], jj[close]), (mi[near], oi[near])


def close_pairs(problem: ReconfigurationProblem, trajectories: FrameTrajectories,
                reach: float, samples: int = 121):
    """Pairs like :func:`straight_path_pairs` whose planned trajectories come within ``reach``."""
    _, pos, _, _ = trajectories.sample(samples)
    m = problem.count
    ii, jj = np.triu_indices(m, 1)
    d = np.linalg.norm(pos[:, ii] - pos[:, jj], axis=-1).min(axis=0) if ii.size else \
        np.zeros(0)
    near_pairs = d < reach
    do = np.linalg.norm(pos[:, :, None, :] - problem.obstacles, axis=-1).min(axis=0)
    mi, oi = np.nonzero(do < reach)
    return (ii[near_pairs], jj[near_pairs]), (mi, oi)


def radio_partners(problem: ReconfigurationProblem, positions: np.ndarray) -> np.ndarray | None:
    """Nearest other UAV of every mover at every interior node, (M, K-2) int.

    ``positions`` (M, K, 3) are the movers' node positions. A value >= 0 is a mover, a
    value < 0 the obstacle ``-1 - value``. None when a mover has nobody to talk to.
    """
    inner = positions[:, 1:-1]  # (M, K-2, 3)
    m = problem.count
    if m == 1 and problem.obstacles.shape[0] == 0:
        return None
    dm = np.linalg.norm(inner[:, None] - inner[None, :], axis=-1)  # (M, M, K-2)
    dm[np.arange(m), np.arange(m)] = np.inf
    do = np.linalg.norm(inner[:, :, None, :] - problem.obstacles, axis=-1)  # (M, K-2, O)
    best_m = dm.argmin(axis=1)  # (M, K-2)
    dist_m = np.take_along_axis(dm, best_m[:, None], axis=1)[:, 0]
    if do.shape[-1] == 0:
        return best_m
    best_o = do.argmin(axis=-1)
    return np.where(dist_m <= do.min(axis=-1), best_m, -1 - best_o)


def _merge(first, second):
    """Union of two ((i, j), (i, o)) pair sets."""
    out = []
    for (a0, a1), (b0, b1) in zip(first, second):
        both = np.unique(np.stack([np.concatenate([a0, b0]), np.concatenate([a1, b1])]),
                         axis=1)
        out.append((both[0].astype(int), both[1].astype(int)))
    return tuple(out)


class _Transcription:
    """Index bookkeeping, constraint values and sparse Jacobians of one problem."""

    def __init__(self, problem: ReconfigurationProblem, settings: CollocationSettings,
                 pairs: tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
                 partners: np.ndarray | None = None, margin: float = 0.0):
        p, K = problem, settings.nodes
        M = p.count
        self.problem, self.K, self.M = p, K, M
        self.interior = K - 2
        n_state = M * self.interior * 3
        self.n = 1 + 2 * n_state + M * K * 3
        if self.n > settings.max_variables:
            raise ValueError(f"collocation problem has {self.n} variables (M = {M} movers, "
                             f"K = {K} nodes), above max_variables = {settings.max_variables}")
        # z = [T, P_free, V_free, U]; y = [P, V, U] (M, K, 3) each, y = S z_rest + y_fixed
        full = M * K * 3
        idx = np.arange(full).reshape(M, K, 3)
        free = idx[:, 1:-1].reshape(-1)
        rows = np.concatenate([free, full + free, 2 * full + np.arange(full)])
        cols = np.arange(rows.size)
        self.S = sparse.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(3 * full,
                                                                             self.n - 1))
        y_fixed = np.zeros((3, M, K, 3))
        y_fixed[0, :, 0], y_fixed[0, :, -1] = p.starts, p.goals
        self.y_fixed = y_fixed.reshape(-1)
        # defects = D1 y - h D2 y over (M, K-1, 3) for positions then velocities
        eye = sparse.identity(full, format="csr")
        nxt = idx[:, 1:].reshape(-1)
        cur = idx[:, :-1].reshape(-1)
        diff = (eye[nxt] - eye[cur]).tocsr()
        avg = 0.5 * (eye[nxt] + eye[cur]).tocsr()
        zero = sparse.csr_matrix(diff.shape)
        self.D1 = sparse.bmat([[diff, zero, zero], [zero, diff, zero]], format="csr")
        self.D2 = sparse.bmat([[zero, avg, zero], [zero, zero, avg]], format="csr")
        self.D1S = (self.D1 @ self.S).tocsr()
        self.D2S = (self.D2 @ self.S).tocsr()
        (ii, jj), (mi, oi) = pairs
        self.mover_pairs, self.obstacle_pairs = int(ii.size), int(mi.size)
        k = np.arange(1, K - 1)
        self.speed_cols = self._columns(1, np.arange(M)[:, None], k[None, :])
        # distance rows sign (|p_a - p_b|^2 - bound) >= 0, p_b a mover (has_b) or a point
        d_safe = (p.safe_distance + margin) ** 2
        a = [self._columns(0, ii[:, None], k[None, :]), self._columns(0, mi[:, None], k)]
        b = [self._columns(0, jj[:, None], k[None, :]), np.zeros((mi.size * (K - 2), 3), int)]
        has_b = [np.ones(len(a[0]), bool), np.zeros(len(a[1]), bool)]
        point = [np.zeros((len(a[0]), 3)), np.repeat(p.obstacles[oi], K - 2, axis=0)]
        sign = [np.ones(len(a[0])), np.ones(len(a[1]))]
        bound = [np.full(len(a[0]), d_safe), np.full(len(a[1]), d_safe)]
        if partners is not None:  # radio: (M, K-2) partner, >= 0 a mover, < 0 obstacle -1-p
            m_grid, k_grid = np.meshgrid(np.arange(M), k, indexing="ij")
            mover = partners >= 0
            a.append(self._columns(0, m_grid, k_grid))
            b.append(self._columns(0, np.where(mover, partners, 0), k_grid))
            has_b.append(mover.reshape(-1))
            obstacle = np.where(mover, 0, -1 - partners).reshape(-1)
            point.append(p.obstacles[obstacle] if p.obstacles.shape[0] else
                         np.zeros((obstacle.size, 3)))
            sign.append(-np.ones(m_grid.size))
            bound.append((p.comm_limits[m_grid] ** 2).reshape(-1))
        self.dist_a, self.dist_b = np.concatenate(a), np.concatenate(b)
        self.dist_has_b, self.dist_point = np.concatenate(has_b), np.concatenate(point)
        self.dist_sign, self.dist_bound = np.concatenate(sign), np.concatenate(bound)
        self.vf = np.zeros(3)
        self.vf[:2] = p.formation_velocity
        self.n_ineq = len(self.speed_cols) + len(self.dist_a)

    def _columns(self, block: int, m: np.ndarray, k: np.ndarray) -> np.ndarray:
        """z columns (rows, 3) of P (block 0) or V (block 1) for movers m at nodes k."""
        per_block = self.M * self.interior * 3
        first = 1 + block * per_block + (m * self.interior + (k - 1)) * 3
        return first.reshape(-1, 1) + np.arange(3)

    # --------------------------------------------------------------- packing
    def unpack(self, z: np.ndarray):
        """T and full P, V, U (M, K, 3) from a decision vector."""
        y = (self.S @ z[1:] + self.y_fixed).reshape(3, self.M, self.K, 3)
        return z[0], y[0], y[1], y[2]

    def pack(self, T: float, P: np.ndarray, V: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Decision vector from T and full P, V, U (fixed nodes are dropped)."""
        return np.concatenate([[T], P[:, 1:-1].reshape(-1), V[:, 1:-1].reshape(-1),
                               U.reshape(-1)])

    def bounds(self, T_guess: float) -> Bounds:
        """Variable bounds: T in [0.05, 10] x guess, |u| <= a_max, p and v free."""
        lo = np.full(self.n, -np.inf)
        hi = np.full(self.n, np.inf)
        lo[0], hi[0] = 0.05 * T_guess, 10.0 * T_guess
        n_u = self.M * self.K * 3
        lo[-n_u:], hi[-n_u:] = -self.problem.a_max, self.problem.a_max
        return Bounds(lo, hi)

    # ----------------------------------------------------------- constraints
    def defects(self, z):
        """Dynamics defects (2 M (K-1) 3,) and their sparse Jacobian."""
        h = z[0] / (self.K - 1)
        y = self.S @ z[1:] + self.y_fixed
        value = self.D1 @ y - h * (self.D2 @ y)
        d_T = -(self.D2 @ y) / (self.K - 1)
        jac = sparse.hstack([sparse.csr_matrix(d_T[:, None]), self.D1S - h * self.D2S],
                            format="csr")
        return value, jac

    def defects_hessian(self, z, weights):
        """Sum of weights x defect Hessians: only the T x (v, u) cross terms are non-zero."""
        g = -(self.D2S.T @ weights) / (self.K - 1)
        cols = np.arange(1, self.n)
        rows = np.zeros(self.n - 1, dtype=int)
        return sparse.csr_matrix((np.concatenate([g, g]), (np.concatenate([rows, cols]),
                                                           np.concatenate([cols, rows]))),
                                 shape=(self.n, self.n))

    def inequalities(self, z):
        """Speed and distance constraints (>= 0) at interior nodes and their sparse Jacobian.

        Rows: speed ``v_max^2 - |v_f + v|^2`` per mover and node, then safety
        ``|p_i - p_j|^2 - D_safe^2`` (mover pairs, then mover and obstacle), then radio
        ``D_comm^2 - |p_i - p_partner|^2`` per mover and node.
        """
        world = z[self.speed_cols] + self.vf
        other = np.where(self.dist_has_b[:, None], z[self.dist_b], self.dist_point)
        d = z[self.dist_a] - other
        sign = self.dist_sign
        value = np.concatenate([self.problem.v_max ** 2 - np.sum(world ** 2, axis=-1),
                                sign * (np.sum(d ** 2, axis=-1) - self.dist_bound)])
        n_s, n_d = len(world), len(d)
        r_d = np.repeat(n_s + np.arange(n_d), 3)
        has_b = np.repeat(self.dist_has_b, 3)
        grad = 2.0 * (sign[:, None] * d).reshape(-1)
        rows = np.concatenate([np.repeat(np.arange(n_s), 3), r_d, r_d[has_b]])
        cols = np.concatenate([self.speed_cols.reshape(-1), self.dist_a.reshape(-1),
                               self.dist_b.reshape(-1)[has_b]])
        data = np.concatenate([-2.0 * world.reshape(-1), grad, -grad[has_b]])
        jac = sparse.csr_matrix((data, (rows, cols)), shape=(value.size, self.n))
        return value, jac

    def inequalities_hessian(self, z, weights):
        """Sum of weights x inequality Hessians (constant: the constraints are quadratic)."""
        n_s = len(self.speed_cols)
        w_s = np.repeat(weights[:n_s], 3)
        w_d = np.repeat(2.0 * self.dist_sign * weights[n_s:], 3)
        has_b = np.repeat(self.dist_has_b, 3)
        s, a, b = (self.speed_cols.reshape(-1), self.dist_a.reshape(-1),
                   self.dist_b.reshape(-1)[has_b])
        wb = w_d[has_b]
        rows = np.concatenate([s, a, b, a[has_b], b])
        cols = np.concatenate([s, a, b, b, a[has_b]])
        data = np.concatenate([-2.0 * w_s, w_d, wb, -wb, -wb])
        return sparse.csr_matrix((data, (rows, cols)), shape=(self.n, self.n))

    def initial_guess(self, T: float) -> np.ndarray:
        """Decision vector of the synchronised smoothstep straight lines in time T."""
        sigma = np.linspace(0.0, 1.0, self.K)[None, :, None]
        delta = (self.problem.goals - self.problem.starts)[:, None, :]
        P = self.problem.starts[:, None, :] + delta * (3 * sigma ** 2 - 2 * sigma ** 3)
        V = delta * 6 * sigma * (1 - sigma) / T
        U = np.clip(delta * (6 - 12 * sigma) / T ** 2, -self.problem.a_max, self.problem.a_max)
        return self.pack(T, P, V, U)


def plan_collocation(problem: ReconfigurationProblem,
                     settings: CollocationSettings | None = None) -> PlanResult:
    """Minimum-time movers' trajectories by direct collocation of eq. 34 (module docstring).

    Safety constraints are generated in rounds: the first solve constrains the pairs whose
    straight paths come within ``neighbourhood``; while the last solution brought other
    pairs that close, broke radio range, or cut inside D_safe between nodes, a further
    round (up to ``rounds``) adds those pairs, re-picks the radio partners, widens the
    node safety distance by 1.5 x the cut, and re-solves from the last solution.
    """
    started = time.perf_counter()
    s = (settings or CollocationSettings()).validate()
    if problem.count == 0:
        raise ValueError("the problem has no movers")
    T0 = straight_line_duration(problem)
    pairs = straight_path_pairs(problem, s.neighbourhood)
    deadline = time.perf_counter() + s.time_limit
    tr = _Transcription(problem, s, pairs)
    z = z0 = tr.initial_guess(T0)
    partners = radio_partners(problem, tr.unpack(z)[1])
    margin = 0.0
    tr = _Transcription(problem, s, pairs, partners, margin)
    rounds, iterations, report = 0, 0, {}
    while True:
        rounds += 1
        z, report = _solve(tr, z, T0, s, deadline)
        iterations += report.pop("iterations")
        if not np.isfinite(z).all() or z[0] <= 0:
            z = z0
            report["message"] += "; non-finite iterate, kept the straight-line guess"
            break
        T, P, V, _ = tr.unpack(z)
        trajectories = FrameTrajectories(np.tile(np.linspace(0.0, T, tr.K), (tr.M, 1)), P, V)
        grown = _merge(pairs, close_pairs(problem, trajectories, s.neighbourhood))
        added = sum(len(g[0]) - len(p[0]) for g, p in zip(grown, pairs))
        worst = check_plan(problem, trajectories)[1]
        if added == 0 and worst["safety"] > CONSTRAINT_TOLERANCE:
            margin += 1.5 * worst["safety"]  # the path cuts inside D_safe between nodes
        clean = added == 0 and max(worst["safety"], worst["comm"]) <= CONSTRAINT_TOLERANCE
        if clean or rounds >= s.rounds or time.perf_counter() > deadline:
            break
        pairs, partners = grown, radio_partners(problem, P)
        tr = _Transcription(problem, s, pairs, partners, margin)
    T, P, V, _ = tr.unpack(z)
    times = np.tile(np.linspace(0.0, T, tr.K), (tr.M, 1))
    return finish(problem, FrameTrajectories(times, P, V), "collocation", started,
                  solver=s.method, **report, rounds=rounds, iterations=iterations,
                  variables=tr.n, equality_constraints=2 * tr.M * (tr.K - 1) * 3,
                  inequality_constraints=tr.n_ineq, mover_pairs=tr.mover_pairs,
                  obstacle_pairs=tr.obstacle_pairs, straight_line_duration=T0,
                  safety_margin=margin,
                  max_defect=float(np.abs(tr.defects(z)[0]).max()))


def _solve(tr: _Transcription, z0: np.ndarray, T0: float, s: CollocationSettings,
           deadline: float) -> tuple[np.ndarray, dict]:
    """One ``scipy.optimize.minimize`` run from z0; (solution, report)."""
    gradient = np.zeros(tr.n)
    gradient[0] = 1.0
    last = {"z": z0.copy(), "iterations": 0}

    def callback(intermediate_result):
        last["z"] = np.array(intermediate_result.x, dtype=float)
        last["iterations"] += 1
        if time.perf_counter() > deadline:
            raise StopIteration

    def objective(z):
        return float(z[0]), gradient

    if s.method == "SLSQP":
        constraints = [
            {"type": "eq", "fun": lambda z: tr.defects(z)[0],
             "jac": lambda z: tr.defects(z)[1].toarray()},
            {"type": "ineq", "fun": lambda z: tr.inequalities(z)[0],
             "jac": lambda z: tr.inequalities(z)[1].toarray()},
        ]
        options = {"maxiter": s.max_iterations, "ftol": s.tolerance}
        extra = {}
    else:
        constraints = [
            NonlinearConstraint(lambda z: tr.defects(z)[0], 0.0, 0.0,
                                jac=lambda z: tr.defects(z)[1], hess=tr.defects_hessian),
            NonlinearConstraint(lambda z: tr.inequalities(z)[0], 0.0, np.inf,
                                jac=lambda z: tr.inequalities(z)[1],
                                hess=tr.inequalities_hessian),
        ]
        options = {"maxiter": s.max_iterations, "gtol": s.tolerance, "xtol": s.tolerance,
                   "sparse_jacobian": True}
        extra = {"hess": lambda z: sparse.csr_matrix((tr.n, tr.n))}
    solve_start = time.perf_counter()
    try:
        res = minimize(objective, z0, jac=True, method=s.method, bounds=tr.bounds(T0),
                       constraints=constraints, options=options, callback=callback, **extra)
        z, status, message, success = res.x, int(res.status), str(res.message), bool(
            res.success)
    except StopIteration:  # scipy < 1.11 lets the callback's StopIteration escape
        z, status, message, success = last["z"], -1, "time limit", False
    solver_time = time.perf_counter() - solve_start
    if time.perf_counter() > deadline and not success:
        message = f"stopped at the {s.time_limit:.0f} s time limit ({message})"
    return z, {"success": success, "status": status, "message": message,
               "solver_time": solver_time, "iterations": last["iterations"]}
