"""Helpers shared by the command-line scripts in ``baselines/``, ``agents/``, ``bench/`` and
``tools/`` (the package's top layer: no module of the package imports this one).

The rule for every script: a user error (a bad flag, a bad value, a missing or corrupt
file, an output path that cannot be written) is one line ``error: ...`` on stderr and exit
status 2, never a traceback. argparse does that for flags (the number types below apply
the same range rules as every ``validate()``, :mod:`swarm_env.validation`); :func:`run_cli`
does it for the errors the library raises (``ValueError``, ``TypeError``, ``OSError``,
``ImportError`` of a missing extra), and :func:`check_output` checks output paths before
any work starts. Set ``SWARM_ENV_DEBUG=1`` to get the traceback instead.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from swarm_env.evaluation.video import VIDEO_SUFFIXES
from swarm_env.policies.sb3 import ALGORITHMS
from swarm_env.sim.engine import MAX_SEED
from swarm_env.validation import describe_range, in_range

USER_ERRORS = (ValueError, TypeError, OSError, ImportError)


def number_type(kind: type, low: float, strict: bool = False,
                high: float | None = None) -> Callable[[str], float]:
    """An argparse type: text -> ``kind`` (int or float) >= ``low`` (> ``low`` if
    ``strict``) and <= ``high`` when given."""
    noun = "an integer" if kind is int else "a number"

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {noun}, got {text!r}") from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if not in_range(value, low, high, low_open=strict):
            raise argparse.ArgumentTypeError(
                f"must be {describe_range(low, high, low_open=strict)}, got {text}")
        return value

    parse.__name__ = f"{'positive' if strict or low > 0 else 'non_negative'}_{kind.__name__}"
    return parse


positive_int = number_type(int, 1)
"""argparse type: an integer >= 1."""
non_negative_int = number_type(int, 0)
"""argparse type: an integer >= 0."""
positive_float = number_type(float, 0.0, strict=True)
"""argparse type: a finite number > 0."""
non_negative_float = number_type(float, 0.0)
"""argparse type: a finite number >= 0."""
seed = number_type(int, 0, high=MAX_SEED)
"""argparse type: a seed, an integer in [0, 2**63 - 1]."""


def check_output(parser: argparse.ArgumentParser, flag: str, path: str | None,
                 suffix: str | tuple[str, ...] | None = None, directory: bool = False) -> None:
    """``parser.error`` unless ``path`` (the value of ``flag``) can be written: its folder
    exists or can be made and is writable, it is not a folder (unless ``directory``) and it
    ends in ``suffix`` (one of them, when a tuple)."""
    if path is None:
        return
    target = Path(path)
    suffixes = (suffix,) if isinstance(suffix, str) else suffix
    if suffixes and not directory and target.suffix.lower() not in suffixes:
        parser.error(f"{flag} must name a {' or '.join(suffixes)} file, got {path!r}")
    if target.exists() and target.is_dir() != directory:
        parser.error(f"{flag}: {path!r} is {'not ' if directory else ''}a folder")
    folder = target if directory else target.parent
    try:  # the only sure test is to write: a probe file in the (new) folder
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write-check-"):
            pass
    except OSError as exc:
        parser.error(f"{flag}: cannot write to {path!r} ({exc.strerror or exc})")
    if target.exists() and not os.access(target, os.W_OK):
        parser.error(f"{flag}: {path!r} is not writable")


def add_grid_flags(parser) -> None:
    """``--rows`` and ``--cols``: the formation grid every scenario is played on (default
    the env's 6 x 6); :func:`grid_overrides` reads them."""
    parser.add_argument("--rows", type=positive_int, default=None,
                        help="formation grid rows (default 6)")
    parser.add_argument("--cols", type=positive_int, default=None,
                        help="formation grid columns (default 6)")


def grid_overrides(args: argparse.Namespace) -> dict:
    """The env arguments of the ``--rows``/``--cols`` flags that were given."""
    return {k: getattr(args, k) for k in ("rows", "cols") if getattr(args, k) is not None}


def add_comparison_flags(parser: argparse.ArgumentParser, plot_help: str) -> None:
    """The flags every comparison script shares: ``--model``/``--algo`` (an SB3 model as
    method 'sb3'), ``--json``, ``--plot`` (a PNG), ``--video`` and ``--no-progress``;
    :func:`check_comparison_flags` checks them."""
    parser.add_argument("--model", metavar="PATH",
                        help="an SB3 model file to add as method 'sb3' (pickle: trusted only)")
    parser.add_argument("--algo", default="PPO", choices=ALGORITHMS,
                        help="SB3 algorithm of --model (default PPO)")
    parser.add_argument("--json", metavar="PATH", help="write the report as JSON")
    parser.add_argument("--plot", metavar="PATH", help=plot_help)
    parser.add_argument("--video", metavar="PATH", help="one episode per method (first "
                        "scenario, first seed) as PATH_<method>.mp4 or .gif")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def check_comparison_flags(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """``parser.error`` for a ``--model`` that is not a file or an output that cannot be
    written (the flags of :func:`add_comparison_flags`)."""
    if args.model is not None and not Path(args.model).is_file() and \
            not Path(args.model + ".zip").is_file():
        parser.error(f"--model: no file at {args.model}")
    check_output(parser, "--json", args.json)
    check_output(parser, "--plot", args.plot, suffix=".png")
    check_output(parser, "--video", args.video, suffix=VIDEO_SUFFIXES)


def run_cli(main: Callable[[list[str] | None], object], argv: list[str] | None = None) -> int:
    """Call ``main(argv)``; turn a user error into ``error: ...`` on stderr and status 2."""
    try:
        main(argv)
    except USER_ERRORS as exc:
        if os.environ.get("SWARM_ENV_DEBUG"):
            raise
        message = " ".join(str(exc).split()) or type(exc).__name__
        print(f"error: {message} (SWARM_ENV_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


__all__ = ["USER_ERRORS", "add_comparison_flags", "add_grid_flags", "check_comparison_flags",
           "check_output", "grid_overrides", "non_negative_float", "non_negative_int",
           "number_type", "positive_float", "positive_int", "run_cli", "seed"]
