"""Per-training-seed results and across-seed intervals from agents/evaluate.py JSON reports.

    python agents/seed_table.py --learned runs/eval_s0.json runs/eval_s1.json \\
        runs/eval_s2.json --baselines runs/eval_baselines.json --json seeds.json

Each ``--learned`` report is one training seed's model (``--model``, method ``sb3``) on the
same scenarios and held-out seeds as the ``--baselines`` report. Prints a markdown table per
training seed (mean hole-seconds, its paired difference to CCC with a 95% interval,
restored episodes, collision events; ``--labels`` names the columns) and one across seeds:
mean and IQM with stratified-bootstrap 95% intervals, the probability that the learned
policy leaves fewer hole-seconds than CCC on an episode, and the baselines.
"""

from __future__ import annotations

import sys

from swarm_env.cli import ArgumentParser, add_input, add_output, check_outputs, run_cli
from swarm_env.evaluation.report import write_json
from swarm_env.evaluation.seed_report import format_seed_report, load_report, seed_report


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    p = ArgumentParser(description=__doc__.splitlines()[0])
    add_input(p, "--learned", nargs="+", required=True, metavar="JSON",
              help="one evaluate.py --json report per training seed")
    add_input(p, "--baselines", required=True, metavar="JSON",
              help="evaluate.py --json report of the baselines on the same seeds")
    p.add_argument("--labels", nargs="+", metavar="NAME",
                   help="column names of the --learned reports (default: seed 0, seed 1, ...)")
    add_output(p, "--json", help="write the report as JSON here")
    return p


def main(argv=None) -> dict:
    """Print the seed table (``--help``); returns the report."""
    p = build_parser()
    args = p.parse_args(argv)
    check_outputs(p, args)
    report = seed_report([load_report(f) for f in args.learned], load_report(args.baselines),
                         labels=args.labels)
    print(format_seed_report(report), end="")
    if args.json:
        write_json(args.json, report)
    return report


if __name__ == "__main__":
    sys.exit(run_cli(main))
