"""Small helpers shared by the command-line scripts in ``baselines/`` and ``agents/``.

The argparse number types parse the text, then apply the same range rules as every
``validate()`` (:mod:`swarm_env.validation`); argparse prints their message after the flag.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from swarm_env.validation import describe_range, in_range


def number_type(kind: type, low: float, strict: bool = False) -> Callable[[str], float]:
    """An argparse type: text -> ``kind`` (int or float) >= ``low`` (> ``low`` if ``strict``)."""
    noun = "an integer" if kind is int else "a number"

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {noun}, got {text!r}") from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
        if not in_range(value, low, low_open=strict):
            raise argparse.ArgumentTypeError(
                f"must be {describe_range(low, low_open=strict)}, got {text}")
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
