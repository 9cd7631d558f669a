"""The paper's reported figures next to ours for one CCC episode of the ``paper`` scenario.

Every row says which interpretation we used and whether it reproduces; nothing here is
tuned to match the paper (docs/reproduction.md discusses each row).
"""

from __future__ import annotations

import numpy as np

from swarm_env.evaluation.metrics import (
    EpisodeResult,
    fill_time_bound,
    first_time_staying_below,
    tracking_errors,
)

# What the paper reports (Section IV, eq. 33, Fig. 5-13).
PAPER = {
    "min_distance": 1.843,  # m, Fig. 5 text
    "formation_error_pct": (0.6, 0.8),  # % of spacing, Fig. 9-10 text
    "eq33": {"xd": 4.628, "yd": 6.526, "zd_a": -0.3184, "zd_b": 5.0473, "zd_c": 100.0},
    "multi_hole_longest_repair": 18.0,  # s, "around 18 s" for several holes
}


def _row(quantity, paper, ours, interpretation, reproduces):
    return {"quantity": quantity, "paper": paper, "ours": ours,
            "interpretation": interpretation, "reproduces": reproduces}


def paper_comparison(result: EpisodeResult, velocity: tuple[float, float] = (4.0, 4.0),
                     altitude: float = 100.0, fill_radius: float = 0.5,
                     v_max: float = 8.0) -> list[dict]:
    """Rows comparing a recorded ``paper``-scenario CCC episode with the paper's figures."""
    tr = result.trace.arrays()
    t, alive = tr["time"], tr["alive"]
    strike = result.metrics["strikes"][0]["time"] if result.metrics["strikes"] else t[-1]
    before = t < strike
    v_err = np.max(np.where(alive[..., None], np.abs(tr["velocity"][..., :2] - velocity), 0),
                   axis=(1, 2))
    z_err = np.max(np.where(alive, np.abs(tr["position"][..., 2] - altitude), 0), axis=1)
    t_v = first_time_staying_below(t, v_err, 0.02 * np.hypot(*velocity) / np.sqrt(2), strike)
    t_z = first_time_staying_below(t, z_err, 1.0, strike)
    form_err = tr["formation_error_pct"][before][-1] if before.any() else float("nan")
    min_all = float(np.min(tr["min_distance"][before]))
    min_half = float(np.min(tr["min_distance"][before & (t >= 0.5)]))
    min_one = float(np.min(tr["min_distance"][before & (t >= 1.0)]))
    rows = [
        _row("velocity convergence to (4, 4) m/s", "converges (Fig. 6-7)",
             f"every UAV within 2% from t = {t_v:.1f} s",
             "time after which max |v - v0| per axis stays <= 0.08 m/s", bool(np.isfinite(t_v))),
        _row("altitude convergence to 100 m", "converges (Fig. 8)",
             f"every UAV within 1 m from t = {t_z:.1f} s",
             "time after which max |z - 100| stays <= 1 m (b1 = b2 = 0.05: ~20 s time "
             "constant)", bool(np.isfinite(t_z))),
        _row("formation error, % of spacing", "0.6-0.8%", f"{form_err:.3f}%",
             "mean horizontal distance to own slot just before the strike (zero-phase "
             "disturbance: every UAV is pushed alike)", bool(form_err <= 0.8)),
        _row("minimum inter-UAV distance during formation", f"{PAPER['min_distance']} m",
             f"{min_all:.3f} m at t = 0; {min_half:.2f} m from t = 0.5 s, {min_one:.2f} m "
             "from t = 1 s",
             "minimum 3-D distance over all pairs before the strike; eq. 31 itself puts "
             "UAVs 28 and 30 at (40, 40, 5) and (40, 40, 6), 1.0 m apart",
             bool(min_all >= PAPER["min_distance"])),
    ]
    plan = next((p.to_dict() for p in result.plans if p.uav == 0), None)
    if plan is not None:
        ours = {"xd": plan["xd"][0], "yd": plan["yd"][0], "zd_a": plan["zd"][0],
                "zd_b": plan["zd"][1], "zd_c": plan["zd"][2]}
        worst = max(abs(ours[k] - v) / abs(v) for k, v in PAPER["eq33"].items())
        rows.append(_row(
            "repair trajectory (eq. 33)",
            "xd = 4.628 t, yd = 6.526 t, zd = -0.3184 t^2 + 5.0473 t + 100",
            f"xd = {ours['xd']:.4f} t, yd = {ours['yd']:.4f} t, zd = {ours['zd_a']:.4f} t^2 "
            f"+ {ours['zd_b']:.4f} t + {ours['zd_c']:.1f} (worst coefficient {100 * worst:.2f}%)",
            "intercept of the moving slot at v_max = 8 m/s, 20 m leap, planned from the "
            "actual positions at the strike (t measured from the strike)", bool(worst <= 0.005)))
        err = next(e for e in tracking_errors(result) if e["uav"] == "uav_1")
        rows.append(_row(
            "repair tracking error", "x/y error below the safe distance (Fig. 11)",
            f"max {err['horizontal']:.3f} m horizontal, {err['vertical']:.3f} m vertical",
            "largest distance from the eq. 15-16 plan during the flight (the reference "
            "starts with a 2.7 m/s horizontal and 5 m/s vertical velocity jump)",
            bool(err["horizontal"] < 1.0)))
        rec = result.metrics["strikes"][0]["reconfiguration_time"]
        r0 = np.array([10.0, 40.0])
        bound = fill_time_bound(r0, np.asarray(velocity), v_max, fill_radius)
        rows.append(_row(
            "reconfiguration time, one hole", "fastest of Fig. 13 (no number in the text)",
            f"{rec:.1f} s (t_b = {plan['t_b']:.2f} s; physics bound to enter the 0.5 m fill "
            f"radius {bound:.2f} s)",
            "strike to 'no hole and coverage >= 0.99'", rec is not None and rec >= bound))
    hs = result.metrics["hole_seconds"]
    rows.append(_row("hole-seconds after the strike", "not reported",
                     f"{result.metrics['hole_seconds_after_strike']:.1f} s "
                     f"({hs:.0f} s including the initial formation)",
                     "integral of the number of holes in the target shape", None))
    return rows


def format_rows(rows: list[dict]) -> str:
    """A plain-text table of comparison rows."""
    lines = []
    for r in rows:
        mark = {True: "yes", False: "NO", None: "-"}[r["reproduces"]]
        lines.append(f"* {r['quantity']}  [reproduces: {mark}]\n"
                     f"    paper: {r['paper']}\n    ours:  {r['ours']}\n"
                     f"    how:   {r['interpretation']}")
    return "\n".join(lines)
