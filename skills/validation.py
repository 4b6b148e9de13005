"""Validation at the public boundary; inner functions trust their input.

Each ``check_*`` returns a clean float64 array (or value) or raises an error from
:mod:`skills.errors` whose message says what was expected and what came.
"""

from __future__ import annotations

from collections.abc import Collection
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import (
    LimitError,
    NonFiniteError,
    ShapeError,
    TimeError,
    TooFewSamplesError,
    UnknownOptionError,
)

FloatArray = NDArray[np.float64]
#: Largest position a trajectory may hold [m or rad]: far beyond any robot, small enough that
#: squares and sums of positions stay finite in double precision (1e6).
MAX_COORDINATE = 1e6
#: Shortest time a trajectory may span [s] (1 ms, one sample period of a 1 kHz controller):
#: no taught motion is shorter; a shorter span is a wrong time unit (ns read as s) or a broken
#: recorder, and gives speeds of 1e9 and more.
MIN_SPAN = 1e-3


def _describe(a: Any) -> str:
    arr = np.asarray(a)
    return f"an array of shape {arr.shape}"


def as_float_array(a: ArrayLike, name: str) -> FloatArray:
    """``a`` as a float64 array, raising :class:`ShapeError` for ragged or non-numeric input."""
    try:
        return np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"Expected {name} to be a numeric array, got {type(a).__name__}: {exc}"
                         ) from None


def check_finite(a: FloatArray, name: str) -> FloatArray:
    """Raise :class:`NonFiniteError` when ``a`` holds NaN or inf."""
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))
        where = tuple(int(i) for i in bad[0])
        raise NonFiniteError(
            f"Expected finite values in {name}, got {a[where]} at index {where} "
            f"({len(bad)} non-finite value(s) in all)"
        )
    return a


def check_array(a: ArrayLike, name: str, ndim: int, shape: tuple[int | None, ...] | None = None
                ) -> FloatArray:
    """Return ``a`` as a finite float64 array with ``ndim`` dimensions.

    Parameters
    ----------
    a : array-like
        The input.
    name : str
        Name used in error messages.
    ndim : int
        Required number of dimensions.
    shape : tuple of int or None, optional
        Required size per axis; ``None`` entries accept any size.
    """
    arr = as_float_array(a, name)
    if arr.ndim != ndim or (shape is not None and any(
            s is not None and s != n for s, n in zip(shape, arr.shape, strict=False))):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")" if shape \
            else f"{ndim} dimension(s)"
        raise ShapeError(f"Expected {name} with shape {want}, got {_describe(arr)}")
    return check_finite(arr, name)


def check_vector(a: ArrayLike, name: str, size: int | None = None) -> FloatArray:
    """Return ``a`` as a finite 1-D float64 array, optionally of a given size."""
    return check_array(a, name, 1, (size,))


def check_positive(value: float, name: str) -> float:
    """Return ``value`` as a float, raising :class:`TimeError` unless it is finite and > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TimeError(f"Expected {name} to be a positive number, got {value!r}") from None
    if not np.isfinite(v) or v <= 0.0:
        raise TimeError(f"Expected {name} > 0, got {v}")
    return v


def check_count(value: int, name: str, minimum: int = 1) -> int:
    """Return ``value`` as an int, raising :class:`ShapeError` unless it is >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ShapeError(f"Expected {name} to be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ShapeError(f"Expected {name} >= {minimum}, got {value}")
    return int(value)


def check_times(t: ArrayLike, name: str = "t") -> FloatArray:
    """Return time stamps as a finite, strictly increasing 1-D array."""
    arr = check_vector(t, name)
    if arr.size >= 2:
        dt = np.diff(arr)
        if np.any(dt <= 0.0):
            k = int(np.argmax(dt <= 0.0))
            raise TimeError(
                f"Expected strictly increasing {name}, got {name}[{k}] = {arr[k]!r} followed by "
                f"{name}[{k + 1}] = {arr[k + 1]!r}; remove repeated or out-of-order samples"
            )
    return arr


def check_trajectory(t: ArrayLike, y: ArrayLike, min_samples: int = 2,
                     n_dims: int | None = None) -> tuple[FloatArray, FloatArray]:
    """Validate a sampled trajectory ``(t, y)``.

    Parameters
    ----------
    t : array-like, shape (K,)
        Strictly increasing time stamps [s], spanning at least :data:`MIN_SPAN`.
    y : array-like, shape (K, d) or (K,)
        Samples, at most :data:`MAX_COORDINATE` in magnitude; a 1-D ``y`` is read as one
        degree of freedom.
    min_samples : int
        Smallest accepted K.
    n_dims : int or None
        Required d, if any.

    Returns
    -------
    t : ndarray, shape (K,)
    y : ndarray, shape (K, d)
    """
    t_arr = check_times(t)
    y_arr = as_float_array(y, "y")
    if y_arr.ndim == 1:
        y_arr = y_arr[:, None]
    y_arr = check_array(y_arr, "y", 2, (t_arr.size, n_dims))
    big = float(np.max(np.abs(y_arr))) if y_arr.size else 0.0
    if big > MAX_COORDINATE:
        raise LimitError(f"Expected positions of at most {MAX_COORDINATE:g} (m or rad), got "
                         f"{big:.3g}; a demonstration holds joint or Cartesian positions")
    span = float(t_arr[-1] - t_arr[0]) if t_arr.size >= 2 else 0.0
    if t_arr.size >= 2 and span < MIN_SPAN:
        raise TimeError(f"Expected a trajectory lasting at least {MIN_SPAN:g} s, got {span:.3g} s "
                        f"over {t_arr.size} samples; the time column must be in seconds")
    if t_arr.size < min_samples:
        raise TooFewSamplesError(
            f"Expected at least {min_samples} samples, got {t_arr.size}; record a longer "
            f"demonstration or use fewer basis functions"
        )
    return t_arr, y_arr


def check_option(value: str, name: str, valid: Collection[str]) -> str:
    """Return ``value`` if it is one of ``valid``, else raise :class:`UnknownOptionError`."""
    if value not in valid:
        choices = ", ".join(repr(v) for v in sorted(valid))
        raise UnknownOptionError(f"Unknown {name} {value!r}; expected one of {choices}")
    return value
