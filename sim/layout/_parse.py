"""Validation helpers of the problem file: each failure is one line naming the key."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from engine.errors import excerpt

from .errors import ProblemError
from .reading import MAX_ANGLE, MAX_LENGTH

FloatArray = NDArray[np.float64]
#: Names of the six pose coordinates, in order.
AXES = ("x", "y", "z", "a", "b", "g")


def fail(key: str, message: str) -> ProblemError:
    return ProblemError(f"{key}: {message}")


def parse_mapping(value: Any, key: str, allowed: set[str] | None = None) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise fail(key, f"expected a mapping, got {type(value).__name__} {excerpt(value)}")
    if allowed is not None:
        unknown = sorted(str(k) for k in set(value) - allowed)
        if unknown:
            raise fail(f"{key}.{unknown[0]}",
                        f"unknown key; expected one of {sorted(allowed)}")
    return value


def parse_number(value: Any, key: str, *, minimum: float | None = None, strict: bool = False,
                 limit: float | None = None, unit: str = "") -> float:
    """A finite float; with ``limit``, within [-limit, limit] (``unit`` names it: m, rad)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise fail(key, f"expected a number, got {excerpt(value)}")
    try:
        v = float(value)
    except OverflowError:
        raise fail(key, f"expected a number of physical size, got one of "
                        f"{len(str(value))} digits") from None
    if not np.isfinite(v):
        raise fail(key, f"expected a finite number, got {v}")
    if minimum is not None and (v < minimum or (strict and v == minimum)):
        raise fail(key, f"expected a number {'>' if strict else '>='} {minimum}, got {v}")
    if limit is not None and abs(v) > limit:
        raise fail(key, f"expected a value within +-{limit:g} {unit}".rstrip()
                   + f", got {v:g}; check the units (m and rad)")
    return v


def parse_length(value: Any, key: str, *, minimum: float | None = None,
                 strict: bool = False) -> float:
    """A position, length or size (m) within +-:data:`MAX_LENGTH`."""
    return parse_number(value, key, minimum=minimum, strict=strict, limit=MAX_LENGTH, unit="m")


def parse_integer(value: Any, key: str, minimum: int, maximum: int | None = None,
                  raise_with: str = "") -> int:
    """An integer >= ``minimum`` (and <= ``maximum``; ``raise_with`` says how to raise it)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise fail(key, f"expected an integer >= {minimum}, got {excerpt(value)}")
    if maximum is not None and value > maximum:
        raise fail(key, f"expected at most {maximum:,}, got {excerpt(value)}"
                   + (f"; {raise_with}" if raise_with else ""))
    return int(value)


def parse_numbers(value: Any, key: str, n: int, what: str,
                  limits: tuple[tuple[float, str], ...] | None = None) -> FloatArray:
    """``n`` finite numbers; ``limits[k]`` = (largest absolute value, unit) of number k."""
    if not isinstance(value, list | tuple) or len(value) != n:
        got = f"{len(value)} values" if isinstance(value, list | tuple) else excerpt(value)
        raise fail(key, f"expected {n} numbers {what}, got {got}")
    return np.array([parse_number(v, f"{key}[{k}]",
                                  limit=None if limits is None else limits[k][0],
                                  unit="" if limits is None else limits[k][1])
                     for k, v in enumerate(value)])


#: Largest absolute value and unit of each pose coordinate [x, y, z, a, b, g].
POSE_LIMITS = ((MAX_LENGTH, "m"),) * 3 + ((MAX_ANGLE, "rad"),) * 3


def parse_pose(value: Any, key: str) -> FloatArray:
    """A pose [x, y, z, a, b, g]: positions within +-MAX_LENGTH m, angles +-MAX_ANGLE rad."""
    return parse_numbers(value, key, 6, "[x, y, z, a, b, g] (m, rad)", POSE_LIMITS)


def parse_interval(value: Any, key: str, limit: tuple[float, str] = (MAX_ANGLE, "rad")
                   ) -> tuple[float, float]:
    """[low, high] with low <= high, each within ``limit`` (largest absolute value, unit)."""
    lo, hi = parse_numbers(value, key, 2, "[low, high]", (limit, limit))
    if lo > hi:
        raise fail(key, f"expected low <= high, got [{lo}, {hi}]")
    return float(lo), float(hi)


def parse_bounds(value: Any, key: str) -> FloatArray:
    """Bounds (2, 6) [lower; upper] of a pose, +-inf where an axis is not given."""
    out = np.stack([np.full(6, -np.inf), np.full(6, np.inf)])
    if value is None:
        return out
    for axis, interval in parse_mapping(value, key, set(AXES)).items():
        k = AXES.index(axis)
        out[:, k] = parse_interval(interval, f"{key}.{axis}", POSE_LIMITS[k])
    return out
