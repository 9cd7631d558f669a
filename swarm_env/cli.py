"""Helpers shared by the command-line scripts in ``baselines/``, ``agents/``, ``bench/`` and
``tools/`` (the package's top layer: no module of the package imports this one).

The rule for every script: a user error (a bad flag, a bad value, a missing or corrupt
file, an output path that cannot be written) is one line ``<script>: error: ...`` on
stderr and exit status 2, never a traceback. Every script builds its parser with
:class:`ArgumentParser` (one line, without argparse's usage block) in a
``build_parser()`` function, so that the tests can generate bad values for every flag
(tests/test_campaign_cli.py); the number types below carry their range for that and apply
the same rules as every ``validate()`` (:mod:`swarm_env.validation`). :func:`run_cli`
does the same for the errors the library raises (``ValueError``, ``TypeError``,
``OSError``, ``ImportError`` of a missing extra), and :func:`check_outputs` checks the
output paths declared with :func:`add_output` before any work starts (creating nothing).
Set ``SWARM_ENV_DEBUG=1`` to get the traceback instead.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from swarm_env.evaluation.video import VIDEO_SUFFIXES
from swarm_env.policies.sb3 import ALGORITHMS
from swarm_env.sim.inputs import MAX_SEED
from swarm_env.validation import describe_range, in_range

USER_ERRORS = (ValueError, TypeError, OSError, ImportError)


def one_line(message: object) -> str:
    """``message`` as text on one line (newlines and runs of spaces become one space)."""
    return " ".join(str(message).split())


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser with the scripts' error rule: a flag error is one line
    ``<prog>: error: <message>`` on stderr and exit status 2 (argparse prints its usage
    block first; ``--help`` shows it here)."""

    def error(self, message: str):
        """Print ``message`` as one error line and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {one_line(message)}\n")


def number_type(kind: type, low: float, strict: bool = False,
                high: float | None = None) -> Callable[[str], float]:
    """An argparse type: text -> ``kind`` (int or float) >= ``low`` (> ``low`` if
    ``strict``) and <= ``high`` when given; the range is kept on the function
    (``kind``, ``low``, ``strict``, ``high``)."""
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
    parse.kind, parse.low, parse.strict, parse.high = kind, low, strict, high
    return parse


def number_list(kind: type, low: float, strict: bool = False,
                high: float | None = None) -> Callable[[str], list]:
    """An argparse type: comma-separated numbers (``1,64,256``), each one as
    :func:`number_type` of the same arguments wants it; at least one."""
    item = number_type(kind, low, strict, high)

    def parse(text: str) -> list:
        parts = [part.strip() for part in text.split(",") if part.strip()]
        if not parts:
            raise argparse.ArgumentTypeError(f"expected comma-separated numbers like "
                                             f"1,64,256, got {text!r}")
        return [item(part) for part in parts]

    parse.__name__ = f"{item.__name__}_list"
    parse.kind, parse.low, parse.strict, parse.high = kind, low, strict, high
    parse.separator = ","
    return parse


def choice_list(choices: Sequence[str], none: str | None = None) -> Callable[[str], list]:
    """An argparse type: comma-separated names among ``choices`` (``none``, when given,
    alone stands for the empty list); at least one."""
    words = ", ".join(choices) + (f" or {none!r} alone" if none else "")

    def parse(text: str) -> list[str]:
        names = [name for name in text.split(",") if name]
        if none is not None and names == [none]:
            return []
        if not names or set(names) - set(choices):
            raise argparse.ArgumentTypeError(f"expected comma-separated names among "
                                             f"{words}, got {text!r}")
        return names

    parse.__name__ = "name_list"
    parse.choices = tuple(choices)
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


@dataclass(frozen=True)
class OutputRule:
    """What an output flag must name: a file ending in one of ``suffixes`` (any when
    empty), or a folder."""

    suffixes: tuple[str, ...] = ()
    directory: bool = False


def add_output(parser, *flags: str, suffix: str | Iterable[str] | None = None,
               directory: bool = False, **kwargs) -> argparse.Action:
    """``parser.add_argument(*flags, **kwargs)`` for a path the script writes:
    :func:`check_outputs` probes it before the work starts (``suffix``: the file name's
    ending or endings; ``directory``: a folder)."""
    action = parser.add_argument(*flags, **kwargs)
    suffixes = () if suffix is None else (suffix,) if isinstance(suffix, str) else tuple(suffix)
    action.output = OutputRule(suffixes, directory)
    return action


def add_input(parser, *flags: str, **kwargs) -> argparse.Action:
    """``parser.add_argument(*flags, **kwargs)`` for a file the script reads (the CLI
    tests give it missing, empty and corrupt files)."""
    action = parser.add_argument(*flags, **kwargs)
    action.input = True
    return action


def flag_name(action: argparse.Action) -> str:
    """The longest option string of ``action`` (``--output`` rather than ``-o``)."""
    return max(action.option_strings, key=len) if action.option_strings else action.dest


def check_outputs(parser: argparse.ArgumentParser, args: argparse.Namespace,
                  dests: Iterable[str] | None = None) -> None:
    """:func:`check_output` for every flag declared with :func:`add_output` that has a
    value (only those whose ``dest`` is in ``dests``, when given)."""
    wanted = None if dests is None else set(dests)
    for action in parser._actions:
        rule = getattr(action, "output", None)
        value = getattr(args, action.dest, None)
        if rule is None or value is None or (wanted is not None and action.dest not in wanted):
            continue
        check_output(parser, flag_name(action), str(value), suffix=rule.suffixes or None,
                     directory=rule.directory)


def check_output(parser: argparse.ArgumentParser, flag: str, path: str | None,
                 suffix: str | tuple[str, ...] | None = None, directory: bool = False) -> None:
    """``parser.error`` unless ``path`` (the value of ``flag``) can be written: it ends in
    ``suffix`` (one of them, when a tuple), it is not a folder (a folder if
    ``directory``), and its nearest existing folder is writable. Nothing is created:
    the writers make the missing folders."""
    if path is None:
        return
    target = Path(path)
    suffixes = (suffix,) if isinstance(suffix, str) else suffix
    if suffixes and not directory and target.suffix.lower() not in suffixes:
        parser.error(f"{flag} must name a {' or '.join(suffixes)} file, got {path!r}")
    if target.exists() and target.is_dir() != directory:
        parser.error(f"{flag}: {path!r} is {'not ' if directory else ''}a folder")
    folder = target if directory else target.parent
    nearest = next(p for p in (folder, *folder.parents) if p.exists() or p == p.parent)
    if not nearest.is_dir():
        parser.error(f"{flag}: cannot write to {path!r} ({str(nearest)!r} is a file, "
                     "not a folder)")
    try:  # the only sure test is to write: a probe file in the nearest existing folder
        with tempfile.NamedTemporaryFile(dir=nearest, prefix=".write-check-"):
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
    """The flags every comparison script shares: ``--model``/``--algo`` (a saved model: an
    SB3 zip, a BenchMARL checkpoint or an RLlib checkpoint, as the method of its format),
    ``--json``, ``--plot`` (a PNG), ``--video`` and ``--no-progress``;
    :func:`check_comparison_flags` checks them."""
    add_input(parser, "--model", metavar="PATH",
              help="a saved model to add as a method: an SB3 .zip (method 'sb3'), a "
                   "BenchMARL checkpoint_*.pt or a folder holding one ('benchmarl'), an "
                   "RLlib checkpoint folder ('rllib'); all are pickles: trusted only")
    parser.add_argument("--algo", default="PPO", choices=ALGORITHMS,
                        help="SB3 algorithm of --model (default PPO)")
    add_output(parser, "--json", metavar="PATH", help="write the report as JSON")
    add_output(parser, "--plot", metavar="PATH", suffix=".png", help=plot_help)
    add_output(parser, "--video", metavar="PATH", suffix=VIDEO_SUFFIXES,
               help="one episode per method (first scenario, first seed) as "
                    "PATH_<method>.mp4 or .gif")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def check_comparison_flags(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """``parser.error`` for a ``--model`` that is no model of
    :mod:`swarm_env.policies.models` or an output that cannot be written (the flags of
    :func:`add_comparison_flags`)."""
    from swarm_env.policies.models import model_format

    if args.model is not None:
        try:
            model_format(args.model)
        except ValueError as exc:
            parser.error(f"--model {args.model}: {exc}")
    check_outputs(parser, args)


QUICK_HELP = "tiny run for smoke tests (B in {1, 4}, short timings)"
SIZES_HELP = "comma-separated batch sizes B (default 1,64,256,1024)"


def add_bench_flags(parser: argparse.ArgumentParser, record: str, repeats: int,
                    seconds: float, quick: str = QUICK_HELP, sizes: str = SIZES_HELP) -> None:
    """The flags every bench script shares: ``--quick`` and ``--sizes`` (their help texts
    ``quick``, ``sizes``), ``--threads``, ``--repeats`` and ``--seconds`` (defaults
    ``repeats``, ``seconds``), ``--output`` and ``--update-record`` (which writes the
    committed record ``record``, a path like ``bench/RESULTS.md``)."""
    parser.add_argument("--quick", action="store_true", help=quick)
    parser.add_argument("--sizes", type=number_list(int, 1), default=None, help=sizes)
    parser.add_argument("--threads", type=positive_int, default=None,
                        help="numba and torch threads (default: the libraries' own)")
    parser.add_argument("--repeats", type=positive_int, default=repeats,
                        help="timed repeats per entry")
    parser.add_argument("--seconds", type=positive_float, default=seconds,
                        help="target seconds per timed repeat of an entry")
    add_output(parser, "--output", type=Path, default=None, suffix=".md",
               help="markdown results file (default: a new file in runs/bench/; "
                    "--quick: none)")
    parser.add_argument("--update-record", action="store_true",
                        help=f"write the committed record {record}")


def bench_output(parser: argparse.ArgumentParser, args: argparse.Namespace, name: str,
                 record: Path, runs: Path) -> Path | None:
    """Where a bench script's results go (``benchmarking.harness.results_path``), after
    ``parser.error`` for ``--update-record`` with ``--output`` or a path that cannot be
    written."""
    from swarm_env.benchmarking.harness import results_path
    if args.update_record and args.output is not None:
        parser.error(f"--update-record writes bench/{record.name}: give it or --output, "
                     "not both")
    output = results_path(name, record, runs, args.output, args.update_record, args.quick)
    check_output(parser, "--output", None if output is None else str(output), suffix=".md")
    return output


def run_cli(main: Callable[[list[str] | None], object], argv: list[str] | None = None) -> int:
    """Call ``main(argv)``; turn a user error into one line ``<script>: error: ...`` on
    stderr and status 2."""
    try:
        main(argv)
    except USER_ERRORS as exc:
        if os.environ.get("SWARM_ENV_DEBUG"):
            raise
        prog = os.path.basename(sys.argv[0]) or "swarm-env"
        print(f"{prog}: error: {one_line(exc) or type(exc).__name__} (SWARM_ENV_DEBUG=1 "
              "shows the traceback)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


__all__ = ["USER_ERRORS", "ArgumentParser", "OutputRule", "add_bench_flags",
           "add_comparison_flags", "bench_output",
           "add_grid_flags", "add_input", "add_output", "check_comparison_flags",
           "check_output", "check_outputs", "choice_list", "flag_name", "grid_overrides",
           "non_negative_float", "non_negative_int", "number_list", "number_type", "one_line",
           "positive_float", "positive_int", "run_cli", "seed"]
