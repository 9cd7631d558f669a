"""Train BenchMARL's MAPPO, IPPO and MASAC over training seeds and score them against CCC.

    python agents/marl_benchmark.py --out runs/marl                 # 3 algorithms x 5 seeds
    python agents/marl_benchmark.py --out runs/marl --algorithms mappo --seeds 0 1 \\
        --frames 4800 --episodes 2 --report docs/benchmark_table.md

Each run (algorithm, training seed) trains for ``--frames`` env steps on the training
distribution (BenchMARL task ``swarm/train``), is scored on the sample-efficiency curve
during training and, at the end, on ``--episodes`` held-out seeds (from 10000) of every
``--scenarios`` scenario through the same episode loop as ``agents/evaluate.py``, next to
CCC, no-repair and scripted on the same seeds. Runs are resumable: a finished run leaves
``OUT/runs/<algorithm>_seed<k>/result.json`` and is skipped, an interrupted one restarts
from its last checkpoint; run the same command again to go on. Writes ``OUT/marl_eval.json``
(marl-eval's raw format), ``OUT/report.json``, ``OUT/report.md`` (IQM and mean with
stratified-bootstrap 95 % intervals over training seeds, probability of improvement over
CCC) and PNG plots under ``OUT/`` unless ``--report``/``--plots`` say elsewhere.
Needs the ``marl`` extra (``pip install 'swarm-env[marl]'``).
"""

from __future__ import annotations

import os
import sys

from swarm_env.cli import ArgumentParser, add_output, check_outputs, positive_int, run_cli
from swarm_env.cli import seed as seed_type
from swarm_env.scenarios import EVAL_SEEDS, SCENARIOS
from swarm_env.training.benchmarl.benchmark import (
    ALGORITHMS,
    DEFAULT_SEEDS,
    SUITE,
    BenchmarkSettings,
)

DEFAULT_FRAMES = BenchmarkSettings.frames


def run(settings: BenchmarkSettings, out: str, report: str | None = None,
        plots: str | None = None, progress: bool = True) -> dict:
    """Run (or resume) the benchmark of ``settings`` in ``out``; write the report files."""
    import swarm_env.benchmarl  # noqa: F401  (registers the BenchMARL task swarm/train)
    from swarm_env.training.benchmarl.benchmark import run_benchmark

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
               help="folder of the runs and reports (default runs/marl)")
    p.add_argument("--algorithms", nargs="+", choices=ALGORITHMS, default=list(ALGORITHMS),
                   help="BenchMARL algorithms (default: mappo ippo masac)")
    p.add_argument("--seeds", nargs="+", type=seed_type, default=list(DEFAULT_SEEDS),
                   help="training seeds (default 0 1 2 3 4)")
    p.add_argument("--frames", type=positive_int, default=DEFAULT_FRAMES,
                   help=f"env steps per run, a multiple of --frames-per-batch "
                        f"(default {DEFAULT_FRAMES})")
    p.add_argument("--frames-per-batch", type=positive_int,
                   default=BenchmarkSettings.frames_per_batch,
                   help=f"frames per BenchMARL iteration, a multiple of --envs "
                        f"(default {BenchmarkSettings.frames_per_batch})")
    p.add_argument("--envs", type=positive_int, default=BenchmarkSettings.n_envs,
                   help=f"swarms collected side by side (default {BenchmarkSettings.n_envs})")
    p.add_argument("--scenarios", nargs="+", choices=sorted(SCENARIOS), default=list(SUITE),
                   help="held-out scenarios (default: " + " ".join(SUITE) + ")")
    p.add_argument("--episodes", type=positive_int, default=BenchmarkSettings.episodes,
                   help=f"held-out seeds per scenario (default {BenchmarkSettings.episodes})")
    p.add_argument("--eval-seed", type=seed_type, default=EVAL_SEEDS[0],
                   help="first held-out seed (10000)")
    p.add_argument("--curve-points", type=positive_int,
                   default=BenchmarkSettings.curve_points,
                   help="evaluations during training (default "
                        f"{BenchmarkSettings.curve_points})")
    p.add_argument("--curve-episodes", type=positive_int,
                   default=BenchmarkSettings.curve_episodes,
                   help="held-out seeds per scenario at each curve point (default "
                        f"{BenchmarkSettings.curve_episodes})")
    p.add_argument("--rows", type=positive_int, default=BenchmarkSettings.rows,
                   help=f"formation grid rows, training and evaluation (default "
                        f"{BenchmarkSettings.rows})")
    p.add_argument("--cols", type=positive_int, default=BenchmarkSettings.cols,
                   help=f"formation grid columns (default {BenchmarkSettings.cols})")
    p.add_argument("--task", choices=("train", "wrapped"), default="train",
                   help="train: the native TorchRL env (default); wrapped: TorchRL's "
                        "PettingZoo wrapper around parallel_env")
    add_output(p, "--report", metavar="PATH", suffix=".md",
               help="the markdown report (default OUT/report.md)")
    add_output(p, "--plots", metavar="DIR", directory=True,
               help="folder of the PNG plots (default OUT)")
    p.add_argument("--no-progress", action="store_true", help="no progress lines")
    return p


def main(argv=None) -> dict:
    """Run or resume the benchmark (``--help``); returns the results."""
    p = build_parser()
    args = p.parse_args(argv)
    if args.no_progress:
        os.environ["TQDM_DISABLE"] = "1"  # BenchMARL's progress bar
    check_outputs(p, args)
    settings = BenchmarkSettings(
        algorithms=tuple(args.algorithms), seeds=tuple(args.seeds), frames=args.frames,
        frames_per_batch=args.frames_per_batch, n_envs=args.envs,
        scenarios=tuple(args.scenarios), episodes=args.episodes, eval_seed=args.eval_seed,
        curve_points=args.curve_points, curve_episodes=args.curve_episodes, task=args.task,
        rows=args.rows, cols=args.cols)
    try:
        settings.validate()
    except ValueError as exc:
        p.error(str(exc))
    return run(settings, args.out, args.report, args.plots, progress=not args.no_progress)


if __name__ == "__main__":
    sys.exit(run_cli(main))
