"""Running policies on scenarios and summarising episodes (used by the CLIs and tests).

A *policy* here is any object with ``reset()`` and ``act(env) -> {agent: action}`` that
uses only the env's public interface; :class:`swarm_env.policies.CCCPolicy` is one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import swarm_env
from swarm_env.control.repair import intercept_time
from swarm_env.scenarios import get_scenario


@dataclass
class Trace:
    """Per-step history of one episode (T steps, N UAVs), world frame, SI units."""

    time: list = field(default_factory=list)
    position: list = field(default_factory=list)  # (N, 3) per step
    velocity: list = field(default_factory=list)
    attitude: list = field(default_factory=list)
    alive: list = field(default_factory=list)
    slot: list = field(default_factory=list)
    origin: list = field(default_factory=list)
    coverage: list = field(default_factory=list)
    holes: list = field(default_factory=list)
    min_distance: list = field(default_factory=list)
    formation_error_pct: list = field(default_factory=list)
    connected: list = field(default_factory=list)

    def record(self, env) -> None:
        """Append the env's current step (from its public geometry view)."""
        g = env.unwrapped.geometry
        self.time.append(float(g.time))
        self.position.append(g.pos.copy())
        self.velocity.append(g.vel.copy())
        self.attitude.append(g.att.copy())
        self.alive.append(g.alive.copy())
        self.slot.append(g.slot_of.copy())
        self.origin.append(g.origin.copy())
        self.coverage.append(float(g.coverage))
        self.holes.append(int(g.holes.sum()))
        self.min_distance.append(float(g.min_distance))
        self.formation_error_pct.append(float(g.formation_error_pct))
        self.connected.append(bool(g.connected))

    def arrays(self) -> dict[str, np.ndarray]:
        """Every field stacked into an array with a leading time axis."""
        return {k: np.asarray(v) for k, v in vars(self).items()}


@dataclass
class EpisodeResult:
    """Outcome of one episode: the env's episode metrics, the trace, the policy's plans."""

    scenario: str
    seed: int
    metrics: dict
    trace: Trace | None
    plans: list = field(default_factory=list)  # RepairPlan objects, in planning order
    events: list = field(default_factory=list)
    env_kwargs: dict = field(default_factory=dict)


def run_episode(policy, scenario: str, seed: int, record: bool = False,
                **overrides) -> EpisodeResult:
    """Run ``policy`` for one episode of ``scenario`` with ``seed`` and return the result."""
    kwargs = get_scenario(scenario).env_kwargs(seed, **overrides)
    env = swarm_env.parallel_env(**kwargs)
    env.reset(seed=seed)
    policy.reset()
    trace = Trace() if record else None
    if trace is not None:
        trace.record(env)
    while env.agents:
        env.step(policy.act(env))
        if trace is not None:
            trace.record(env)
    plans = list(getattr(policy, "history", []))
    return EpisodeResult(scenario, seed, env.episode_metrics(), trace, plans,
                         list(getattr(policy, "events", [])), kwargs)


def first_time_staying_below(times: np.ndarray, values: np.ndarray, limit: float,
                             until: float | None = None) -> float:
    """First time after which ``values`` stay <= ``limit`` (up to ``until``); nan if never."""
    times, values = np.asarray(times), np.asarray(values)
    keep = times <= (np.inf if until is None else until)
    t, v = times[keep], values[keep]
    above = np.flatnonzero(v > limit)
    if above.size == 0:
        return float(t[0]) if t.size else float("nan")
    if above[-1] == t.size - 1:
        return float("nan")
    return float(t[above[-1] + 1])


def fill_time_bound(r0: np.ndarray, v_f: np.ndarray, v_max: float, radius: float) -> float:
    """Earliest time (s) a UAV at v_max can be within ``radius`` of a slot moving at v_f.

    Solves ``|r0 + v_f t| = v_max t + radius``: the physics limit on a hole's fill time
    under the env's hole definition (t_b itself is the ``radius = 0`` case).
    """
    r0, v_f = np.asarray(r0, float), np.asarray(v_f, float)
    dist = np.linalg.norm(r0)
    if dist <= radius:
        return 0.0
    # |r0 + v_f t| - v_max t decreases monotonically when |v_f| < v_max: bisect on [0, t_b]
    lo, hi = 0.0, float(intercept_time(r0, v_f, v_max))
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if np.linalg.norm(r0 + v_f * mid) <= v_max * mid + radius:
            hi = mid
        else:
            lo = mid
    return hi


def strike_summary(result: EpisodeResult) -> dict:
    """Post-strike numbers of an episode: hole-seconds after the first strike, repairs."""
    tr = result.trace.arrays() if result.trace is not None else None
    strikes = result.metrics["strikes"]
    out = {"strikes": strikes, "hole_seconds": result.metrics["hole_seconds"]}
    if tr is not None and strikes:
        t0 = strikes[0]["time"]
        dt = np.diff(tr["time"], prepend=tr["time"][0])
        after = tr["time"] > t0
        out["hole_seconds_after_strike"] = float(np.sum(tr["holes"][after] * dt[after]))
        out["min_distance_after_strike"] = float(np.min(tr["min_distance"][tr["time"] >= t0]))
        out["max_attitude_after_strike"] = float(np.max(np.abs(
            np.where(tr["alive"][after][..., None], tr["attitude"][after], 0.0))))
        out["max_tracking_error"] = tracking_errors(result)
    return out


def tracking_errors(result: EpisodeResult) -> list[dict]:
    """Largest horizontal and vertical distance (m) of each repair UAV from its plan in flight."""
    tr = result.trace.arrays()
    out = []
    for plan in result.plans:
        flying = (tr["time"] >= plan.t_start) & (tr["time"] <= plan.t_start + plan.duration)
        flying &= tr["alive"][:, plan.uav]
        if not flying.any():
            continue
        ref = np.array([plan.reference(t)[0] for t in tr["time"][flying]])
        err = tr["position"][flying, plan.uav] - ref
        out.append({"uav": f"uav_{plan.uav + 1}", "slot": plan.slot + 1,
                    "horizontal": float(np.max(np.hypot(err[:, 0], err[:, 1]))),
                    "vertical": float(np.max(np.abs(err[:, 2])))})
    return out


def mean_ci(values) -> tuple[float, float, float]:
    """Mean and 95% Student-t interval (low, high) of finite values; nans when empty."""
    from scipy import stats

    x = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if x.size == 0:
        return float("nan"), float("nan"), float("nan")
    m = float(x.mean())
    if x.size == 1:
        return m, m, m
    half = float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size))
    return m, m - half, m + half


SUMMARY_KEYS = ("hole_seconds", "reconfiguration_time_mean", "unrestored_strikes",
                "min_distance", "collision_events", "coverage_mean", "coverage_final",
                "formation_error_pct", "energy")


def summarize(results: list[EpisodeResult]) -> dict[str, dict[str, float]]:
    """Mean and 95% interval of the main episode metrics over several episodes."""
    out = {}
    for key in SUMMARY_KEYS:
        m, lo, hi = mean_ci([r.metrics[key] for r in results])
        out[key] = {"mean": m, "ci_low": lo, "ci_high": hi}
    return out
