"""The MARL benchmark's report: marl-eval JSON, IQM / mean tables with stratified-bootstrap
intervals over training seeds, probability of improvement over CCC, curves and plots
(the across-run helpers it shares with the SB3 seed table: :mod:`swarm_env.evaluation.report`).

Input: the dict :func:`swarm_env.training.benchmarl.benchmark.run_benchmark` returns
(``settings``, ``references``, ``runs``). Scores:

- a run's score on a scenario is the mean of its held-out episodes' metric;
- ``hole_seconds_norm``: hole-seconds divided by no-repair's on the same seeds (0: no hole
  after the strike, 1: as bad as not repairing; above 1: worse than doing nothing), the
  only hole-seconds scale comparable across scenarios, so the one aggregated over the
  suite;
- aggregates over the suite: IQM and mean over the (runs x scenarios) scores, with
  rliable's stratified bootstrap (runs resampled within each scenario) 95 % intervals;
- the references (CCC, no-repair, scripted) are deterministic: one "run" each, a point;
- probability of improvement over CCC: per scenario P(run scores better than CCC's score)
  (ties half), averaged over scenarios, with a stratified-bootstrap interval.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from swarm_env.evaluation import stats
from swarm_env.evaluation.colors import color_of
from swarm_env.evaluation.report import bootstrap_interval, format_interval, markdown_table
from swarm_env.training.benchmarl.scoring import LOCAL_REFERENCES, METRICS, REFERENCES

LOWER_IS_BETTER = {"hole_seconds": True, "hole_seconds_norm": True,
                   "restored_fraction": False, "collision_events": True}
AGGREGATES = ("hole_seconds_norm", "restored_fraction", "collision_events")
LABELS = {"hole_seconds": "hole-seconds", "hole_seconds_norm": "hole-seconds / no-repair",
          "restored_fraction": "restored fraction", "collision_events": "collisions"}


def _scores(per_scenario: dict, scenarios, metric: str, baseline: dict | None = None,
            episodes: int | None = None) -> np.ndarray:
    """One number per scenario: the mean over episodes (normalised by ``baseline``'s
    per-episode hole-seconds for ``hole_seconds_norm``)."""
    out = []
    for scenario in scenarios:
        if metric == "hole_seconds_norm":
            x = np.asarray(per_scenario[scenario]["hole_seconds"][:episodes], float)
            base = np.asarray(baseline[scenario]["hole_seconds"][:len(x)], float)
            out.append(float(np.mean(x) / max(np.mean(base), 1e-9)))
        else:
            out.append(float(np.mean(per_scenario[scenario][metric][:episodes])))
    return np.asarray(out)


def score_matrix(results: dict, algorithm: str, metric: str) -> np.ndarray:
    """(runs, scenarios) final scores of ``algorithm`` (a reference: one row)."""
    scenarios = results["settings"]["scenarios"]
    base = results["references"]["no-repair"]
    if algorithm in results["references"]:
        return _scores(results["references"][algorithm], scenarios, metric, base)[None]
    runs = results["runs"][algorithm]
    return np.stack([_scores(runs[s]["scores"], scenarios, metric, base)
                     for s in sorted(runs, key=int)])


def summarize_benchmark(results: dict) -> dict:
    """The report's numbers: per method the suite aggregates (IQM, mean with intervals),
    per-scenario IQM of hole-seconds, probability of improvement over CCC, wall times."""
    known = dict.fromkeys((*REFERENCES, *LOCAL_REFERENCES))
    methods = list(results["runs"]) + [r for r in known if r in results["references"]]
    scenarios = results["settings"]["scenarios"]
    ccc = {m: score_matrix(results, "ccc", m) for m in AGGREGATES + ("hole_seconds",)}
    out = {"methods": {}, "scenarios": scenarios}
    for method in methods:
        entry = {"runs": None, "aggregate": {}, "per_scenario": {}, "poi_over_ccc": {}}
        for metric in AGGREGATES:
            x = score_matrix(results, method, metric)
            entry["runs"] = int(x.shape[0])
            entry["aggregate"][metric] = {"iqm": bootstrap_interval(x, stats.iqm),
                                          "mean": bootstrap_interval(x, np.mean)}
            if method != "ccc":
                entry["poi_over_ccc"][metric] = stats.probability_of_improvement_interval(
                    x, ccc[metric], LOWER_IS_BETTER[metric])
        raw = score_matrix(results, method, "hole_seconds")
        restored = score_matrix(results, method, "restored_fraction")
        entry["per_scenario"] = {s: bootstrap_interval(raw[:, [k]], stats.iqm)
                                 for k, s in enumerate(scenarios)}
        entry["per_scenario_vs_ccc"] = {  # hole-seconds / CCC's on the same seeds
            s: bootstrap_interval(raw[:, [k]] / max(ccc["hole_seconds"][0, k], 1e-9),
                                  stats.iqm) for k, s in enumerate(scenarios)}
        entry["per_scenario_restored"] = {s: bootstrap_interval(restored[:, [k]], stats.iqm)
                                          for k, s in enumerate(scenarios)}
        if method in results["runs"]:
            walls = [r["wall_time"] for r in results["runs"][method].values()]
            entry["wall_time"] = {k: float(np.mean([w[k] for w in walls]))
                                  for k in walls[0]}
            entry["frames"] = int(np.mean([r["frames"] for r in
                                           results["runs"][method].values()]))
            returns = [r.get("train_returns") or [np.nan]
                       for r in results["runs"][method].values()]
            entry["train_return"] = {"first": float(np.mean([r[0] for r in returns])),
                                     "last": float(np.mean([r[-1] for r in returns]))}
        out["methods"][method] = entry
    out["paired"] = {ref: paired_differences(results, ref) for ref in PAIRED_REFERENCES
                     if ref in results["references"]}
    out["curves"] = curves(results)
    out["training_curves"] = training_curves(results)
    out["selected"] = selected_runs(results)
    return out


PAIRED_REFERENCES = ("distributed-ccc", "ccc")
"""The references each run is compared with seed by seed, when the benchmark scored them."""


def paired_differences(results: dict, reference: str) -> dict:
    """Per algorithm and scenario: the hole-seconds minus ``reference``'s on the same
    held-out seed (negative: fewer), averaged over the runs, with its mean and Student-t
    95 % interval over the held-out seeds (``diff``); each run's mean difference
    (``per_run``); the mean collisions per episode and the episodes with a strike left
    unrestored, over all runs' episodes."""
    ref = results["references"][reference]
    out = {}
    for algorithm, runs in results["runs"].items():
        out[algorithm] = {}
        for scenario in results["settings"]["scenarios"]:
            base = np.asarray(ref[scenario]["hole_seconds"], float)
            per = np.stack([np.asarray(runs[s]["scores"][scenario]["hole_seconds"], float)
                            for s in sorted(runs, key=int)])
            restored = np.concatenate([runs[s]["scores"][scenario]["restored_fraction"]
                                       for s in runs])
            collisions = np.concatenate([runs[s]["scores"][scenario]["collision_events"]
                                         for s in runs])
            out[algorithm][scenario] = {
                "diff": stats.estimate(per.mean(axis=0) - base),
                "per_run": [float(v) for v in (per - base).mean(axis=1)],
                "collisions": float(np.mean(collisions)),
                "unrestored_episodes": int(np.sum(np.asarray(restored) < 1.0)),
                "episodes": int(restored.size)}
    return out


def selected_runs(results: dict) -> dict:
    """Per algorithm, the training seed model selection picks: the lowest suite IQM of
    hole-seconds / no-repair on the *validation* seeds (never the held-out ones); {} when
    the runs were not scored on validation seeds."""
    refs = results.get("validation_references") or {}
    if "no-repair" not in refs:
        return {}
    scenarios, base = results["settings"]["scenarios"], refs["no-repair"]
    out = {}
    for algorithm, runs in results["runs"].items():
        scored = {int(seed): stats.iqm(_scores(run["validation"], scenarios,
                                               "hole_seconds_norm", base))
                  for seed, run in runs.items() if run.get("validation")}
        if scored:
            best = min(sorted(scored), key=lambda s: scored[s])
            out[algorithm] = {"seed": best, "validation_iqm": scored[best],
                              "all": {str(s): v for s, v in sorted(scored.items())}}
    return out


def training_curves(results: dict) -> dict:
    """Per algorithm, per frame count, the mean over runs of the training episodes that
    finished there (stochastic training policy, training distribution): hole-seconds and
    restored fraction."""
    out = {}
    for algorithm, runs in results["runs"].items():
        points: dict[int, list] = {}
        for run in runs.values():
            for p in run.get("training_curve", []):
                points.setdefault(int(p["frames"]), []).append(p)
        out[algorithm] = [{"frames": f, "runs": len(ps),
                           **{m: float(np.mean([p[m] for p in ps])) for m in METRICS}}
                          for f, ps in sorted(points.items())]
    return out


def curves(results: dict) -> dict:
    """Sample-efficiency curves: per algorithm, per curve frame count, the IQM (with
    interval) over runs of the suite mean of ``hole_seconds_norm`` (no-repair on the curve's
    seeds as the baseline), and the references on the same seeds."""
    settings = results["settings"]
    scenarios, episodes = settings["scenarios"], settings["curve_episodes"]
    # the curve's own seeds; results before the curves had their own were on the first
    # held-out seeds
    refs = results.get("curve_references") or results["references"]
    base = refs["no-repair"]
    out = {"references": {name: float(np.mean(_scores(refs[name], scenarios,
                                                      "hole_seconds_norm", base, episodes)))
                          for name in refs}, "algorithms": {}}
    for algorithm, runs in results["runs"].items():
        points = {}
        for run in runs.values():
            for point in run["curve"]:
                value = float(np.mean(_scores(point["scores"], scenarios, "hole_seconds_norm",
                                              base, episodes)))
                points.setdefault(int(point["frames"]), []).append(value)
        out["algorithms"][algorithm] = [
            {"frames": f, "n": len(v), **bootstrap_interval(np.asarray(v)[:, None], stats.iqm)}
            for f, v in sorted(points.items())]
    return out


def marl_eval_json(results: dict, env_name: str = "swarm") -> dict:
    """marl-eval's raw-data format: ``{env: {task: {algorithm: {"seed_k": {"step_i":
    {"step_count", metric: [per episode]}, "absolute_metrics": {metric: [..]}}}}}}``, one
    task per scenario; the curve points are the steps, the final evaluation the absolute
    metrics. The references (deterministic) have one run, ``seed_0``, with absolute
    metrics only."""
    tasks = {}
    for scenario in results["settings"]["scenarios"]:
        algos = {}
        for algorithm, runs in results["runs"].items():
            algos[algorithm] = {}
            for seed, run in sorted(runs.items(), key=lambda kv: int(kv[0])):
                entry = {f"step_{i}": {"step_count": int(p["frames"]),
                                       **{m: list(p["scores"][scenario][m]) for m in METRICS}}
                         for i, p in enumerate(run["curve"])}
                entry["absolute_metrics"] = {m: list(run["scores"][scenario][m])
                                             for m in METRICS}
                algos[algorithm][f"seed_{int(seed)}"] = entry
        for name, scores in results["references"].items():
            algos[name] = {"seed_0": {"absolute_metrics": {m: list(scores[scenario][m])
                                                           for m in METRICS}}}
        tasks[scenario] = algos
    return {env_name: tasks}


def format_markdown(summary: dict, results: dict) -> str:
    """The report as markdown tables."""
    settings = results["settings"]
    lines = [f"Budget {settings['frames']} frames per run, training seeds "
             f"{', '.join(map(str, settings['seeds']))}; held-out seeds "
             f"{settings['eval_seed']}..{settings['eval_seed'] + settings['episodes'] - 1} of "
             f"{', '.join(settings['scenarios'])}. IQM and mean over (runs x scenarios), "
             "95 % stratified-bootstrap intervals over training seeds; references are "
             "deterministic (one run, no interval).", ""]
    methods = summary["methods"]
    head = ["method", "runs"] + [f"{LABELS[m]} {s}" for m in AGGREGATES
                                 for s in ("IQM", "mean")]
    lines += markdown_table(head, ([method, str(e["runs"])]
                                   + [format_interval(e["aggregate"][m][s]) for m in AGGREGATES
                                      for s in ("iqm", "mean")]
                                   for method, e in methods.items()))
    lines += ["", "Probability of improvement over CCC (per scenario P(run better than "
              "CCC), averaged over scenarios; 0.5 = a tie):", ""]
    lines += markdown_table(["method"] + [LABELS[m] for m in AGGREGATES],
                            ([method] + [format_interval(e["poi_over_ccc"][m], "{:.2f}")
                                         for m in AGGREGATES]
                             for method, e in methods.items() if e["poi_over_ccc"]))
    lines += ["", "Hole-seconds (slot-seconds after the strike) per scenario, IQM over runs:",
              ""]
    lines += markdown_table(["method"] + summary["scenarios"],
                            ([method] + [format_interval(e["per_scenario"][s], "{:.1f}")
                                         for s in summary["scenarios"]]
                             for method, e in methods.items()))
    lines += ["", "Hole-seconds / CCC's on the same seeds per scenario, IQM over runs "
              "(below 1: fewer hole-seconds than CCC):", ""]
    lines += markdown_table(["method"] + summary["scenarios"],
                            ([method] + [format_interval(e["per_scenario_vs_ccc"][s], "{:.2f}")
                                         for s in summary["scenarios"]]
                             for method, e in methods.items() if method != "ccc"))
    lines += ["", "Restored fraction per scenario, IQM over runs:", ""]
    lines += markdown_table(["method"] + summary["scenarios"],
                            ([method] + [format_interval(e["per_scenario_restored"][s],
                                                         "{:.2f}")
                                         for s in summary["scenarios"]]
                             for method, e in methods.items()))
    for ref, table in summary.get("paired", {}).items():
        lines += ["", f"Hole-seconds minus {ref}'s on the same held-out seed (negative: "
                  "fewer), the runs' mean per seed, mean and Student-t 95 % interval over "
                  "the seeds; each run's mean; collisions per episode and episodes left "
                  "with a hole, over every run's episodes:", ""]
        lines += markdown_table(
            ["method", "scenario", f"minus {ref}", "per run", "collisions",
             "unrestored episodes"],
            ([method, scenario, format_interval(
                {"point": e["diff"]["mean"], "low": e["diff"]["low"],
                 "high": e["diff"]["high"]}, "{:+.1f}"),
              ", ".join(f"{v:+.1f}" for v in e["per_run"]), f"{e['collisions']:.2f}",
              f"{e['unrestored_episodes']}/{e['episodes']}"]
             for method, per in table.items() for scenario, e in per.items()))
    if summary.get("selected"):
        lines += ["", "Model selection (the suite IQM of hole-seconds / no-repair on the "
                  "validation seeds 20000+, never the held-out ones):", ""]
        lines += markdown_table(["algorithm", "selected seed", "its validation IQM",
                                 "every seed's"],
                                ([a, str(e["seed"]), f"{e['validation_iqm']:.3f}",
                                  ", ".join(f"{k}: {v:.3f}" for k, v in e["all"].items())]
                                 for a, e in summary["selected"].items()))
    walls = [(m, e) for m, e in summary["methods"].items() if "wall_time" in e]
    if walls:
        lines += ["", "Wall time per run (s, mean over seeds): training (the larger of this "
                  "process's training time and the sum of BenchMARL's iterations, which "
                  "counts a resumed run's earlier iterations too), BenchMARL collection + "
                  "update (curve evaluations included in update), final evaluation; "
                  "BenchMARL's mean training episode return (per UAV):", "",
                  "| algorithm | frames | total training | collection | "
                  "update + curve evals | final evaluation | training return, first -> "
                  "last batch |", "|---|---|---|---|---|---|---|"]
        for method, e in walls:
            w, r = e["wall_time"], e["train_return"]
            total = max(w["train"], w.get("iteration_time", 0.0))
            lines.append(f"| {method} | {e['frames']} | {total:.0f} | "
                         f"{w['collection_time']:.0f} | {w['training_time']:.0f} | "
                         f"{w['final_eval']:.0f} | {stats.format_number(r['first'], '{:.2f}')}"
                         f" -> {stats.format_number(r['last'], '{:.2f}')} |")
    return "\n".join(lines) + "\n"


def plot_report(summary: dict, plot_dir: str | Path) -> list[Path]:
    """``marl_scores.png`` (suite IQM with intervals, per-scenario hole-seconds) and
    ``marl_curves.png`` (sample-efficiency curves) in ``plot_dir``."""
    from swarm_env.evaluation.plots import _pyplot

    plt = _pyplot()
    plot_dir = Path(plot_dir)
    plot_dir.mkdir(parents=True, exist_ok=True)
    methods = list(summary["methods"])
    colors = {m: color_of(m) for m in methods}
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for ax, metric in zip(axes[:2], ("hole_seconds_norm", "restored_fraction")):
        for k, method in enumerate(methods):
            e = summary["methods"][method]["aggregate"][metric]["iqm"]
            err = None if e["low"] is None else [[e["point"] - e["low"]],
                                                 [e["high"] - e["point"]]]
            ax.errorbar([e["point"]], [k], xerr=err, fmt="o", color=colors[method],
                        capsize=4)
        ax.set_yticks(range(len(methods)), methods)
        ax.invert_yaxis()
        ax.set(xlabel=f"IQM {LABELS[metric]}", title=f"{LABELS[metric]} (95 % CI)")
        ax.grid(axis="x", alpha=0.3)
    ax = axes[2]
    scen = summary["scenarios"]
    width = 0.8 / len(methods)
    for k, method in enumerate(methods):
        vals = [summary["methods"][method]["per_scenario"][s]["point"] for s in scen]
        ax.bar(np.arange(len(scen)) + (k - (len(methods) - 1) / 2) * width, vals, width,
               label=method, color=colors[method])
    ax.set_xticks(range(len(scen)), scen, rotation=30)
    ax.set(ylabel="hole-seconds (IQM over runs)", title="per scenario", yscale="log")
    ax.legend(fontsize=7)
    fig.tight_layout()
    scores_path = plot_dir / "marl_scores.png"
    fig.savefig(scores_path, dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4.2))
    curves_ = summary["curves"]
    span = max((p["frames"] for pts in curves_["algorithms"].values() for p in pts),
               default=1)
    for k, (method, points) in enumerate(curves_["algorithms"].items()):
        # a small sideways offset per algorithm: equal curves stay visible
        f = [p["frames"] + (k - 1) * 0.008 * span for p in points]
        ax.plot(f, [p["point"] for p in points], "os^dv"[k % 5] + "-", color=colors[method],
                label=method, alpha=0.85)
        if all(p["low"] is not None for p in points):
            ax.fill_between(f, [p["low"] for p in points], [p["high"] for p in points],
                            color=colors[method], alpha=0.2)
    for name, value in curves_["references"].items():
        ax.axhline(value, ls="--", lw=1, color=color_of(name), label=name)
    ax.set(xlabel="training frames (swarm steps)", ylabel="IQM hole-seconds / no-repair",
           title="sample efficiency (curve seeds, 95 % CI over training seeds)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    curves_path = plot_dir / "marl_curves.png"
    fig.savefig(curves_path, dpi=110)
    plt.close(fig)
    paths = [scores_path, curves_path]
    training = {m: pts for m, pts in summary.get("training_curves", {}).items() if pts}
    if training:
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
        # a running mean over 20 batches, fewer when a run has under 40 points to smooth
        k = min(20, max(1, min(len(pts) for pts in training.values()) // 2))
        for method, pts in training.items():
            frames = [p["frames"] for p in pts]
            for ax, metric in zip(axes, ("hole_seconds", "restored_fraction")):
                values = np.array([p[metric] for p in pts])
                smooth = np.convolve(values, np.ones(k) / k, mode="valid")
                ax.plot(frames[k - 1:], smooth, color=color_of(method), label=method)
        for ax, metric in zip(axes, ("hole_seconds", "restored_fraction")):
            ax.set(xlabel="training frames (swarm steps)", ylabel=LABELS[metric],
                   title=f"training episodes: {LABELS[metric]}\n(mean over seeds, running "
                         f"mean of {k} batches)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        fig.tight_layout()
        paths.append(plot_dir / "marl_training.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def write_report(results: dict, out: str | Path, report_path: str | Path | None = None,
                 plot_dir: str | Path | None = None) -> list[Path]:
    """Write ``marl_eval.json``, ``report.json``, the markdown report and the plots;
    return their paths."""
    out = Path(out)
    summary = summarize_benchmark(results)
    paths = [out / "marl_eval.json", out / "report.json",
             Path(report_path) if report_path else out / "report.md"]
    paths[0].write_text(json.dumps(marl_eval_json(results), indent=1))
    paths[1].write_text(json.dumps({"settings": results["settings"], "summary": summary},
                                   indent=1))
    paths[2].parent.mkdir(parents=True, exist_ok=True)
    paths[2].write_text(format_markdown(summary, results))
    paths += plot_report(summary, plot_dir or out)
    return paths


__all__ = ["AGGREGATES", "LOWER_IS_BETTER", "PAIRED_REFERENCES", "curves", "format_markdown",
           "marl_eval_json", "paired_differences", "plot_report", "score_matrix",
           "selected_runs", "summarize_benchmark", "training_curves", "write_report"]
