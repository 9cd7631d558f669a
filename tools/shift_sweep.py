"""The scripted sweeps behind the shift layer's defaults, on validation seeds (20000+).

    python tools/shift_sweep.py --episodes 4                      # shift rules vs guidance
    python tools/shift_sweep.py --episodes 4 --settings '{"cruise_climb": 0}' '{}'

Each line: a variant of :class:`swarm_env.policies.scripted.ScriptedShiftPolicy` (``--settings``:
ShiftSettings fields as JSON, guidance alone; without it: guidance alone and the shift rule
with margins 0, -1 and -3 s) and, per scenario, mean hole-seconds after the strike /
unrestored strikes / collision events over the first ``--episodes`` validation seeds.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from swarm_env.cli import ArgumentParser, positive_int, run_cli
from swarm_env.config import make_config
from swarm_env.envs.layers.shift import ShiftSettings
from swarm_env.evaluation.runner import run_scenario
from swarm_env.policies.scripted import ScriptedShiftPolicy
from swarm_env.scenarios import SCENARIOS, VALIDATION_SEEDS, get_scenario

RULES = [("guidance only", {"shifts": False}), ("shift rule, margin 0 s", {"margin": 0.0}),
         ("shift rule, margin -1 s", {"margin": -1.0}),
         ("shift rule, margin -3 s", {"margin": -3.0})]


def _settings(parser: argparse.ArgumentParser, text: str) -> ShiftSettings:
    """The ShiftSettings of one --settings JSON object; a parser error naming it if bad."""
    try:
        return ShiftSettings.from_json(json.loads(text))
    except (ValueError, TypeError) as exc:
        parser.error(f"--settings {text!r}: {exc}")


def build_parser() -> ArgumentParser:
    """The command line (``--help``)."""
    p = ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", nargs="+", choices=sorted(SCENARIOS),
                   default=["single", "several", "cluster", "leading", "overload", "repeated"])
    p.add_argument("--episodes", type=positive_int, default=4, help="validation seeds")
    p.add_argument("--settings", nargs="+", metavar="JSON",
                   help="ShiftSettings variants (guidance alone), e.g. '{\"cruise_climb\": 0}'")
    return p


def main(argv=None) -> None:
    """Run the sweep and print one line per variant."""
    p = build_parser()
    args = p.parse_args(argv)
    if args.settings:
        variants = [(text, {"settings": _settings(p, text), "shifts": False})
                    for text in args.settings]
    else:
        variants = RULES
    for label, kwargs in variants:
        cells = []
        for scenario in args.scenarios:
            metrics = []
            for seed in VALIDATION_SEEDS[:args.episodes]:
                config = make_config(**get_scenario(scenario).env_kwargs(seed))
                metrics.append(run_scenario(ScriptedShiftPolicy(config, **kwargs), scenario,
                                            seed).metrics)
            holes = np.mean([m["hole_seconds_after_strike"] for m in metrics])
            cells.append(f"{scenario} {holes:.1f}"
                         f"/{sum(m['unrestored_strikes'] for m in metrics)}"
                         f"/{sum(m['collision_events'] for m in metrics)}")
        print(f"{label}: " + " | ".join(cells), flush=True)


if __name__ == "__main__":
    sys.exit(run_cli(main))
