"""PNG figures: one recorded episode in the spirit of the paper's Fig. 4-12, Fig. 13 style
comparison bars, and training curves.

Needs matplotlib (``pip install 'swarm-env[plot]'``); uses the non-interactive Agg backend.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from swarm_env.config import make_config
from swarm_env.evaluation.runner import EpisodeResult
from swarm_env.sim.topology import slot_offsets


def _pyplot():
    try:
        import matplotlib
    except ImportError as exc:
        raise ImportError("plots need matplotlib: pip install 'swarm-env[plot]'") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _masked(values: np.ndarray, alive: np.ndarray) -> np.ndarray:
    return np.where(alive, values, np.nan)


def plot_episode(result: EpisodeResult, out_dir: str | Path, prefix: str = "") -> list[Path]:
    """Write the figures of a recorded episode to ``out_dir``; return the PNG paths."""
    if result.trace is None:
        raise ValueError("plot_episode needs an episode recorded with record=True")
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tr = result.trace.arrays()
    t, pos, vel, att, alive = tr["time"], tr["position"], tr["velocity"], tr["attitude"], \
        tr["alive"]
    strike_times = [s["time"] for s in result.metrics["strikes"]]
    paths = []

    def save(fig, name):
        path = out / f"{prefix}{name}.png"
        if fig.get_layout_engine() is None:
            fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)

    def mark_strikes(ax):
        for ts in strike_times:
            ax.axvline(ts, color="k", ls=":", lw=0.8)

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    for i in range(pos.shape[1]):
        p = _masked(pos[:, i], alive[:, i, None])
        ax.plot(p[:, 0], p[:, 1], p[:, 2], lw=0.7)
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)",
           title="Fig. 4: UAV trajectories")
    save(fig, "fig04_trajectories")

    fig, ax = plt.subplots(figsize=(7, 4))
    early = t <= min(t[-1], 30.0)
    ax.plot(t[early], tr["min_distance"][early], label="minimum over all pairs")
    ax.axhline(1.843, color="r", ls="--", lw=0.8, label="paper: 1.843 m")
    ax.set(xlabel="t (s)", ylabel="distance (m)",
           title="Fig. 5: inter-UAV distance at the start of the cluster")
    ax.legend()
    save(fig, "fig05_distances")

    def xy_components(values, unit, title, name):
        fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        for k, ax in enumerate(axes):
            ax.plot(t, _masked(values[..., k], alive), lw=0.6)
            ax.set(ylabel=f"{'xy'[k]} ({unit})")
            mark_strikes(ax)
        axes[0].set_title(title)
        axes[1].set_xlabel("t (s)")
        save(fig, name)

    xy_components(vel, "m/s", "Fig. 6-7: velocity components of every UAV",
                  "fig06_07_velocity")

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, _masked(pos[..., 2], alive), lw=0.6)
    mark_strikes(ax)
    ax.set(xlabel="t (s)", ylabel="z (m)", title="Fig. 8: altitude of every UAV")
    save(fig, "fig08_altitude")

    xy_components(pos, "m", "Fig. 9-10: position components of every UAV",
                  "fig09_10_positions")

    plans = result.plans
    if plans:
        plan = plans[0]
        ref = np.array([plan.reference(ti)[0] for ti in t])
        window = (t >= plan.t_start - 2.0) & (t <= plan.t_start + plan.duration + 8.0)
        u = plan.uav
        fig, axes = plt.subplots(4, 1, figsize=(7, 9), sharex=True)
        for k, ax in enumerate(axes[:3]):
            ax.plot(t[window], pos[window, u, k], label=f"uav_{u + 1}")
            ax.plot(t[window], ref[window, k], "--", label="plan (eq. 15-16)")
            ax.set(ylabel=f"{'xyz'[k]} (m)")
        axes[0].legend()
        axes[0].set_title(f"Fig. 11: repair of slot {plan.slot + 1} by uav_{u + 1}: "
                          "tracking and attitude")
        for k, name in enumerate(("roll", "pitch", "yaw")):
            axes[3].plot(t[window], att[window, u, k], label=name)
        axes[3].set(xlabel="t (s)", ylabel="attitude (rad)")
        axes[3].legend()
        save(fig, "fig11_repair_tracking")

        fig = _fig12(plt, result, tr, plans)
        save(fig, "fig12_reconfiguration")

    fig, ax = plt.subplots(figsize=(7, 4))
    lines = ax.plot(t, tr["coverage"], label="coverage (left axis)")
    ax2 = ax.twinx()
    lines += ax2.plot(t, tr["holes"], color="tab:red", lw=0.8, label="holes (right axis)")
    for k, ts in enumerate(strike_times):
        line = ax.axvline(ts, color="k", ls=":", lw=0.8, label="strike" if k == 0 else None)
        if k == 0:
            lines.append(line)
    ax.set(xlabel="t (s)", ylabel="coverage of the target shape", title="Coverage and holes")
    ax2.set_ylabel("holes (target slots without a UAV)")
    ax2.yaxis.get_major_locator().set_params(integer=True)
    ax.legend(lines, [line.get_label() for line in lines], loc="lower right")
    save(fig, "coverage_holes")
    return paths


def _fig12(plt, result: EpisodeResult, tr: dict, plans: list):
    """Fig. 12: the formation before the strike, mid-repair and after, in the formation
    frame, on shared axes; colour = altitude, the struck slots and the repair flights."""
    t, pos, alive = tr["time"], tr["position"], tr["alive"]
    plan = plans[0]
    first_strike = result.metrics["strikes"][0]
    done = (first_strike["time"] + first_strike["reconfiguration_time"] + 1.0
            if first_strike["reconfiguration_time"] is not None
            else max(p.t_start + p.duration for p in plans) + 3.0)
    moments = [plan.t_start - 0.1, plan.t_start + 0.5 * plan.duration, min(done, t[-1])]
    labels = ("before the strike", "repair UAVs in flight", "after the repair")
    steps = [int(np.argmin(np.abs(t - m))) for m in moments]
    rel = pos[..., :2] - tr["origin"][:, None, :]  # (T, N, 2) in the formation frame
    config = make_config(**result.env_kwargs)
    grid = slot_offsets(config.rows, config.cols, config.spacing)  # slot offsets E (S, 2)
    struck = [slot - 1 for s in result.metrics["strikes"] for slot in s["slots"]]
    fig, axes = plt.subplots(1, 3, figsize=(13, 5.0), sharex=True, sharey=True,
                             layout="constrained")
    image = None
    for ax, k, label in zip(axes, steps, labels):
        target, holes = tr["target"][k], tr["hole_mask"][k]
        ax.scatter(grid[target & ~holes, 0], grid[target & ~holes, 1], marker="s", s=260,
                   c="#e1e8f0", zorder=0, label="target slot")
        if holes.any():
            ax.scatter(grid[holes, 0], grid[holes, 1], marker="s", s=260, c="#eb5050",
                       alpha=0.5, zorder=0, label="hole")
        for p in plans:
            if p.t_start <= t[k]:
                flown = (t >= p.t_start) & (t <= t[k]) & alive[:, p.uav]
                ax.plot(rel[flown, p.uav, 0], rel[flown, p.uav, 1], "k--", lw=0.8)
        live = alive[k]
        image = ax.scatter(rel[k, live, 0], rel[k, live, 1], c=pos[k, live, 2] - config.altitude,
                           cmap="coolwarm", vmin=-25, vmax=25, s=36, edgecolors="k",
                           linewidths=0.3, zorder=2)
        movers = [p.uav for p in plans if p.t_start <= t[k] and alive[k, p.uav]]
        if movers:
            ax.scatter(rel[k, movers, 0], rel[k, movers, 1], marker="*", s=220,
                       facecolors="none", edgecolors="k", zorder=3, label="repair UAV")
        if t[k] >= first_strike["time"] and struck:
            ax.scatter(grid[struck, 0], grid[struck, 1], marker="x", s=80, c="k", zorder=3,
                       label="struck slot")
        ax.set(title=f"{label}, t = {t[k]:.1f} s", xlabel="x - origin (m)", aspect="equal")
    axes[0].set_ylabel("y - origin (m)")
    handles = {h.get_label(): h for ax in axes for h in ax.get_legend_handles_labels()[0]}
    fig.get_layout_engine().set(rect=(0.0, 0.1, 1.0, 0.9))  # room for the legend below
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncols=4,
               bbox_to_anchor=(0.45, 0.0))
    fig.colorbar(image, ax=axes, shrink=0.85, label="altitude - nominal (m)")
    fig.suptitle("Fig. 12: reconfiguration in the formation frame (dashed: repair flights)")
    return fig


def _values(entries: list[dict], key: str, part: str) -> np.ndarray:
    """``entry[key][part]`` of each summary entry as floats, NaN where it is None."""
    return np.array([np.nan if e[key][part] is None else e[key][part] for e in entries],
                    dtype=float)


def plot_fig13(report: dict, path: str | Path,
               title: str = "Fig. 13: reconfiguration time (mean, 95% interval)") -> Path:
    """Fig. 13 style grouped bars of a comparison report (``evaluation.comparison``) to a PNG.

    Left: reconfiguration time (s) per scenario and method, mean with its 95% interval
    (the paper's Fig. 13); right: hole-seconds (log scale when they span more than 50x).
    A method that left strikes unrestored is marked with the count above its bar (those
    strikes are not in the mean).
    """
    plt = _pyplot()
    methods = report["settings"]["methods"]
    scenarios = report["settings"]["scenarios"]
    summary = report["summary"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(scenarios))
    for ax, key, label in ((axes[0], "reconfiguration_time", "reconfiguration time (s)"),
                           (axes[1], "hole_seconds", "hole-seconds (slot s)")):
        for k, method in enumerate(methods):
            entries = [summary[method][s] for s in scenarios]
            mean = _values(entries, key, "mean")
            low = _values(entries, key, "low")
            high = _values(entries, key, "high")
            err = np.nan_to_num(np.stack([mean - low, high - mean]), nan=0.0)
            pos = x - 0.4 + width * (k + 0.5)
            ax.bar(pos, np.nan_to_num(mean, nan=0.0), width, yerr=err, capsize=2,
                   label=method)
            if key == "reconfiguration_time":
                for p, e, m in zip(pos, entries, mean):
                    if e["unrestored_total"]:
                        ax.annotate(f"{e['unrestored_total']}/{e['strikes']} unrestored",
                                    (p, 0 if not np.isfinite(m) else m), ha="center",
                                    va="bottom", fontsize=7, rotation=90)
        ax.set_xticks(x, scenarios)
        ax.set(ylabel=label, xlabel="scenario")
    holes = np.concatenate([_values([summary[m][s] for s in scenarios], "hole_seconds",
                                    "mean") for m in methods])
    holes = holes[np.isfinite(holes) & (holes > 0)]
    if holes.size and holes.max() > 50 * holes.min():  # e.g. a random policy's 1000 s
        axes[1].set_yscale("log")
    axes[0].set_title(title)
    axes[1].set_title("hole-seconds from the first strike on")
    axes[0].legend(fontsize=7)
    return _save(plt, fig, path, dpi=110)


def _save(plt, fig, path: str | Path, dpi: int) -> Path:
    """Lay out ``fig``, write it to ``path`` (its folder made) and close it; the path."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


COMM_PANELS = (("hole_seconds", "hole-seconds (slot s)"),
               ("restored_fraction", "strikes restored (fraction)"),
               ("connected_fraction", "time connected (fraction)"))
"""The metrics of :func:`plot_comm`'s panels: (key of the comparison rows, axis label)."""


def plot_comm(report: dict, path: str | Path,
              title: str = "communication scenarios (mean, 95% interval)") -> Path:
    """Grouped bars of a comparison report on the communication scenarios to a PNG: one
    panel per :data:`COMM_PANELS` metric, scenarios along x, one bar per method (colours
    of :mod:`swarm_env.evaluation.colors`) with its 95% bootstrap interval."""
    from swarm_env.evaluation.colors import color_of

    plt = _pyplot()
    methods = report["settings"]["methods"]
    scenarios = report["settings"]["scenarios"]
    summary = report["summary"]
    fig, axes = plt.subplots(len(COMM_PANELS), 1, figsize=(13, 9), sharex=True)
    width = 0.8 / max(len(methods), 1)
    x = np.arange(len(scenarios))
    for ax, (key, label) in zip(axes, COMM_PANELS):
        for k, method in enumerate(methods):
            entries = [summary[method][s] for s in scenarios]
            mean = _values(entries, key, "mean")
            err = np.nan_to_num(np.stack([mean - _values(entries, key, "low"),
                                          _values(entries, key, "high") - mean]), nan=0.0)
            ax.bar(x - 0.4 + width * (k + 0.5), np.nan_to_num(mean, nan=0.0), width,
                   yerr=err, capsize=2, label=method, color=color_of(method))
        ax.set_ylabel(label)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_yscale("log")
    axes[0].set_title(title)
    axes[0].legend(fontsize=8, ncol=len(methods))
    axes[-1].set_xticks(x, scenarios, rotation=20)
    return _save(plt, fig, path, dpi=100)


def _mark_phases(ax, run: Path) -> None:
    """Dotted lines where the curriculum of ``run/model.json`` switches phase."""
    config_file = run / "model.json"
    if not config_file.is_file():
        return
    train = json.loads(config_file.read_text()).get("train", {})
    phases, total = train.get("curriculum", []), train.get("total_timesteps", 0)
    edge = 0.0
    for k, phase in enumerate(phases[:-1]):
        edge += phase["fraction"] * total
        ax.axvline(edge, color="k", ls=":", lw=0.8,
                   label="curriculum phase switch" if k == 0 else None)


def plot_training_curve(run_dir: str | Path, path: str | Path | None = None) -> Path:
    """Training curve of an ``agents/train_ppo.py`` run folder to a PNG.

    Left: hole-seconds of the training episodes (swarm episodes, running mean over 200)
    against timesteps; right: the in-training evaluation's hole-seconds per scenario
    (``eval_history.json``). Written to ``run_dir/training_curve.png`` by default.
    """
    plt = _pyplot()
    run = Path(run_dir)
    curve = json.loads((run / "training_curve.json").read_text())
    rows = np.asarray(curve["rows"], dtype=float).reshape(-1, 3)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    if len(rows):
        k = min(200, len(rows))
        smooth = np.convolve(rows[:, 2], np.ones(k) / k, mode="valid")
        axes[0].plot(rows[:, 0], rows[:, 2], ".", ms=1, alpha=0.2, color="tab:gray")
        axes[0].plot(rows[k - 1:, 0], smooth, color="tab:blue", label=f"mean of {k}")
    else:
        axes[0].text(0.5, 0.5, "no training episode has finished yet\n(a swarm episode "
                     "lasts max_cycles control steps)", ha="center", va="center",
                     transform=axes[0].transAxes, color="tab:gray")
    for ax in axes:
        _mark_phases(ax, run)
        ax.set_xlim(left=0)
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    axes[0].set(xlabel="timesteps (agent-steps)", ylabel="hole-seconds per episode",
                title="training episodes")
    history_file = run / "eval_history.json"
    if history_file.is_file():
        history = json.loads(history_file.read_text())
        steps = [h["timesteps"] for h in history]
        for key in sorted({k for h in history for k in h if k.endswith("/hole_seconds")}):
            axes[1].plot(steps, [h.get(key, np.nan) for h in history], "o-", ms=3,
                         label=key.split("/")[0])
        axes[1].legend(fontsize=8)
    axes[1].set(xlabel="timesteps (agent-steps)", ylabel="hole-seconds per episode",
                title="in-training evaluation (deterministic policy)")
    out = Path(path) if path is not None else run / "training_curve.png"
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
