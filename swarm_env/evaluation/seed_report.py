"""Across training seeds: per-seed results and intervals from ``agents/evaluate.py`` JSONs.

Each learned JSON holds one training seed's model (method ``sb3``) on the same scenarios and
held-out seeds; the baseline JSON holds the baselines (``ccc``, ...) on those seeds.
:func:`seed_report` gives, per scenario: each training seed's mean hole-seconds, restored
episodes, collision events, envelope losses and its paired difference to the reference
(CCC) over the same held-out seeds (mean and Student-t 95% interval); across training
seeds the mean and the IQM
of hole-seconds with stratified-bootstrap 95% intervals (``scores`` = training seeds x
evaluation seeds, resampling training seeds within each evaluation seed, rliable style),
and the probability that the learned policy leaves fewer hole-seconds than CCC on an
episode (:func:`~swarm_env.evaluation.stats.mean_probability_of_improvement` of the pooled
episodes). The across-run helpers it shares with the MARL benchmark's report are in
:mod:`swarm_env.evaluation.report`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from swarm_env.evaluation.report import format_interval, markdown_table
from swarm_env.evaluation.stats import (
    estimate,
    format_estimate,
    iqm,
    mean_probability_of_improvement,
    stratified_bootstrap,
)
from swarm_env.validation import read_json

REPORT_ROW_KEYS = ("method", "scenario", "seed", "hole_seconds", "unrestored",
                   "collision_events", "min_distance")
"""What every episode row of an ``agents/evaluate.py --json`` report has (and this reads)."""


def load_report(path: str | Path) -> dict:
    """An ``agents/evaluate.py --json`` report; ValueError naming the file and what it
    expected if unreadable or of another format (a ``baselines/ccc_policy.py --json``
    report, say)."""
    data = read_json(path, "evaluation report")
    expected = ("an agents/evaluate.py --json report (settings.methods, settings.scenarios "
                f"and episode rows with {', '.join(REPORT_ROW_KEYS)})")
    if isinstance(data, dict) and "scenario" in data and isinstance(data.get("episodes"), list) \
            and all(isinstance(e, dict) and "metrics" in e for e in data["episodes"]):
        raise ValueError(f"{path} is a baselines/ccc_policy.py --json report; expected "
                         f"{expected}: run agents/evaluate.py --methods ccc ... --json")
    settings = data.get("settings") if isinstance(data, dict) else None
    episodes = data.get("episodes") if isinstance(data, dict) else None
    if not isinstance(settings, dict) or not isinstance(settings.get("methods"), list) \
            or not isinstance(settings.get("scenarios"), list) \
            or not isinstance(episodes, list):
        raise ValueError(f"{path} is not {expected}")
    for k, row in enumerate(episodes):
        missing = [key for key in REPORT_ROW_KEYS if not isinstance(row, dict) or key not in row]
        if missing:
            raise ValueError(f"{path}: episodes[{k}] lacks {', '.join(missing)}; expected "
                             f"{expected}")
    return data


def _rows(report: dict, method: str, scenario: str) -> list[dict]:
    rows = [r for r in report["episodes"] if r["method"] == method and r["scenario"] == scenario]
    return sorted(rows, key=lambda r: r["seed"])


def _episode_summary(rows: list[dict]) -> dict:
    holes = [r["hole_seconds"] for r in rows]
    return {"hole_seconds": float(np.mean(holes)), "episodes": len(rows),
            "restored": sum(r["unrestored"] == 0 for r in rows),
            "collision_events": int(sum(r["collision_events"] for r in rows)),
            "envelope_losses": int(sum(r.get("envelope_losses", 0) for r in rows)),
            "min_distance": float(min(r["min_distance"] for r in rows))}


def seed_report(learned: list[dict], baselines: dict, method: str = "sb3",
                reference: str = "ccc", labels: list[str] | None = None) -> dict:
    """Per-scenario per-seed results and across-seed statistics (module docstring);
    ``labels`` names the learned reports in the tables (default ``seed 0``, ``seed 1``...)."""
    if labels is not None and len(labels) != len(learned):
        raise ValueError(f"{len(labels)} labels for {len(learned)} learned reports")
    scenarios = list(learned[0]["settings"]["scenarios"])
    base_methods = [m for m in baselines["settings"]["methods"] if m != method]
    out: dict = {"scenarios": {}, "training_seeds": len(learned), "reference": reference,
                 "labels": list(labels or [f"seed {k}" for k in range(len(learned))])}
    for scenario in scenarios:
        per_seed = [_rows(rep, method, scenario) for rep in learned]
        seeds = [r["seed"] for r in per_seed[0]]
        if any([r["seed"] for r in rows] != seeds for rows in per_seed):
            raise ValueError(f"the learned reports cover different seeds in {scenario}")
        scores = np.array([[r["hole_seconds"] for r in rows] for rows in per_seed])
        entry = {"per_seed": [_episode_summary(rows) for rows in per_seed],
                 "mean": stratified_bootstrap(scores, np.mean),
                 "iqm": stratified_bootstrap(scores, iqm),
                 "baselines": {}}
        for name in base_methods:
            rows = _rows(baselines, name, scenario)
            if [r["seed"] for r in rows] != seeds:
                continue
            entry["baselines"][name] = _episode_summary(rows)
            entry["baselines"][name]["iqm"] = iqm([r["hole_seconds"] for r in rows])
            if name == reference:
                ref = [r["hole_seconds"] for r in rows]
                entry["p_fewer_hole_seconds_than_" + reference] = \
                    mean_probability_of_improvement(scores.reshape(-1, 1),
                                                    np.tile(ref, len(learned))[:, None])
                for summary, row in zip(entry["per_seed"], scores):
                    summary["minus_" + reference] = estimate(row - np.asarray(ref))
        out["scenarios"][scenario] = entry
    return out


def format_seed_report(report: dict) -> str:
    """Markdown tables: per training seed, and across seeds next to the baselines."""
    ref = report["reference"]
    labels = report["labels"]
    rows = []
    for scenario, e in report["scenarios"].items():
        cells = [scenario]
        for s in e["per_seed"]:
            d = s.get("minus_" + ref)
            diff = "" if d is None else format_estimate(d, "{:+.2f}") + "; "
            cells.append(f"{s['hole_seconds']:.2f} ({diff}{s['restored']}/{s['episodes']}, "
                         f"{s['collision_events']} coll.)")
        rows.append(cells)
    lines = [f"Per training seed: mean hole-seconds, its paired difference to {ref} over the "
             f"same seeds [95%], restored episodes, collision events.", ""]
    lines += markdown_table(["scenario", *labels], rows)
    rows = []
    for scenario, e in report["scenarios"].items():
        base = e["baselines"]
        others = ", ".join(f"{k} {v['hole_seconds']:.2f}" for k, v in base.items() if k != ref)
        refv = f"{base[ref]['hole_seconds']:.2f}" if ref in base else "-"
        p = e.get(f"p_fewer_hole_seconds_than_{ref}")
        rows.append([scenario, format_interval(e["mean"], "{:.2f}"),
                     format_interval(e["iqm"], "{:.2f}"), refv,
                     "-" if p is None else f"{p:.2f}", others])
    lines += [""] + markdown_table(["scenario", "learned mean [95%]", "learned IQM [95%]", ref,
                                    f"P(learned < {ref})", "baselines"], rows)
    return "\n".join(lines) + "\n"


__all__ = ["format_seed_report", "load_report", "seed_report"]
