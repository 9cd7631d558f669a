"""Train BenchMARL's MAPPO, IPPO and MASAC over training seeds and score them against CCC.

    python agents/marl_benchmark.py --out runs/marl                 # 3 algorithms x 5 seeds
    python agents/marl_benchmark.py --out runs/marl --algorithms ippo --seeds 0 \\
        --task repair_one --frames 600000
    python agents/marl_benchmark.py --out runs/marl_v1 --task train  # the first round's

Each run (algorithm, training seed) trains for ``--frames`` env steps on a BenchMARL task
(default ``swarm/repair_suite``, the top of the repair ladder, with its tuned recipe;
``--task train`` is the first round's task with its settings), is scored on the
sample-efficiency curve during training (validation seeds from 20000 for the repair
tasks) and, at the end, on the validation seeds (model selection) and on ``--episodes``
held-out seeds (from 10000) of every ``--scenarios`` scenario through the same episode loop
as ``agents/evaluate.py``, next to CCC, no-repair, scripted and guidance on the same
seeds. A flag given overrides the recipe's value; the others are the task's recipe. Runs
are resumable: a finished run leaves ``OUT/runs/<algorithm>_seed<k>/result.json`` and is
skipped, an interrupted one restarts from its last checkpoint that loads; run the same
command again to go on (with the same settings: a run made with others is refused).
Writes ``OUT/marl_eval.json`` (marl-eval's raw format), ``OUT/report.json``,
``OUT/report.md`` (IQM and mean with stratified-bootstrap 95 % intervals over training
seeds, probability of improvement over CCC, the model selection on validation seeds) and
PNG plots under ``OUT/`` unless ``--report``/``--plots`` say elsewhere.
Needs the ``marl`` extra (``pip install 'swarm-env[marl]'``).
"""

from __future__ import annotations

import dataclasses
import sys

from swarm_env.cli import ArgumentParser, add_output, check_outputs, positive_int, run_cli
from swarm_env.cli import seed as seed_type
from swarm_env.scenarios import COMM_SCENARIOS, EVAL_SEEDS, SCENARIOS
from swarm_env.training.benchmarl.benchmark import (
    ALGORITHMS,
    DEFAULT_SEEDS,
    REPAIR_TASK_NAMES,
    SUITE,
    BenchmarkSettings,
)

TUNED = BenchmarkSettings.tuned()
LEGACY = BenchmarkSettings()
FLAGS = {"frames": "frames", "frames_per_batch": "frames_per_batch", "envs": "n_envs",
         "scenarios": "scenarios", "episodes": "episodes", "eval_seed": "eval_seed",
         "curve_points": "curve_points", "curve_episodes": "curve_episodes",
         "rows": "rows", "cols": "cols", "torch_threads": "torch_threads"}
"""Flag (argparse dest) -> the BenchmarkSettings field it overrides."""


def _defaults(what: str) -> str:
    """'(repair tasks: X; train: Y)' of a settings field for the help text."""
    tuned, legacy = getattr(TUNED, what), getattr(LEGACY, what)
    return f"(the recipe's: {tuned} on the repair tasks, {legacy} on train)" \
        if tuned != legacy else f"(default {tuned})"


def run(settings: BenchmarkSettings, out: str, report: str | None = None,
        plots: str | None = None, progress: bool = True) -> dict:
    """Run (or resume) the benchmark of ``settings`` in ``out``; write the report files."""
    import swarm_env.benchmarl  # noqa: F401  (registers the BenchMARL swarm tasks)
    from swarm_env.training.benchmarl.benchmark import run_benchmark
    from swarm_env.training.benchmarl.experiments import progress_bar

    with progress_bar(shown=progress):
        results = run_benchmark(settings, out, progress=print if progress else None)
    from swarm_env.training.benchmarl.report import write_report
    paths = write_report(results, out, report_path=report, plot_dir=plots)
    if progress:
        for path in paths:
            print(f"wrote {path}")
    return results


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    p = ArgumentParser(description=__doc__.splitlines()[0])
    add_output(p, "--out", default="runs/marl", directory=True,
               help="folder of the runs and reports (default runs/marl); a rerun "
                    "unpickles the checkpoints found there: trusted folders only")
    p.add_argument("--task", choices=("train", "wrapped", *REPAIR_TASK_NAMES),
                   default="repair_suite",
                   help="repair_one ... repair_suite: the repair ladder, with its tuned "
                        "recipe (default repair_suite); repair_local: local information "
                        "over degraded links, a graph network scored against distributed "
                        "CCC; train: the first round's task and "
                        "settings; wrapped: train through TorchRL's PettingZoo wrapper")
    p.add_argument("--algorithms", nargs="+", choices=ALGORITHMS, default=list(ALGORITHMS),
                   help="BenchMARL algorithms (default: mappo ippo masac)")
    p.add_argument("--seeds", nargs="+", type=seed_type, default=list(DEFAULT_SEEDS),
                   help="training seeds (default 0 1 2 3 4)")
    p.add_argument("--frames", type=positive_int, default=None,
                   help="env steps per run, a multiple of --frames-per-batch "
                        + _defaults("frames"))
    p.add_argument("--frames-per-batch", type=positive_int, default=None,
                   help="frames per BenchMARL iteration, a multiple of --envs "
                        + _defaults("frames_per_batch"))
    p.add_argument("--envs", type=positive_int, default=None,
                   help="swarms collected side by side " + _defaults("n_envs"))
    p.add_argument("--scenarios", nargs="+", choices=sorted([*SCENARIOS, *COMM_SCENARIOS]),
                   default=None,
                   help="held-out scenarios (default: " + " ".join(SUITE) + "; "
                        "repair_local: lossy delayed jammed partitioned)")
    p.add_argument("--episodes", type=positive_int, default=None,
                   help="held-out seeds per scenario " + _defaults("episodes"))
    p.add_argument("--eval-seed", type=seed_type, default=None,
                   help=f"first held-out seed (default {EVAL_SEEDS[0]})")
    p.add_argument("--curve-points", type=positive_int, default=None,
                   help="evaluations during training " + _defaults("curve_points"))
    p.add_argument("--curve-episodes", type=positive_int, default=None,
                   help="seeds per scenario at each curve point " + _defaults("curve_episodes"))
    p.add_argument("--rows", type=positive_int, default=None,
                   help=f"formation grid rows, training and evaluation (default "
                        f"{BenchmarkSettings.rows})")
    p.add_argument("--cols", type=positive_int, default=None,
                   help=f"formation grid columns (default {BenchmarkSettings.cols})")
    p.add_argument("--torch-threads", type=positive_int, default=None,
                   help="torch's threads while training (default 1: the documented runs' "
                        "numbers, and two runs side by side on 2 cores; 2 makes one run's "
                        "update about 1.5x faster on 2 cores, with other bits)")
    add_output(p, "--report", metavar="PATH", suffix=".md",
               help="the markdown report (default OUT/report.md)")
    add_output(p, "--plots", metavar="DIR", directory=True,
               help="folder of the PNG plots (default OUT)")
    p.add_argument("--no-progress", action="store_true", help="no progress lines")
    return p


def settings_of(args) -> BenchmarkSettings:
    """The task's recipe with the flags given on top."""
    base = BenchmarkSettings.tuned(args.task) if args.task in REPAIR_TASK_NAMES else LEGACY
    given = {field: getattr(args, flag) for flag, field in FLAGS.items()
             if getattr(args, flag) is not None}
    if "scenarios" in given:
        given["scenarios"] = tuple(given["scenarios"])
    return dataclasses.replace(base, task=args.task, algorithms=tuple(args.algorithms),
                               seeds=tuple(args.seeds), **given)


def main(argv=None) -> dict:
    """Run or resume the benchmark (``--help``); returns the results."""
    p = build_parser()
    args = p.parse_args(argv)
    check_outputs(p, args)
    settings = settings_of(args)
    try:
        settings.validate()
    except ValueError as exc:
        p.error(str(exc))
    return run(settings, args.out, args.report, args.plots, progress=not args.no_progress)


if __name__ == "__main__":
    sys.exit(run_cli(main))
