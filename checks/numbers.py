"""Numbers a user gives, finite and in range, checked where they are declared.

Every options dataclass checks its numeric fields in ``__post_init__`` with :func:`check` (or
one value with :func:`within`), naming the field in a one-line error of its own library's type:
``initial_damping -1.0: must be a number in (0, 1e+06]``. Built from TOML the error is prefixed
with the table (``track.tracker.lm: ...``), from flags the field becomes the flag (``--fps``).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass


@dataclass(frozen=True)
class Range:
    """The finite numbers from ``low`` to ``high``; ``open_low``/``open_high`` leave the end out,
    ``whole``: integers only."""

    low: float
    high: float
    open_low: bool = False
    open_high: bool = False
    whole: bool = False

    def holds(self, value) -> bool:
        kind = numbers.Integral if self.whole else numbers.Real
        if isinstance(value, bool) or not isinstance(value, kind) or not math.isfinite(value):
            return False
        above = value > self.low if self.open_low else value >= self.low
        below = value < self.high if self.open_high else value <= self.high
        return above and below

    def __str__(self) -> str:
        kind, low, high = "a number", f"{self.low:g}", f"{self.high:g}"
        if self.whole:
            kind, low, high = "a whole number", str(self.low), str(self.high)
        left, right = "(" if self.open_low else "[", ")" if self.open_high else "]"
        return f"{kind} in {left}{low}, {high}{right}"


def between(low: float, high: float) -> Range:
    """``[low, high]``."""
    return Range(low, high)


def positive(high: float) -> Range:
    """``(0, high]``."""
    return Range(0.0, high, open_low=True)


def counts(low: int, high: int) -> Range:
    """The whole numbers ``low .. high``."""
    return Range(low, high, whole=True)


def within(name: str, value, allowed: Range, error: type[Exception], unit: str = "") -> None:
    """Raise ``error`` (``name value: must be ...``) unless ``value`` lies in ``allowed``; a
    tuple's items are checked each."""
    items = value if isinstance(value, tuple) else (value,)
    if not all(allowed.holds(v) for v in items):
        each = "each " if isinstance(value, tuple) else ""
        shown = repr(value) if isinstance(value, (str, tuple)) else str(value)
        raise error(f"{name} {shown}: {each}must be {allowed}{f' ({unit})' if unit else ''}")


def check(options, error: type[Exception], **ranges: Range) -> None:
    """:func:`within` for each field of ``options`` named in ``ranges``; a ``None`` field (an
    optional value not given) is left alone."""
    for name, allowed in ranges.items():
        value = getattr(options, name)
        if value is not None:
            within(name, value, allowed, error)
