"""The Fig. 13 comparison: every reconfiguration method on the same seeded strike scenarios.

``run_comparison`` runs each method on each scenario for ``episodes`` seeds and returns a
JSON-friendly report; ``format_table`` prints it;
:func:`swarm_env.evaluation.plots.plot_fig13` draws it.
Methods (``METHODS``): the paper's CCC, the whole-formation reassignment and its PSO, RRT
and direct-collocation planners (:mod:`swarm_env.policies.reconfiguration`), the consensus
law without repair, and any saved model (``model=PATH``: an SB3 zip, a BenchMARL checkpoint
or an RLlib checkpoint, :mod:`swarm_env.policies.models`; its method is its format's
name); any other name of the policy
registry (:mod:`swarm_env.policies.registry`) runs too.

Per episode (all from the env's episode metrics or the recorded trace):

- ``reconfiguration_time`` (s): mean over the episode's strikes of the env's per-strike
  reconfiguration time (strike to "no hole, coverage >= 0.99, and it stays so"); a strike
  never restored counts in ``unrestored`` and is left out of the mean.
- ``hole_seconds`` (slot-seconds) from the first strike on (the ``paper`` scenario's
  scattered start has holes before it); ``energy`` (integral of |U|^2 over the episode,
  all UAVs), ``min_distance`` (m) and ``collision_events``: the env's episode metrics.
- ``path_length`` (m): distance flown relative to the commanded formation motion
  (``p - v_f t``), summed over alive UAVs from the first strike to the end, so the cruise
  does not count; UAVs holding formation add their small jitter (the no-repair baseline
  shows it).
- ``restored_fraction``: the share of the episode's strikes restored;
  ``connected_fraction``: the env's share of steps with a connected communication graph.
- ``planning_time`` (s): wall time of the policy's ``act`` calls that made plans (the
  planner plus assignment; CCC's and the whole-formation planners' alike).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterable

import numpy as np

from swarm_env.config import make_config
from swarm_env.evaluation import stats
from swarm_env.evaluation.report import write_json
from swarm_env.evaluation.runner import EpisodeResult, run_scenario
from swarm_env.planning.pso import PSOSettings
from swarm_env.planning.rrt import RRTSettings
from swarm_env.policies.models import MODEL_FORMATS, model_format
from swarm_env.policies.registry import QUICK_PSO, check_policy_name, make_policy
from swarm_env.scenarios import EVAL_SEEDS, get_scenario

METHODS = ("ccc", "whole-formation", "pso", "rrt", "collocation", "no-repair")
FIG13_SCENARIOS = ("single", "several", "overload")  # the paper's three groups of bars
METRICS = ("reconfiguration_time", "hole_seconds", "path_length", "energy", "min_distance",
           "planning_time", "collision_events", "unrestored", "coverage_mean",
           "connected_fraction", "restored_fraction")
QUICK_DURATION = 25.0  # s per episode in quick mode (strikes at 5 s)


class TimedPolicy:
    """Wraps a policy and adds up the wall time of the ``act`` calls that made plans."""

    def __init__(self, policy):
        self.policy = policy
        self.planning_time = 0.0
        self.planning_calls = 0

    def reset(self, seed: int | None = None) -> None:
        """Reset the wrapped policy and the timer."""
        self.policy.reset(seed)
        self.planning_time = 0.0
        self.planning_calls = 0

    def act(self, observations, env):
        """The wrapped policy's actions; time the call if it planned."""
        before = len(getattr(self.policy, "history", ()))
        started = time.perf_counter()
        actions = self.policy.act(observations, env)
        elapsed = time.perf_counter() - started
        if len(getattr(self.policy, "history", ())) > before:
            self.planning_time += elapsed
            self.planning_calls += 1
        return actions

    def __getattr__(self, name):
        return getattr(self.policy, name)


def frame_path_length(result: EpisodeResult, formation_velocity) -> float:
    """Distance (m) flown relative to p - v_f t by alive UAVs after the first strike."""
    tr = result.trace.arrays()
    strikes = result.metrics["strikes"]
    t0 = strikes[0]["time"] if strikes else tr["time"][0]
    rel = tr["position"].copy()
    rel[..., :2] -= np.asarray(formation_velocity)[None, None, :] * tr["time"][:, None, None]
    step = np.linalg.norm(np.diff(rel, axis=0), axis=-1)  # (T-1, N)
    keep = (tr["time"][1:] > t0)[:, None] & tr["alive"][1:] & tr["alive"][:-1]
    return float(np.sum(np.where(keep, step, 0.0)))


def episode_row(method: str, result: EpisodeResult, timed: TimedPolicy,
                formation_velocity) -> dict:
    """The comparison metrics of one episode (module docstring) plus its plans."""
    m = result.metrics
    times = [s["reconfiguration_time"] for s in m["strikes"]]
    restored = [t for t in times if t is not None]
    plans = [{k: e[k] for k in ("time", "movers", "duration", "planning_time", "feasible")}
             for e in result.events if e.get("event") == "plan"]
    return {
        "method": method, "scenario": result.scenario, "seed": result.seed,
        "reconfiguration_time": float(np.mean(restored)) if restored else None,
        "strike_reconfiguration_times": times,
        "hole_seconds": m["hole_seconds_after_strike"],
        "path_length": frame_path_length(result, formation_velocity),
        "energy": m["energy"],
        "min_distance": m["min_distance"],
        "planning_time": timed.planning_time,
        "planning_calls": timed.planning_calls,
        "collision_events": m["collision_events"],
        "envelope_losses": m["crashed"] + m["out_of_bounds"],
        "unrestored": m["unrestored_strikes"],
        "strikes": len(times),
        "restored_fraction": (len(restored) / len(times)) if times else 1.0,
        "connected_fraction": m["connected_fraction"],
        "coverage_final": m["coverage_final"],
        "coverage_mean": m["coverage_mean"],
        "plans": plans,
    }


def run_comparison(methods: Iterable[str] = METHODS, scenarios: Iterable[str] = FIG13_SCENARIOS,
                   episodes: int = 1, seed: int = EVAL_SEEDS[0], quick: bool = False,
                   model: str | None = None, algo: str = "PPO",
                   on_episode: Callable[[dict], None] | None = None,
                   env: dict | None = None) -> dict:
    """Run every method on every scenario for seeds seed .. seed + episodes - 1.

    ``quick`` shortens episodes to ``QUICK_DURATION`` s and the PSO to 20 particles x 20
    iterations (for tests; the numbers are then not the paper's). ``model``: a saved model,
    added as the method of its format (``sb3``, ``benchmarl``, ``rllib``) unless one is in
    ``methods``. ``on_episode(row)`` is called after every episode (a
    progress bar). ``env``: env arguments every scenario is played with (``rows`` and
    ``cols``, say; the report's ``settings["env"]`` when given). Returns the report
    (``settings``, ``episodes``, ``summary``).
    """
    methods, scenarios = list(methods), list(scenarios)
    for name in scenarios:
        get_scenario(name)
    for name in methods:
        check_policy_name(name)
    if model is not None and not any(m in MODEL_FORMATS for m in methods):
        methods.append(model_format(model))
    if not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1 (got {episodes!r})")
    seeds = [seed + k for k in range(episodes)]
    overrides = dict(env or {})
    if quick:
        overrides["max_cycles"] = int(round(QUICK_DURATION / 0.1))
    rows = []
    loaded = {}  # a saved model's policy, loaded once
    for scenario in scenarios:
        for s in seeds:
            config = make_config(**get_scenario(scenario).env_kwargs(s, **overrides))
            for method in methods:
                if method in MODEL_FORMATS:  # load once, reuse
                    if method not in loaded:
                        loaded[method] = make_policy(method, config, model=model, algo=algo)
                    policy = loaded[method]
                else:
                    policy = make_policy(method, config, seed=s, quick=quick)
                timed = TimedPolicy(policy)
                result = run_scenario(timed, scenario, s, record=True, **overrides)
                row = episode_row(method, result, timed, config.formation_velocity)
                rows.append(row)
                if on_episode is not None:
                    on_episode(row)
    settings = {"methods": methods, "scenarios": scenarios, "seeds": seeds,
                "quick": quick, "model": model, "algo": algo if model else None,
                "pso": dataclasses.asdict(QUICK_PSO if quick else PSOSettings()),
                "rrt": dataclasses.asdict(RRTSettings())}
    if env:
        settings["env"] = dict(env)
    return {
        "settings": settings,
        "episodes": rows,
        "summary": summarize_rows(rows, methods, scenarios),
    }


def summarize_rows(rows: list[dict], methods: list[str],
                   scenarios: list[str]) -> dict[str, dict[str, dict]]:
    """method -> scenario -> metric -> :func:`~swarm_env.evaluation.stats.estimate`
    (``mean``, ``low``, ``high``, ``n``), plus episode, strike and restoration counts."""
    out: dict[str, dict[str, dict]] = {}
    for method in methods:
        out[method] = {}
        for scenario in scenarios:
            mine = [r for r in rows if r["method"] == method and r["scenario"] == scenario]
            entry: dict = {"episodes": len(mine),
                           "strikes": int(sum(r["strikes"] for r in mine))}
            entry.update(stats.summarize(mine, METRICS))
            entry["unrestored_total"] = int(sum(r["unrestored"] for r in mine))
            entry["collisions_total"] = int(sum(r["collision_events"] for r in mine))
            out[method][scenario] = entry
    return out


COLUMNS = (("reconfiguration_time", "reconf. time (s)", "{:.1f}"),
           ("hole_seconds", "hole-seconds", "{:.1f}"),
           ("path_length", "path (m)", "{:.0f}"),
           ("energy", "energy (1e3)", "{:.0f}"),
           ("min_distance", "min dist (m)", "{:.2f}"),
           ("planning_time", "planning (s)", "{:.3f}"))


EVALUATION_COLUMNS = (("coverage_mean", "coverage", "{:.4f}"),
                      ("hole_seconds", "hole-seconds", "{:.1f}"),
                      ("reconfiguration_time", "reconf. time (s)", "{:.1f}"),
                      ("min_distance", "min dist (m)", "{:.2f}"),
                      ("collision_events", "collisions", "{:.2f}"),
                      ("energy", "energy (1e3)", "{:.0f}"))


COMM_COLUMNS = (("hole_seconds", "hole-seconds", "{:.1f}"),
                ("restored_fraction", "restored", "{:.2f}"),
                ("collision_events", "collisions", "{:.2f}"),
                ("connected_fraction", "connected", "{:.2f}"),
                ("reconfiguration_time", "reconf. time (s)", "{:.1f}"))
"""The columns of the communication scenarios' table (docs/communication.md)."""


def format_table(report: dict, columns=COLUMNS) -> str:
    """Plain-text table: mean [95% interval] per method and scenario, plus restorations.

    ``columns``: (metric, title, format) triples, :data:`COLUMNS` (the Fig. 13 comparison),
    :data:`EVALUATION_COLUMNS` (learned policies against the baselines) or
    :data:`COMM_COLUMNS` (the communication scenarios). Intervals as
    :func:`~swarm_env.evaluation.stats.format_estimate` prints them (none below 3 episodes).
    """
    lines = []
    wide = max([10, *(len(name) + 1 for name in report["settings"]["scenarios"])])
    header = f"{'scenario':<{wide}}{'method':<17}" + "".join(f"{title:>22}" for _, title, _ in
                                                         columns) + f"{'restored':>10}"
    lines.append(header)
    lines.append("-" * len(header))
    summary = report["summary"]
    for scenario in report["settings"]["scenarios"]:
        for method in report["settings"]["methods"]:
            entry = summary[method][scenario]
            cells = []
            for key, _, fmt in columns:
                scale = 1e-3 if key == "energy" else 1.0
                text = stats.format_estimate(entry[key], fmt, scale)
                cells.append(f" {'-' if text == 'n/a' else text:>21}")
            restored = entry["strikes"] - entry["unrestored_total"]
            lines.append(f"{scenario:<{wide}}{method:<17}" + "".join(cells)
                         + f"{restored:>6}/{entry['strikes']}")
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


def run_and_report(methods, scenarios, episodes: int, seed: int, *, quick: bool = False,
                   model: str | None = None, algo: str = "PPO", columns=COLUMNS,
                   title: str = "comparison", json_path: str | None = None,
                   plot_path: str | None = None, video_path: str | None = None,
                   progress: bool = True, quiet: bool = False, env: dict | None = None) -> dict:
    """What ``baselines/compare.py`` and ``agents/evaluate.py`` do: :func:`run_comparison`
    with a progress bar, the table on stdout, and optionally the report as JSON, a Fig. 13
    style PNG (with :data:`COMM_COLUMNS`: the communication panels, ``plots.plot_comm``)
    and one video per method (first scenario, first seed); ``env``: env
    arguments of every scenario (the grid); returns the report."""
    import sys

    from tqdm import tqdm

    methods = list(methods)
    total = len(scenarios) * episodes * (len(methods) + (
        model is not None and not any(m in MODEL_FORMATS for m in methods)))
    with tqdm(total=total, desc=title, disable=not progress, file=sys.stderr) as bar:
        def tick(row):
            bar.set_postfix_str(f"{row['scenario']} {row['method']} seed {row['seed']}")
            bar.update()

        report = run_comparison(methods, scenarios, episodes, seed, quick, model, algo,
                                on_episode=tick, env=env)
    if not quiet:
        print(f"{title} over seeds {report['settings']['seeds']}"
              f"{' (quick mode)' if quick else ''}: mean [95% interval]")
        print(format_table(report, columns), end="")
    if json_path:
        write_json(json_path, report)
    if plot_path:
        from swarm_env.evaluation import plots
        draw = plots.plot_comm if columns is COMM_COLUMNS else plots.plot_fig13
        print(f"wrote {draw(report, plot_path)}")
    if video_path:
        for path in record_methods(report["settings"]["methods"], scenarios[0], seed,
                                   video_path, model=model, algo=algo, env=env):
            print(f"wrote {path}")
    return report


def record_methods(methods, scenario: str, seed: int, path, model: str | None = None,
                   algo: str = "PPO", env: dict | None = None, **options) -> list:
    """One video per method of ``scenario`` with ``seed`` (the policy registry's names,
    ``sb3`` with ``model``; ``env``: env arguments such as the grid), written to ``path``
    with ``_<method>`` added; the paths."""
    from swarm_env.evaluation.video import method_video_path, record_scenario

    env = dict(env or {})
    config = make_config(**get_scenario(scenario).env_kwargs(seed, **env))
    return [record_scenario(make_policy(method, config, seed=seed, model=model, algo=algo),
                            scenario, seed, method_video_path(path, method), env, **options)
            for method in methods]
