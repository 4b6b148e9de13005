"""Clocks implementing :class:`engine.ports.Clock`.

- :class:`ManualClock`: deterministic test clock; ``sleep(dt)`` advances time instantly.
- :class:`WallClock`: real time (monotonic), for hardware.

Devices that progress with time (the fake cell in :mod:`engine.fake`) read ``clock.now()``
lazily whenever they are queried, so they work with either clock and need no callbacks.
"""

from __future__ import annotations

import math
import time

from .errors import BadInput


def check_seconds(seconds: float) -> float:
    """``seconds`` as a float, or :class:`BadInput` unless it is finite and >= 0."""
    value = float(seconds)
    if not math.isfinite(value) or value < 0.0:
        raise BadInput(f"Expected a finite duration >= 0 s to sleep, got {seconds!r}")
    return value


class ManualClock:
    """A clock that only moves when told to: ``sleep`` advances it at once.

    Parameters
    ----------
    start : float
        Initial time [s].
    """

    def __init__(self, start: float = 0.0) -> None:
        self._now = float(start)

    def now(self) -> float:
        """Current time [s]."""
        return self._now

    def sleep(self, seconds: float) -> None:
        """Advance time by ``seconds`` (>= 0) without waiting."""
        self._now += check_seconds(seconds)

    def advance(self, seconds: float) -> None:
        """Same as :meth:`sleep`; reads better in tests."""
        self.sleep(seconds)

    def __repr__(self) -> str:
        return f"ManualClock(now={self._now:.6f})"


class WallClock:
    """Real time from :func:`time.monotonic`, relative to the moment the clock was made."""

    def __init__(self) -> None:
        self._origin = time.monotonic()

    def now(self) -> float:
        """Seconds since the clock was created."""
        return time.monotonic() - self._origin

    def sleep(self, seconds: float) -> None:
        """Block for ``seconds`` of real time."""
        time.sleep(check_seconds(seconds))
