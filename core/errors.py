"""Errors a user can fix, and the option types of the command line.

:class:`UsageError` is an expected failure caused by the input (an option value, a file given on the command
line, an output folder): its message is one line that names the option or file and says what was expected. It
subclasses ``ValueError``, the project's signal for a bad input, so code that catches ``ValueError`` keeps
working. ``armbench``'s error boundary (:func:`armbench.cli.main`) prints it as one line and exits with 2.

The option types (:func:`positive_int`, :func:`non_negative_int`, :func:`int_at_least`, :func:`finite_float`,
:func:`positive_float`, :func:`float_above`, :func:`unit_fraction`) are ``type=`` callables for ``argparse``: a bad
value raises ``argparse.ArgumentTypeError``, which argparse reports as ``argument --x: must be ..., got '0'`` and
exit code 2 before any work starts. Every float type refuses NaN and ±inf.
"""

from __future__ import annotations

import argparse
import math
import numbers
from collections.abc import Callable
from typing import Any


class UsageError(ValueError):
    """A bad input the user can fix: an option value, an unreadable or malformed file, an unusable output folder.

    The message is one line naming the option or file and what was expected, e.g.
    ``--out runs/x: expected a folder, but it is a file``.
    """


def is_integer(value: Any) -> bool:
    """Whether ``value`` is an integer (Python or numpy; ``bool`` is not)."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def is_finite_real(value: Any) -> bool:
    """Whether ``value`` is a finite real number (Python or numpy; ``bool`` is not)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def one_line(message: str) -> str:
    """``message`` on one line: its non-empty lines joined with "; " (after a line ending in ":" with a space)."""
    lines = [line.strip() for line in str(message).splitlines() if line.strip()]
    if not lines:
        return ""
    out = lines[0]
    for line in lines[1:]:
        out += (" " if out.endswith(":") else "; ") + line
    return out


def yaml_problem(exc: BaseException) -> str:
    """A YAML parser error as one short phrase, ``line L, column C: <problem>`` (1-based), without the quoted
    source the parser's own message carries."""
    problem, mark = getattr(exc, "problem", None), getattr(exc, "problem_mark", None)
    if not problem:
        return one_line(str(exc)) or type(exc).__name__
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    return f"{where}{problem}"


def _int(text: str, expected: str) -> int:
    try:
        return int(str(text).strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {expected}, got {text!r}") from None


def _float(text: str, expected: str) -> float:
    try:
        value = float(str(text).strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {expected}, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be {expected}, got {text!r}")
    return value


def int_at_least(low: int, expected: str | None = None) -> Callable[[str], int]:
    """An ``argparse`` type: an integer ``>= low`` (``expected`` describes it in the message)."""
    expected = expected or f"an integer >= {low}"

    def parse(text: str) -> int:
        value = _int(text, expected)
        if value < low:
            raise argparse.ArgumentTypeError(f"must be {expected}, got {text!r}")
        return value

    parse.__name__ = f"int_at_least_{low}"
    return parse


def int_in_range(low: int, high: int) -> Callable[[str], int]:
    """An ``argparse`` type: an integer in ``[low, high]``."""
    expected = f"an integer from {low} to {high}"

    def parse(text: str) -> int:
        value = _int(text, expected)
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be {expected}, got {text!r}")
        return value

    parse.__name__ = f"int_in_range_{low}_{high}"
    return parse


def positive_int(text: str) -> int:
    """An ``argparse`` type: an integer >= 1."""
    return int_at_least(1, "a positive integer")(text)


def non_negative_int(text: str) -> int:
    """An ``argparse`` type: an integer >= 0."""
    return int_at_least(0, "a non-negative integer")(text)


def finite_float(text: str) -> float:
    """An ``argparse`` type: a finite number (no NaN, no inf)."""
    return _float(text, "a finite number")


def float_above(low: float, expected: str | None = None) -> Callable[[str], float]:
    """An ``argparse`` type: a finite number ``> low``."""
    expected = expected or f"a finite number > {low:g}"

    def parse(text: str) -> float:
        value = _float(text, expected)
        if not value > low:
            raise argparse.ArgumentTypeError(f"must be {expected}, got {text!r}")
        return value

    parse.__name__ = f"float_above_{low:g}"
    return parse


def positive_float(text: str) -> float:
    """An ``argparse`` type: a finite number > 0."""
    return float_above(0.0, "a finite number > 0")(text)


def non_negative_float(text: str) -> float:
    """An ``argparse`` type: a finite number >= 0."""
    value = _float(text, "a finite number >= 0")
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return value


def unit_fraction(text: str) -> float:
    """An ``argparse`` type: a number in (0, 1]."""
    expected = "a number in (0, 1]"
    value = _float(text, expected)
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be {expected}, got {text!r}")
    return value


__all__ = ["UsageError", "finite_float", "float_above", "int_at_least", "int_in_range", "is_finite_real",
           "non_negative_float",
           "is_integer", "non_negative_int", "one_line", "positive_float", "positive_int", "unit_fraction",
           "yaml_problem"]
