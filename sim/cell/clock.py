"""The simulated cell's clock: ``sleep(dt)`` advances the physics by ``dt``.

Implements :class:`engine.ports.Clock`; :func:`engine.ports.wait` therefore drives the
simulation. ``now()`` never moves time.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from engine.errors import BadInput


class SimClock:
    """Cell time [s] owned by the cell core.

    Parameters
    ----------
    now : callable
        Returns the core's time.
    advance : callable
        Advances the core by a duration [s].
    """

    def __init__(self, now: Callable[[], float], advance: Callable[[float], None]) -> None:
        self._now = now
        self._advance = advance

    def now(self) -> float:
        """Current cell time [s]."""
        return self._now()

    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` (>= 0) of cell time pass (steps the simulation)."""
        value = float(seconds)
        if not math.isfinite(value) or value < 0.0:
            raise BadInput(f"Expected a finite duration >= 0 s to sleep, got {seconds!r}")
        if value > 0.0:
            self._advance(value)
