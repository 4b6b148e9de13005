"""Motion handle of the fake cell (implements :class:`engine.ports.Motion`)."""

from __future__ import annotations

from collections.abc import Callable

from ..errors import DeviceError
from ..ports import MotionStatus


class FakeMotion:
    """An action in progress. Reading any property first brings the fake world up to the
    clock's current time (``sync``), so the motion advances lazily as time passes.

    Parameters
    ----------
    sync : callable
        Brings the world to ``clock.now()``.
    start, duration : float
        Start time and planned duration [s].
    now : callable
        The clock's ``now``.
    on_cancel : callable
        Called with this motion when it is cancelled while running.
    """

    def __init__(self, sync: Callable[[], None], now: Callable[[], float], start: float,
                 duration: float, on_cancel: Callable[[FakeMotion], None]) -> None:
        self._sync = sync
        self._now = now
        self.start = start
        self.duration = duration
        self._on_cancel = on_cancel
        self._status = MotionStatus.RUNNING
        self._error: DeviceError | None = None
        self._progress = 0.0

    @property
    def status(self) -> MotionStatus:
        """Current state; RUNNING until it ends."""
        self._sync()
        return self._status

    @property
    def error(self) -> DeviceError | None:
        """Why it FAILED (None otherwise)."""
        self._sync()
        return self._error

    @property
    def progress(self) -> float:
        """Fraction of the planned duration done, in [0, 1]."""
        self._sync()
        if self._status is not MotionStatus.RUNNING:
            return self._progress
        if self.duration <= 0.0:
            return 1.0
        return min(1.0, max(0.0, (self._now() - self.start) / self.duration))

    def cancel(self) -> None:
        """Stop as soon as possible (now); status becomes STOPPED."""
        self._sync()
        if self._status is MotionStatus.RUNNING:
            self._on_cancel(self)

    def finish(self, status: MotionStatus, error: DeviceError | None = None,
               progress: float | None = None) -> None:
        """End the motion (called by the fake world)."""
        if self._status is not MotionStatus.RUNNING:
            return
        if progress is None:
            progress = 1.0 if status is MotionStatus.SUCCEEDED else self._elapsed_fraction()
        self._progress = progress
        self._status = status
        self._error = error

    def _elapsed_fraction(self) -> float:
        if self.duration <= 0.0:
            return 1.0
        return min(1.0, max(0.0, (self._now() - self.start) / self.duration))

    def __repr__(self) -> str:
        return f"FakeMotion(status={self._status.value}, start={self.start}, " \
               f"duration={self.duration})"
