"""Analysis of recorded episodes: post-strike numbers, repair tracking, convergence times.

Episodes come from the one episode loop of :mod:`swarm_env.evaluation.runner`; their
summaries (mean and interval) from :mod:`swarm_env.evaluation.stats`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from swarm_env.control.repair import intercept_time
from swarm_env.evaluation import stats
from swarm_env.evaluation.runner import EpisodeResult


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
    """Post-strike numbers of an episode: hole-seconds after the first strike (the env's
    episode metric) and, from a recorded trace, minimum distance, attitude and repair
    tracking after it."""
    tr = result.trace.arrays() if result.trace is not None else None
    strikes = result.metrics["strikes"]
    out = {"strikes": strikes, "hole_seconds": result.metrics["hole_seconds"],
           "hole_seconds_after_strike": result.metrics["hole_seconds_after_strike"]}
    if tr is not None and strikes:
        t0 = strikes[0]["time"]
        after = tr["time"] > t0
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


SUMMARY_KEYS = ("hole_seconds", "hole_seconds_after_strike", "reconfiguration_time_mean",
                "unrestored_strikes", "min_distance", "collision_events", "coverage_mean",
                "coverage_final", "formation_error_pct", "energy")


def summarize_episodes(episodes: Iterable[EpisodeResult | Mapping],
                       keys: Iterable[str] = SUMMARY_KEYS) -> dict[str, dict]:
    """:func:`swarm_env.evaluation.stats.estimate` of each episode metric in ``keys`` over
    ``episodes`` (:class:`EpisodeResult` or the env's episode-metrics dicts)."""
    return stats.summarize([getattr(e, "metrics", e) for e in episodes], keys)
