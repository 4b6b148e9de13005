"""Validation helpers of the problem file: each failure is one line naming the key."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from engine.errors import excerpt

from .errors import ProblemError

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


def parse_number(value: Any, key: str, *, minimum: float | None = None, strict: bool = False
            ) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise fail(key, f"expected a number, got {excerpt(value)}")
    v = float(value)
    if not np.isfinite(v):
        raise fail(key, f"expected a finite number, got {v}")
    if minimum is not None and (v < minimum or (strict and v == minimum)):
        raise fail(key, f"expected a number {'>' if strict else '>='} {minimum}, got {v}")
    return v


def parse_integer(value: Any, key: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise fail(key, f"expected an integer >= {minimum}, got {excerpt(value)}")
    return int(value)


def parse_numbers(value: Any, key: str, n: int, what: str) -> FloatArray:
    if not isinstance(value, list | tuple) or len(value) != n:
        got = f"{len(value)} values" if isinstance(value, list | tuple) else repr(value)
        raise fail(key, f"expected {n} numbers {what}, got {got}")
    return np.array([parse_number(v, f"{key}[{k}]") for k, v in enumerate(value)])


def parse_pose(value: Any, key: str) -> FloatArray:
    return parse_numbers(value, key, 6, "[x, y, z, a, b, g] (m, rad)")


def parse_interval(value: Any, key: str) -> tuple[float, float]:
    lo, hi = parse_numbers(value, key, 2, "[low, high]")
    if lo > hi:
        raise fail(key, f"expected low <= high, got [{lo}, {hi}]")
    return float(lo), float(hi)


def parse_bounds(value: Any, key: str) -> FloatArray:
    out = np.stack([np.full(6, -np.inf), np.full(6, np.inf)])
    if value is None:
        return out
    for axis, interval in parse_mapping(value, key, set(AXES)).items():
        out[:, AXES.index(axis)] = parse_interval(interval, f"{key}.{axis}")
    return out
