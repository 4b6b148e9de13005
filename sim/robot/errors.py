"""Errors raised by the robot model (:mod:`sim.robot`).

:class:`RobotError` is a :class:`ValueError`, so callers that only care about "bad input" can
catch one type. Messages say what was expected, what came and how to fix it.
"""

from __future__ import annotations


class RobotError(ValueError):
    """Base class of every error raised by :mod:`sim.robot`."""


class UnknownFrameError(RobotError):
    """A frame, link or joint name is not part of the robot model."""


class IKError(RobotError):
    """Inverse kinematics did not reach the target within tolerance.

    Attributes
    ----------
    position_residual : float
        Remaining position error, m.
    orientation_residual : float
        Remaining orientation error (rotation angle), rad.
    iterations : int
        Iterations spent (summed over restarts).
    q_best : ndarray, shape (7,) or None
        The configuration with the smallest residual found, rad.
    """

    def __init__(self, message: str, *, position_residual: float, orientation_residual: float,
                 iterations: int, q_best: object = None) -> None:
        super().__init__(message)
        self.position_residual = position_residual
        self.orientation_residual = orientation_residual
        self.iterations = iterations
        self.q_best = q_best
