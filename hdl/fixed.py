"""Two's-complement fixed-point formats, saturating quantisation and re-alignment of integers.

A value ``x`` in format ``FixedFormat(width, frac)`` is stored as the integer ``round(x · 2^frac)`` clipped to
``[min_int, max_int]`` (overflow saturates, never wraps). Rounding modes, the same in the golden model and in
the generated VHDL:

- ``"nearest"``: round half up, i.e. ``(i + 2^(s-1)) >> s`` for a right shift by ``s`` (``floor(x·2^f + 0.5)``);
- ``"truncate"``: floor, i.e. ``i >> s`` (an arithmetic shift drops the low bits).

Integers are numpy ``int64`` when every value fits in 62 bits, otherwise Python ints in ``object`` arrays, so
results are exact whatever the width.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np

Rounding = Literal["nearest", "truncate"]
ROUNDINGS = ("nearest", "truncate")
INT64_SAFE_BITS = 62  # widths up to this stay in int64 (products of two such values are checked separately)


def check_rounding(rounding: str) -> None:
    """Raise ValueError unless ``rounding`` is one of :data:`ROUNDINGS`."""
    if rounding not in ROUNDINGS:
        raise ValueError(f"rounding must be one of {ROUNDINGS}, got {rounding!r}")


def as_ints(values, bits: int = INT64_SAFE_BITS) -> np.ndarray:
    """``values`` as an integer array: int64 when ``bits`` ≤ 62, else an object array of Python ints."""
    arr = np.asarray(values)
    if bits <= INT64_SAFE_BITS:
        if arr.dtype == object:
            return np.array([int(v) for v in arr.ravel()], dtype=np.int64).reshape(arr.shape)
        return arr.astype(np.int64)
    out = np.empty(arr.shape, dtype=object)
    out.ravel()[:] = [int(v) for v in arr.ravel()]
    return out


def clip_ints(ints, lo: int | None, hi: int | None) -> tuple[np.ndarray, int]:
    """Integers clipped to [lo, hi] (None: no bound on that side), int64 or Python ints alike; (ints, number
    clipped)."""
    arr = np.asarray(ints)
    over = (int(np.count_nonzero(arr > hi)) if hi is not None else 0) + (
        int(np.count_nonzero(arr < lo)) if lo is not None else 0)
    if arr.dtype == object:
        values = [int(v) for v in arr.ravel()]
        if lo is not None:
            values = [max(v, lo) for v in values]
        if hi is not None:
            values = [min(v, hi) for v in values]
        out = np.empty(arr.shape, dtype=object)
        out.ravel()[:] = values
        return out, over
    return np.clip(arr, lo, hi), over


def shift_right(ints, s: int, rounding: Rounding = "nearest") -> np.ndarray:
    """``ints · 2^-s`` as integers (``s`` ≥ 0) with ``rounding``; a left shift for ``s`` < 0 (exact)."""
    check_rounding(rounding)
    arr = np.asarray(ints)
    if s <= 0:
        return arr * (1 << -s) if arr.dtype == object else arr << -s
    if arr.dtype != object and s >= INT64_SAFE_BITS:
        arr = as_ints(arr, INT64_SAFE_BITS + 1)  # numpy shifts of ≥ 64 bits are undefined
    if rounding == "nearest":
        arr = arr + (1 << (s - 1))
    return arr >> s


@dataclasses.dataclass(frozen=True)
class FixedFormat:
    """A two's-complement (or unsigned) fixed-point format: ``width`` bits of which ``frac`` are fractional.

    ``frac`` may be negative (the LSB is then 2^-frac > 1) or larger than ``width`` (a small-valued signal).
    """

    width: int
    frac: int
    signed: bool = True

    def __post_init__(self):
        if not isinstance(self.width, (int, np.integer)) or isinstance(self.width, bool):
            raise ValueError(f"width must be an int, got {self.width!r}")
        if not isinstance(self.frac, (int, np.integer)) or isinstance(self.frac, bool):
            raise ValueError(f"frac must be an int, got {self.frac!r}")
        if self.width < (2 if self.signed else 1):
            raise ValueError(f"width must be ≥ {2 if self.signed else 1} bits for a "
                             f"{'signed' if self.signed else 'unsigned'} format, got {self.width}")

    @property
    def min_int(self) -> int:
        return -(1 << (self.width - 1)) if self.signed else 0

    @property
    def max_int(self) -> int:
        return (1 << (self.width - 1)) - 1 if self.signed else (1 << self.width) - 1

    @property
    def lsb(self) -> float:
        """Value of one LSB, 2^-frac."""
        return math.ldexp(1.0, -self.frac)

    @property
    def min_value(self) -> float:
        return self.min_int * self.lsb

    @property
    def max_value(self) -> float:
        return self.max_int * self.lsb

    def __str__(self) -> str:
        return f"{'s' if self.signed else 'u'}{self.width}.{self.frac}"

    def saturate(self, ints) -> tuple[np.ndarray, int]:
        """Clip integers to this format's range; (ints, number clipped)."""
        out, over = clip_ints(as_ints(ints, max(self.width, _bits_of(ints))), self.min_int, self.max_int)
        return as_ints(out, self.width), over

    def quantise(self, x, rounding: Rounding = "nearest") -> tuple[np.ndarray, int]:
        """Float value(s) → saturated integers of this format; (ints, number of values that overflowed).

        :raises ValueError: for NaN (±inf saturate and count as overflows).
        """
        check_rounding(rounding)
        xf = np.asarray(x, dtype=np.float64)
        if np.isnan(xf).any():
            raise ValueError(f"cannot quantise NaN to {self}")
        scaled = np.ldexp(xf, self.frac)
        scaled = np.floor(scaled + 0.5) if rounding == "nearest" else np.floor(scaled)
        lo, hi = self.min_int, self.max_int
        over = int(np.count_nonzero(scaled > hi)) + int(np.count_nonzero(scaled < lo))
        if self.width <= INT64_SAFE_BITS:
            # float64 holds lo and hi only approximately beyond 2^53: clip in float (|v| ≤ 2^62), then exactly in int
            clipped = np.clip(scaled, float(lo), float(hi)).astype(np.int64)
            return np.clip(clipped, lo, hi), over
        out = np.empty(scaled.shape, dtype=object)
        out.ravel()[:] = [hi if v > hi else lo if v < lo else int(v) for v in scaled.ravel()]
        return out, over

    def to_float(self, ints) -> np.ndarray:
        """Integers of this format → their float64 values (exact up to 53 significant bits)."""
        arr = np.asarray(ints)
        if arr.dtype == object:
            return np.array([math.ldexp(float(v), -self.frac) for v in arr.ravel()],
                            dtype=np.float64).reshape(arr.shape)
        return np.ldexp(arr.astype(np.float64), -self.frac)


def _bits_of(ints) -> int:
    """Bits needed (signed) for the widest value of ``ints`` (62 for a numpy array that is not of Python ints)."""
    arr = np.asarray(ints)
    if arr.dtype != object:
        return INT64_SAFE_BITS
    return max((int(v).bit_length() + 1 for v in arr.ravel()), default=1)


def rescale(ints, from_frac: int, to: FixedFormat, rounding: Rounding = "nearest") -> tuple[np.ndarray, int]:
    """Integers with ``from_frac`` fraction bits → format ``to`` (shift with ``rounding``, then saturate).

    :returns: (ints of ``to``, number of values that saturated).
    """
    out, saturated = rescale_flags(ints, from_frac, to, rounding)
    return out, int(np.count_nonzero(saturated))


def rescale_flags(ints, from_frac: int, to: FixedFormat, rounding: Rounding = "nearest"
                  ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rescale` with the saturations per value: (ints of ``to``, bool array of ``ints``' shape, True where
    the re-aligned value did not fit ``to`` and was saturated)."""
    check_rounding(rounding)
    arr = np.asarray(ints)
    if arr.dtype != object and not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"rescale needs integers, got dtype {arr.dtype}")
    s = from_frac - to.frac
    if s < 0 and arr.dtype != object:
        # a left shift may leave int64: go to Python ints when the result could exceed 62 bits
        peak = int(np.max(np.abs(arr))) if arr.size else 0
        if peak.bit_length() + (-s) + 1 > INT64_SAFE_BITS:
            arr = as_ints(arr, INT64_SAFE_BITS + 1)
    shifted = shift_right(arr, s, rounding)
    saturated = np.asarray((shifted < to.min_int) | (shifted > to.max_int), dtype=bool)
    return to.saturate(shifted)[0], saturated


def format_for_range(lo: float, hi: float, frac: int, margin_bits: int = 1) -> FixedFormat:
    """The narrowest signed format with ``frac`` fraction bits holding [lo, hi], plus ``margin_bits`` headroom."""
    if not (np.isfinite(lo) and np.isfinite(hi)) or lo > hi:
        raise ValueError(f"range must be finite with lo <= hi, got ({lo!r}, {hi!r})")
    if margin_bits < 0:
        raise ValueError(f"margin_bits must be ≥ 0, got {margin_bits}")
    peak = max(abs(lo), abs(hi))
    lo_i = math.floor(math.ldexp(lo, frac))
    hi_i = math.ceil(math.ldexp(hi, frac))
    # integer magnitude bits needed: values in [-2^k, 2^k - 1] need k + 1 bits
    k = max(int(hi_i).bit_length(), int(-lo_i - 1).bit_length() if lo_i < 0 else 0, 0)
    width = k + 1 + margin_bits
    if peak == 0.0:
        width = max(width, 2)
    return FixedFormat(max(width, 2), frac)


__all__ = ["INT64_SAFE_BITS", "ROUNDINGS", "FixedFormat", "Rounding", "as_ints", "check_rounding", "clip_ints",
           "format_for_range", "rescale", "rescale_flags", "shift_right"]
