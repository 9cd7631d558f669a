"""The one set of input rules behind every ``validate()`` of the package's settings.

Bottom layer: imports only numpy and the standard library, so that every other module may
use it. The rules:

- A **number** is a Python or numpy integer or real number, never a bool (``True`` is not
  1 here) and never a string. A real number must also be finite unless a range allows
  more. An **integer** is a Python or numpy integer (``3.0`` is not one).
- **Errors**: a value of the wrong type raises :class:`FieldTypeError`, a value of the right
  type outside its rule raises ``ValueError``. ``FieldTypeError`` is both a ``TypeError``
  and a ``ValueError`` (as numpy's ``AxisError`` is both), so ``except ValueError`` catches
  every bad value. Every message names ``Owner.field``, the rule and the offending value:
  ``EnvConfig.spacing must be a finite number in [0.5, 1000] (got -1)``.
- **Storage**: :class:`PlainFields` (a mixin for frozen dataclasses) stores numpy scalars
  as Python ``int``/``float``/``bool`` and lists or arrays as tuples at construction, so a
  config built from numpy values stays hashable and JSON-able. It never raises: a value it
  cannot convert is kept as given for ``validate()`` to reject.

The ``check_*`` helpers return the checked value as a plain Python object.
"""

from __future__ import annotations

import dataclasses
import json
import math
import numbers
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np


class FieldTypeError(TypeError, ValueError):
    """A field got a value of the wrong type (also a ValueError: see the module docstring)."""


def fail(owner: str | None, name: str, rule: str, value: Any,
         error: type[Exception] = ValueError) -> NoReturn:
    """Raise ``error`` with ``"Owner.name must be <rule> (got <value>)"``."""
    where = name if not owner else f"{owner}.{name}"
    raise error(f"{where} must be {rule} (got {value!r})")


def plain(value: Any) -> Any:
    """``value`` with numpy scalars and other numbers as Python int/float/bool and lists,
    tuples and arrays as tuples (recursively); anything else (str, dict, None, ...) as is."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real) and not isinstance(value, float):
        return float(value)
    if isinstance(value, (list, tuple)):
        return tuple(plain(v) for v in value)
    return value


class PlainFields:
    """Mixin for frozen dataclasses: every field value goes through :func:`plain` at
    construction (dict fields keep their keys, their values are made plain)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, Mapping):
                new = {k: plain(v) for k, v in value.items()}
            else:
                new = plain(value)
            object.__setattr__(self, f.name, new)


def as_array(values: Any) -> np.ndarray:
    """``values`` as a numpy array, not converted; a tensor (anything with ``detach`` and
    ``numpy``: torch's, on any device, with or without ``requires_grad``) is detached and
    copied to host memory first, so a policy's output can be passed as an action as is.
    TypeError/ValueError as ``np.asarray`` raises them."""
    if callable(getattr(values, "detach", None)) and callable(getattr(values, "numpy", None)):
        values = values.detach()
        values = values.cpu() if callable(getattr(values, "cpu", None)) else values
        values = values.numpy()
    return np.asarray(values)


def scalar(value: Any) -> Any:
    """A 0-d array or tensor as its Python scalar (``np.array(5)``, ``torch.tensor(5)`` ->
    ``5``); anything else as is. For fields that take one number."""
    if getattr(value, "ndim", None) == 0 and callable(getattr(value, "item", None)) \
            and not isinstance(value, (np.generic, str, bytes)):
        return value.item()
    return value


def read_json(path: str | Path, what: str) -> Any:
    """The JSON value in the file ``path``; ValueError ``"cannot read the <what> <path>:
    ..."`` for a missing or unreadable file, bad UTF-8, bad JSON, or JSON nested deeper
    than the parser's recursion limit."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, RecursionError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read the {what} {path}: {exc}") from exc


def article(noun: str) -> str:
    """``"a noun"`` or ``"an noun"`` (by the first letter)."""
    return f"{'an' if noun[:1].lower() in 'aeiou' else 'a'} {noun}"


def _is_bool(value: Any) -> bool:
    return isinstance(value, (bool, np.bool_))


def is_integer(value: Any) -> bool:
    """Whether ``value`` is a Python or numpy integer (not a bool)."""
    return isinstance(value, (numbers.Integral, np.integer)) and not _is_bool(value)


def is_number(value: Any) -> bool:
    """Whether ``value`` is a Python or numpy integer or real number (not a bool)."""
    return isinstance(value, (numbers.Real, np.integer, np.floating)) and not _is_bool(value)


def _as_float(value: Any) -> float:
    try:
        return float(value)
    except OverflowError:  # an int beyond the float range
        return math.inf if value > 0 else -math.inf


def describe_range(low: float | None = None, high: float | None = None,
                   low_open: bool = False, high_open: bool = False) -> str:
    """Rule text of a range: ``"in [0.5, 1000]"``, ``"> 0"``, ``"<= 50"`` or ``""``."""
    def fmt(x: float) -> str:
        return f"{x:g}"

    if low is not None and high is not None:
        return f"in {'(' if low_open else '['}{fmt(low)}, {fmt(high)}{')' if high_open else ']'}"
    if low is not None:
        return f"{'>' if low_open else '>='} {fmt(low)}"
    if high is not None:
        return f"{'<' if high_open else '<='} {fmt(high)}"
    return ""


def in_range(x: float, low: float | None = None, high: float | None = None,
             low_open: bool = False, high_open: bool = False) -> bool:
    """Whether ``x`` lies in the range (see :func:`describe_range`)."""
    if low is not None and (x < low or (low_open and x == low)):
        return False
    return not (high is not None and (x > high or (high_open and x == high)))


@dataclasses.dataclass(frozen=True)
class Range:
    """An interval of accepted values and its unit (for the docs and the messages)."""

    low: float | None = None
    high: float | None = None
    unit: str = ""
    low_open: bool = False
    high_open: bool = False

    @property
    def bounds(self) -> dict[str, Any]:
        """Keyword arguments of :func:`check_real`/:func:`check_vector` for this range."""
        return {"low": self.low, "high": self.high, "low_open": self.low_open,
                "high_open": self.high_open, "unit": self.unit}

    def __str__(self) -> str:
        text = describe_range(self.low, self.high, self.low_open, self.high_open)
        return f"{text} {self.unit}" if self.unit else text


def _rule(kind: str, low, high, low_open, high_open, optional: bool, unit: str = "") -> str:
    bound = describe_range(low, high, low_open, high_open)
    rule = f"{kind} {bound}" if bound else kind
    if unit and bound:
        rule = f"{rule} {unit}"
    return f"None or {rule}" if optional else rule


def check_real(owner: str | None, name: str, value: Any, *, low: float | None = None,
               high: float | None = None, low_open: bool = False, high_open: bool = False,
               optional: bool = False, unit: str = "") -> float | None:
    """A finite real number (int or float, Python or numpy, not bool) in the range, as float.

    ``optional``: None is accepted (and returned); ``unit`` is for the message. Wrong type:
    FieldTypeError; not finite or out of range: ValueError.
    """
    if value is None and optional:
        return None
    rule = _rule("a finite number", low, high, low_open, high_open, optional, unit)
    if not is_number(value):
        fail(owner, name, rule, value, FieldTypeError)
    x = _as_float(value)
    if not math.isfinite(x) or not in_range(x, low, high, low_open, high_open):
        fail(owner, name, rule, value)
    return x


def check_int(owner: str | None, name: str, value: Any, *, low: int | None = None,
              high: int | None = None, optional: bool = False) -> int | None:
    """An integer (Python or numpy, not bool, not a float) in [low, high], as int.

    ``optional``: None is accepted (and returned). Wrong type: FieldTypeError; out of
    range: ValueError.
    """
    if value is None and optional:
        return None
    rule = _rule("an integer", low, high, False, False, optional)
    if not is_integer(value):
        fail(owner, name, rule, value, FieldTypeError)
    if not in_range(int(value), low, high):
        fail(owner, name, rule, value)
    return int(value)


def check_bool(owner: str | None, name: str, value: Any) -> bool:
    """True or False (a Python or numpy bool; 0, 1 and strings are not); FieldTypeError."""
    if not _is_bool(value):
        fail(owner, name, "True or False", value, FieldTypeError)
    return bool(value)


def check_choice(owner: str | None, name: str, value: Any, choices: Sequence[str]) -> str:
    """One of ``choices`` (strings); FieldTypeError for a non-string, else ValueError."""
    rule = f"one of {tuple(choices)}"
    if not isinstance(value, str):
        fail(owner, name, rule, value, FieldTypeError)
    if value not in choices:
        fail(owner, name, rule, value)
    return value


def check_sequence(owner: str | None, name: str, value: Any, rule: str,
                   length: int | None = None, min_length: int = 0) -> tuple:
    """A list, tuple or 1-D array with ``length`` (or at least
    ``min_length``) entries, as a tuple; ``rule`` describes the whole field."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        fail(owner, name, rule, value, FieldTypeError)
    items = tuple(value)
    if (length is not None and len(items) != length) or len(items) < min_length:
        fail(owner, name, rule, value)
    return items


def check_vector(owner: str | None, name: str, value: Any, length: int, *,
                 labels: str = "", low: float | None = None, high: float | None = None,
                 low_open: bool = False, high_open: bool = False,
                 unit: str = "") -> tuple[float, ...]:
    """``length`` finite real numbers, each in the range, as a tuple of floats.

    ``labels`` names the entries in the message (``"vx, vy"``). A wrong container or entry
    type: FieldTypeError; a wrong length, a non-finite or out-of-range entry: ValueError.
    """
    bound = describe_range(low, high, low_open, high_open)
    rule = f"{length} finite numbers" + (f" ({labels})" if labels else "") + (
        f" each {bound}" if bound else "") + (f" {unit}" if unit and bound else "")
    items = check_sequence(owner, name, value, rule, length=length)
    out = []
    for item in items:
        if not is_number(item):
            fail(owner, name, rule, value, FieldTypeError)
        x = _as_float(item)
        if not math.isfinite(x) or not in_range(x, low, high, low_open, high_open):
            fail(owner, name, rule, value)
        out.append(x)
    return tuple(out)


def check_instance(owner: str | None, name: str, value: Any, cls: type) -> Any:
    """An instance of ``cls``; FieldTypeError otherwise."""
    if not isinstance(value, cls):
        fail(owner, name, article(cls.__name__), value, FieldTypeError)
    return value
