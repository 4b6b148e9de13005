"""Motion handles of the simulated cell (:class:`engine.ports.Motion`) and joint trajectories.

A :class:`SimMotion` is advanced by the cell while its clock sleeps; reading its status never
moves time. :class:`JointTrajectory` samples a (K, 7) joint path by linear interpolation of
positions and of finite-difference velocities (a dense trajectory from the engine or from the
IK of a Cartesian path).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from engine.errors import DeviceError
from engine.ports import MotionStatus

FloatArray = NDArray[np.float64]


class SimMotion:
    """A device action in progress; see :class:`engine.ports.Motion`.

    Parameters
    ----------
    device : str
        Device name (for messages).
    start : float
        Cell time it started [s].
    duration : float
        Planned duration [s] (> 0).
    on_cancel : callable, optional
        Called once by :meth:`cancel` while running (the device holds still).
    """

    def __init__(self, device: str, start: float, duration: float,
                 on_cancel: Callable[[], None] | None = None) -> None:
        self.device = device
        self.start = float(start)
        self.duration = max(float(duration), 1e-9)
        self._status = MotionStatus.RUNNING
        self._error: DeviceError | None = None
        self._progress = 0.0
        self._on_cancel = on_cancel

    @property
    def status(self) -> MotionStatus:
        """Current state; RUNNING until it ends."""
        return self._status

    @property
    def error(self) -> DeviceError | None:
        """Why it FAILED (None otherwise)."""
        return self._error

    @property
    def progress(self) -> float:
        """Fraction of the planned duration done, in [0, 1]."""
        return self._progress

    @property
    def running(self) -> bool:
        """True while RUNNING."""
        return self._status is MotionStatus.RUNNING

    def elapsed(self, now: float) -> float:
        """Time since start, clipped to [0, duration] (s)."""
        return min(max(now - self.start, 0.0), self.duration)

    def update_progress(self, now: float) -> None:
        """Set progress from the time ``now`` [s]."""
        self._progress = self.elapsed(now) / self.duration

    def succeed(self) -> None:
        """End with SUCCEEDED (progress 1)."""
        if self.running:
            self._progress = 1.0
            self._status = MotionStatus.SUCCEEDED

    def fail(self, error: DeviceError) -> None:
        """End with FAILED and ``error``."""
        if self.running:
            self._error = error
            self._status = MotionStatus.FAILED

    def stop(self) -> None:
        """End with STOPPED (no callback)."""
        if self.running:
            self._status = MotionStatus.STOPPED

    def cancel(self) -> None:
        """Stop as soon as safely possible; status becomes STOPPED and the device holds."""
        if self.running:
            self._status = MotionStatus.STOPPED
            if self._on_cancel is not None:
                self._on_cancel()

    def __repr__(self) -> str:
        return (f"SimMotion({self.device!r}, status={self._status.value}, "
                f"progress={self._progress:.2f})")


class JointTrajectory:
    """Joint positions ``q`` (K, n) at times ``t`` (K,) from 0 [s]; linear interpolation.

    Velocities are the central finite differences of ``q`` (K, n), interpolated linearly too.
    Inputs are trusted (validated by the arm).
    """

    def __init__(self, t: FloatArray, q: FloatArray) -> None:
        self.t = np.asarray(t, dtype=np.float64)
        self.q = np.asarray(q, dtype=np.float64)
        if len(self.t) > 1:
            self.qd = np.gradient(self.q, self.t, axis=0)
            self.qd[0] = 0.0 if np.allclose(self.q[0], self.q[1]) else self.qd[0]
        else:
            self.qd = np.zeros_like(self.q)
        self.duration = float(self.t[-1])

    def sample(self, time: float) -> tuple[FloatArray, FloatArray]:
        """Positions (n,) and velocities (n,) at ``time`` (clipped to [0, duration])."""
        t = self.t
        if time <= t[0]:
            return self.q[0].copy(), self.qd[0].copy()
        if time >= t[-1]:
            return self.q[-1].copy(), np.zeros(self.q.shape[1])
        k = int(np.searchsorted(t, time, side="right")) - 1
        u = (time - t[k]) / (t[k + 1] - t[k])
        return (self.q[k] + u * (self.q[k + 1] - self.q[k]),
                self.qd[k] + u * (self.qd[k + 1] - self.qd[k]))

    def acceleration(self, time: float) -> FloatArray:
        """Finite-difference acceleration (n,) at ``time`` (for model-based torques)."""
        if len(self.t) < 3 or time >= self.t[-1]:
            return np.zeros(self.q.shape[1])
        k = min(max(int(np.searchsorted(self.t, time, side="right")) - 1, 0), len(self.t) - 2)
        return np.asarray((self.qd[k + 1] - self.qd[k]) / (self.t[k + 1] - self.t[k]))


class ArmMotion(SimMotion):
    """An arm motion along a :class:`JointTrajectory`.

    Attributes
    ----------
    trajectory : JointTrajectory
    kind : str
        ``joint``, ``cartesian`` or ``primitive`` (for events).
    collide_at : float or None
        Progress at which an injected ``collision`` fault stops the motion.
    """

    def __init__(self, trajectory: JointTrajectory, start: float, kind: str,
                 on_cancel: Callable[[], None] | None = None,
                 collide_at: float | None = None) -> None:
        super().__init__("arm", start, trajectory.duration, on_cancel)
        self.trajectory = trajectory
        self.kind = kind
        self.collide_at = collide_at


class TimedMotion(SimMotion):
    """A tool action that ends after ``duration``; ``finish`` decides the outcome then.

    ``tick(now)`` is called by the cell after every advance; ``finish()`` returns None for
    success or the error that fails the motion.
    """

    def __init__(self, device: str, start: float, duration: float,
                 finish: Callable[[], DeviceError | None],
                 tick: Callable[[float], None] | None = None) -> None:
        super().__init__(device, start, duration)
        self._finish = finish
        self._tick = tick

    def advance(self, now: float) -> None:
        """Update progress; end the motion when its time is up."""
        if not self.running:
            return
        self.update_progress(now)
        if self._tick is not None:
            self._tick(self.elapsed(now))
        if now - self.start >= self.duration - 1e-12:
            err = self._finish()
            if err is None:
                self.succeed()
            else:
                self.fail(err)
