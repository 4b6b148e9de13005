"""A sampled trajectory with its first two time derivatives."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Trajectory:
    """Positions, velocities and accelerations at common time stamps.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Strictly increasing time stamps [s].
    y : ndarray, shape (K, d)
        Positions (joint angles [rad], Cartesian coordinates [m], ...).
    yd : ndarray, shape (K, d)
        Velocities ``dy/dt`` [unit/s].
    ydd : ndarray, shape (K, d)
        Accelerations ``d^2y/dt^2`` [unit/s^2].
    """

    t: FloatArray
    y: FloatArray
    yd: FloatArray
    ydd: FloatArray

    @property
    def n_samples(self) -> int:
        """Number of samples K."""
        return int(self.t.shape[0])

    @property
    def n_dims(self) -> int:
        """Number of degrees of freedom d."""
        return int(self.y.shape[1])
