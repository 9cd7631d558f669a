"""Helpers shared by the command-line scripts in ``baselines/``, ``agents/`` and ``bench/``.

The rule for every script: a user error (a bad flag, a bad value, a missing or corrupt
file, an output path that cannot be written) is one line ``error: ...`` on stderr and exit
status 2, never a traceback. argparse does that for flags; :func:`run_cli` does it for the
errors the library raises (``ValueError``, ``TypeError``, ``OSError``, ``ImportError``
of a missing extra), and :func:`check_output` checks output paths before any work starts.
Set ``SWARM_ENV_DEBUG=1`` to get the traceback instead.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from swarm_env.sim.engine import MAX_SEED

USER_ERRORS = (ValueError, TypeError, OSError, ImportError)


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def seed(text: str) -> int:
    """argparse type: a seed, an integer in [0, 2**63 - 1]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"seeds are integers in [0, {MAX_SEED}], got {value}")
    return value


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


__all__ = ["USER_ERRORS", "check_output", "positive_int", "run_cli", "seed"]
