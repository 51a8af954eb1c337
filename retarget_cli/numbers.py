"""Numbers from files, checked once: every time, window, scale, position and target a file gives.

A number read from a file (a config, an examples file, a log's message) is turned into an int64
or float64 here, or refused with one ``NumberError`` line (a ``RetargetError``: CLI exit 2) that
names where it came from (``where``: file, key, message, example). Past this point nothing can
overflow or turn non-finite: every bound below keeps the arithmetic the numerical core does on
it (squares, sums over thousands of terms, ``ns = s * 1e9``) finite.

Bounds (documented in the README's "Numbers from files"):

- ``MAX_DURATION_MS``: windows and tolerances (``session.frame_window_ms``,
  ``session.example_tolerance_ms``) at most one day, so ``ns = round(ms * 1e6)`` fits int64 with room
  for the log times it is added to.
- ``MAX_POSITION_M``: skeleton coordinates at most 10^6 m (1,000 km) in magnitude, as BVH's
  ``MAX_COORDINATE`` (10^9 mm); squared distances then stay below 10^13.
- ``MAX_ANGLE_RAD``: joint targets at most 10^4 rad in magnitude (1,600 turns): beyond is a unit
  or parse error, and squares of residuals stay finite.
- Times: seconds from the first frame become int64 ns only when they fit (``seconds_to_ns``):
  a time past int64 (``t: 1.0e+10`` s is 10^19 ns) is reported as not fitting, never cast (numpy's
  cast of an out-of-range float is undefined: it gave the first frame).

No numpy warning ever reaches a user from here: the checks compare before they compute.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import RetargetError, short_repr

__all__ = [
    "INT64_MAX",
    "MAX_ANGLE_RAD",
    "MAX_DURATION_MS",
    "MAX_POSITION_M",
    "NumberError",
    "angles_out_of_range",
    "finite_float",
    "ms_to_ns",
    "positions_out_of_range",
    "seconds_to_ns",
]

INT64_MAX = int(np.iinfo(np.int64).max)
MAX_DURATION_MS = 86_400_000.0  # one day
MAX_POSITION_M = 1.0e6
MAX_ANGLE_RAD = 1.0e4


class NumberError(RetargetError, ValueError):
    """A number from a file that is not a number, not finite or out of its range (one line)."""


def finite_float(value: Any, where: str, *, unit: str = "", lower: float | None = None,
                 upper: float | None = None, allow_lower: bool = True) -> float:
    """``value`` as a finite float64 within ``[lower, upper]`` (``(lower, upper]`` without
    ``allow_lower``); booleans and text that is not a number are refused, numeric text accepted
    (YAML 1.1 reads ``1e-3`` as text)."""
    what = f"a number{f' ({unit})' if unit else ''}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, str, np.integer, np.floating)):
        raise NumberError(f"{where}: expected {what}, got {short_repr(value)}")
    try:
        number = float(value)
    except OverflowError:  # an integer beyond float64 (1e400 written out)
        raise NumberError(f"{where}: {short_repr(value)} is too large for a number{f' ({unit})' if unit else ''}") from None
    except ValueError:
        raise NumberError(f"{where}: expected {what}, got {short_repr(value)}") from None
    if not math.isfinite(number):
        raise NumberError(f"{where}: {number} is not a finite number{f' ({unit})' if unit else ''}; NaN and inf are refused")
    if lower is not None and (number < lower or (number == lower and not allow_lower)):
        bound = ">=" if allow_lower else ">"
        raise NumberError(f"{where}: {number:g} is out of range; it must be {bound} {lower:g}")
    if upper is not None and number > upper:
        raise NumberError(f"{where}: {number:g} is out of range; it must be <= {upper:g}")
    return number


def ms_to_ns(value: Any, where: str, *, allow_zero: bool = True) -> int:
    """A window or tolerance in milliseconds (0 or more, at most ``MAX_DURATION_MS``) as int ns."""
    ms = finite_float(value, where, unit="milliseconds", lower=0.0, upper=MAX_DURATION_MS, allow_lower=allow_zero)
    return int(round(ms * 1e6))


def seconds_to_ns(seconds: np.ndarray, limit_ns: int = INT64_MAX) -> tuple[np.ndarray, np.ndarray]:
    """Finite seconds ``(K,)`` as int64 nanoseconds, and ``(K,)`` bool: which fit in ``[-limit_ns,
    limit_ns]``. Those that do not are returned as 0 and must be treated as out of range by the
    caller (skipped or refused); they are never cast."""
    s = np.asarray(seconds, dtype=np.float64)
    # compared in seconds: |s| * 1e9 would overflow to inf (a RuntimeWarning) for s near 1e308
    fits = np.isfinite(s) & (np.abs(s) <= float(limit_ns) * 1e-9 * (1 - 1e-15))
    ns = np.zeros(s.shape, dtype=np.int64)
    ns[fits] = np.round(s[fits] * 1e9).astype(np.int64)
    return ns, fits


def positions_out_of_range(xyz: np.ndarray) -> np.ndarray:
    """``(..., 3)`` -> ``(...)`` bool: a coordinate non-finite or beyond ``MAX_POSITION_M``."""
    xyz = np.asarray(xyz, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return ~(np.abs(xyz) <= MAX_POSITION_M).all(axis=-1)


def angles_out_of_range(values: np.ndarray) -> np.ndarray:
    """Elementwise bool: finite but beyond ``MAX_ANGLE_RAD`` (NaN, meaning "not named", is not)."""
    values = np.asarray(values, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return np.isinf(values) | (np.abs(values) > MAX_ANGLE_RAD)
