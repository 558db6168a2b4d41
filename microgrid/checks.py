"""Range checks shared by every description of the microgrid: one message form.

A bad value raises :class:`ParameterError` naming the field, the value and the
allowed range, e.g. ``p_min = -1.0 is outside the allowed range (0, inf)``.
"""

from __future__ import annotations

import math
from typing import Any


class ParameterError(ValueError):
    """A parameter is outside its allowed range; the message names both."""


def check_number(name: str, value: Any, lo: float | None = None, hi: float | None = None, *,
                 lo_open: bool = False, hi_open: bool = False, integer: bool = False) -> None:
    """Raise ParameterError naming ``name`` unless ``value`` is a finite number in the
    range (open or closed at either end, ``None`` for unbounded)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    if integer and not isinstance(value, int):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    if not math.isfinite(value):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    lo_ok = lo is None or (value > lo if lo_open else value >= lo)
    hi_ok = hi is None or (value < hi if hi_open else value <= hi)
    if not (lo_ok and hi_ok):
        left = "(" if lo_open or lo is None else "["
        right = ")" if hi_open or hi is None else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise ParameterError(f"{name} = {value!r} is outside the allowed range "
                             f"{left}{lo_s}, {hi_s}{right}")


def check_interval(name: str, lo: float, hi: float, *, allow_equal: bool = True) -> None:
    if lo > hi or (not allow_equal and lo == hi):
        raise ParameterError(f"{name}: the interval [{lo:g}, {hi:g}] is empty "
                             f"({name}_min must be {'<=' if allow_equal else '<'} {name}_max)")
