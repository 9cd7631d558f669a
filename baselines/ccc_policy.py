"""The paper's consensus + NFTSM continuous coverage control (CCC) on swarm-env.

    python baselines/ccc_policy.py --eval                      # the paper's experiment
    python baselines/ccc_policy.py --eval --scenario several --episodes 20 --json out.json
    python baselines/ccc_policy.py --eval --plot figures/
    python baselines/ccc_policy.py --eval --scenario single --video ccc.mp4   # or .gif
    python baselines/ccc_policy.py --eval --scenario several --rows 10 --cols 10
    python baselines/ccc_policy.py --eval --scenario jammed --method distributed-ccc

``--eval`` runs the scenario (default ``paper``: eq. 31 start, formation, UAV 26 struck at
120 s once the formation has settled, repair by UAV 1), prints per-episode results, a
summary (mean and 95% interval) and, for ``paper``, the paper's figures next to ours.

JSON report keys: ``scenario``, ``env`` (the ``--rows``/``--cols`` env arguments, when
given), ``seeds``, ``settings`` (CCC planner settings),
``episodes`` (per episode: ``seed``, ``metrics`` = the env's episode metrics, ``plans`` =
every repair plan with ``t_b``, ``heading_deg``, ``leap_height``, ``xd``/``yd`` = [slope,
intercept] and ``zd`` = [t^2, t, 1] coefficients with t from the plan's ``t_start``,
``events`` = the planner's decisions, ``post_strike`` = hole-seconds, minimum distance and
maximum attitude after the first strike), ``summary`` (mean / ci_low / ci_high per metric)
and, for ``paper``, ``paper_comparison`` (rows of quantity, paper, ours, interpretation,
reproduces).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

from tqdm import tqdm

from swarm_env.cli import (
    ArgumentParser,
    add_grid_flags,
    add_output,
    check_outputs,
    grid_overrides,
    number_type,
    positive_int,
    run_cli,
)
from swarm_env.cli import seed as seed_type
from swarm_env.config import make_config
from swarm_env.evaluation.metrics import strike_summary, summarize_episodes
from swarm_env.evaluation.reproduction import format_rows, paper_comparison
from swarm_env.evaluation.runner import evaluate
from swarm_env.evaluation.stats import format_estimate, format_number
from swarm_env.evaluation.video import VIDEO_SUFFIXES
from swarm_env.policies import CCCSettings
from swarm_env.policies.registry import check_policy_name, make_policy
from swarm_env.scenarios import COMM_SCENARIOS, EVAL_SEEDS, SCENARIOS, get_scenario

METHODS = ("ccc", "distributed-ccc", "local-scripted", "no-repair")
"""The methods ``--method`` runs: CCC and the policies that fly its repair plans."""


def run(scenario: str = "paper", episodes: int = 1, seed: int = EVAL_SEEDS[0],
        json_path: str | None = None, plot_dir: str | None = None, progress: bool = True,
        control_dt: float = 0.1, quiet: bool = False, video: str | None = None,
        env: dict | None = None, method: str = "ccc") -> dict:
    """Evaluate CCC (or another ``method`` of the policy registry that plans repair
    flights: :data:`METHODS`) on ``episodes`` seeds of ``scenario``; return (and maybe save)
    the report (``env``: env arguments such as the grid, the report's ``env`` when given)."""
    get_scenario(scenario)
    check_policy_name(method)
    seeds = [seed + k for k in range(episodes)]
    env = dict(env or {})
    with tqdm(total=len(seeds), desc=f"{method} on {scenario}", file=sys.stderr,
              disable=not progress or episodes == 1) as bar:
        results = evaluate(lambda config, s: make_policy(method, config, seed=s), scenario,
                           seeds,
                           record_first=True, on_episode=lambda _: bar.update(),
                           control_dt=control_dt, **env)
    report = {
        "scenario": scenario,
        "method": method,
        **({"env": env} if env else {}),
        "seeds": seeds,
        "settings": dataclasses.asdict(CCCSettings()),
        "episodes": [{
            "seed": r.seed,
            "metrics": r.metrics,
            "plans": [p.to_dict() for p in r.plans],
            "events": r.events,
            "post_strike": {k: v for k, v in strike_summary(r).items() if k != "strikes"},
        } for r in results],
        "summary": summarize_episodes(results),
    }
    if scenario == "paper":
        report["paper_comparison"] = paper_comparison(results[0])
    if not quiet:
        _print_report(report, results)
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(report, indent=2, default=float))
        print(f"wrote {json_path}")
    if video:
        from swarm_env.evaluation.video import record_episode
        first = results[0]
        policy = make_policy(method, make_config(**first.env_kwargs), seed=first.seed)
        print(f"wrote {record_episode(policy, first.env_kwargs, first.seed, video)}")
    if plot_dir:
        from swarm_env.evaluation.plots import plot_episode
        paths = plot_episode(results[0], plot_dir, prefix=f"{scenario}_")
        print(f"wrote {len(paths)} figures to {plot_dir}")
    return report


def _print_report(report: dict, results) -> None:
    grid = report.get("env", {})
    on = f" on the {grid.get('rows', 6)} x {grid.get('cols', 6)} grid" if grid else ""
    print(f"{report['method']} on scenario '{report['scenario']}' "
          f"({get_scenario(report['scenario']).description}){on}")
    for ep in report["episodes"]:
        m = ep["metrics"]
        rec = ", ".join(format_number(s["reconfiguration_time"], "{:.1f}")
                        for s in m["strikes"])
        print(f"  seed {ep['seed']}: struck {[u for s in m['strikes'] for u in s['uavs']]}, "
              f"reconfiguration [{rec}] s, hole-seconds {m['hole_seconds']:.1f} "
              f"({m['hole_seconds_after_strike']:.1f} after the strike), min distance "
              f"{format_number(m['min_distance'], '{:.2f}')} m, collisions "
              f"{m['collision_events']}, final coverage {m['coverage_final']:.4f}")
        for p in ep["plans"]:
            print(f"    plan {p['uav']} -> slot {p['slot']}: t_b = {p['t_b']:.2f} s, "
                  f"heading {p['heading_deg']:.1f} deg, leap {p['leap_height']:.0f} m; "
                  f"{p['polynomials']}")
    print("summary (mean [95% interval]; no interval below 3 episodes):")
    for key, v in report["summary"].items():
        print(f"  {key:<28}{format_estimate(v)}")
    if "paper_comparison" in report:
        print("the paper's figures next to ours:")
        print(format_rows(report["paper_comparison"]))


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    parser = ArgumentParser(description="The paper's CCC reference policy on swarm-env")
    parser.add_argument("--eval", action="store_true",
                        help="run the evaluation (the paper's experiment by default)")
    parser.add_argument("--scenario", default="paper",
                        choices=sorted([*SCENARIOS, *COMM_SCENARIOS]),
                        help="strike or communication scenario (default: paper)")
    parser.add_argument("--method", default="ccc", choices=METHODS,
                        help="ccc (the centralised oracle, default), distributed-ccc, "
                             "local-scripted or no-repair")
    parser.add_argument("--episodes", type=positive_int, default=1,
                        help="episodes, on seeds --seed, --seed + 1, ... (default 1)")
    parser.add_argument("--seed", type=seed_type, default=EVAL_SEEDS[0],
                        help=f"first seed (default {EVAL_SEEDS[0]}, the first held-out seed)")
    add_output(parser, "--json", metavar="PATH", help="write the report as JSON")
    add_output(parser, "--plot", metavar="DIR", directory=True,
               help="write Fig. 4-12 style PNGs of episode 1")
    parser.add_argument("--control-dt", type=number_type(float, 0.0, strict=True, high=1.0),
                        default=0.1,
                        help="control period in s, in (0, 1] (default 0.1, the env's default)")
    add_output(parser, "--video", metavar="PATH", suffix=VIDEO_SUFFIXES,
               help="write the first episode as a video (.mp4 or .gif)")
    add_grid_flags(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv=None) -> dict | None:
    """Evaluate CCC (``--help``); returns the report."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not args.eval:
        parser.error("nothing to do: pass --eval")
    check_outputs(parser, args)
    return run(args.scenario, args.episodes, args.seed, args.json, args.plot,
               progress=not args.no_progress, control_dt=args.control_dt, video=args.video,
               env=grid_overrides(args), method=args.method)


if __name__ == "__main__":
    sys.exit(run_cli(main))
