"""Algorithm 1: Euler integration of an AL-DMP at a constant time step, for a control loop.

Each step evaluates the arc-length derivatives (3.30)-(3.32) at the current state, the speed
``sdot(x)`` (3.48, floored as in :mod:`skills.speed_profile`), the time derivatives
``ydot = sdot y'``, ``zdot = sdot z'``, ``xdot = sdot x'`` ((3.52), (3.59), (3.54)) and
takes an Euler step. The last step is shortened so that the phase lands exactly on
``exp(-alpha_x)`` (``s = L``); the stepper is then :attr:`ALDMPStepper.done`. It agrees with
the exact :meth:`skills.aldmp.ALDMP.rollout` to O(dt).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .basis import RBFBasis
from .dmp import amplitude_factor
from .speed_profile import floored_speed, grid_design
from .validation import check_positive, check_vector

if TYPE_CHECKING:
    from .aldmp import ALDMP

FloatArray = NDArray[np.float64]

#: Grid on which the peak fitted speed (and so the speed floor) is found.
_FLOOR_GRID = 4001


def _row(x: float, centres: FloatArray, widths: FloatArray) -> FloatArray:
    e = widths * (x - centres) ** 2
    psi = np.exp(-(e - e.min()))
    return psi * (x / psi.sum())


class ALDMPStepper:
    """Step-by-step reproduction of an :class:`~skills.aldmp.ALDMP` (Algorithm 1).

    Attributes
    ----------
    dt : float
        Step [s].
    k : int
        Steps taken since :meth:`reset`.
    """

    def __init__(self, aldmp: ALDMP, dt: float) -> None:
        self.dt = check_positive(dt, "dt")
        self.aldmp = aldmp
        self._L = aldmp.length_
        self._az, self._bz, self._ax = aldmp.alpha_z, aldmp.beta_z, aldmp.alpha_x
        self._goal = np.array(aldmp.goal_)
        basis = RBFBasis(aldmp.n_weights, aldmp.alpha_x)
        self._c, self._h = basis.centres, basis.widths
        self._w = aldmp.weights_ * amplitude_factor(aldmp.start_, aldmp.goal_, aldmp.scaling)
        sbasis = RBFBasis(aldmp.n_speed_weights, aldmp.alpha_x)
        self._sc, self._sh = sbasis.centres, sbasis.widths
        self._v = np.array(aldmp.speed_weights_)
        design = grid_design(_FLOOR_GRID, aldmp.n_speed_weights, aldmp.alpha_x)
        _, self._floor = floored_speed(1.0 + design @ self._v)
        self._x_end = math.exp(-aldmp.alpha_x)
        self.reset()

    def reset(self) -> None:
        """Return to the start: ``y = y0``, ``z = L y'(0)``, ``x = 1``, ``t = 0``."""
        self.k = 0
        self._t = 0.0
        self._y = np.array(self.aldmp.start_)
        self._z = self._L * np.array(self.aldmp.start_tangent_)
        self._x = 1.0
        self._done = False
        self._rates = self._derivatives()

    def _derivatives(self) -> tuple[FloatArray, FloatArray, float]:
        """Steps 1-3 of Algorithm 1: time derivatives ``ydot, zdot, xdot`` at the state."""
        x = self._x
        f = _row(x, self._c, self._h) @ self._w
        sdot = max(1.0 + float(_row(x, self._sc, self._sh) @ self._v), self._floor)
        scale = sdot / self._L
        zd = (self._az * (self._bz * (self._goal - self._y) - self._z) + f) * scale
        return self._z * scale, zd, -self._ax * x * scale

    @property
    def t(self) -> float:
        """Time since :meth:`reset` [s] (the last step may be shorter than ``dt``)."""
        return self._t

    @property
    def x(self) -> float:
        """Current phase."""
        return self._x

    @property
    def s(self) -> float:
        """Current arc length ``-L ln(x) / alpha_x`` [units of y]."""
        return -self._L * math.log(self._x) / self._ax

    @property
    def done(self) -> bool:
        """True once the phase reached ``exp(-alpha_x)`` (``s = L``)."""
        return self._done

    @property
    def y(self) -> FloatArray:
        """Current position, shape (n_dims,) (a copy)."""
        return self._y.copy()

    @property
    def yd(self) -> FloatArray:
        """Current velocity, shape (n_dims,); zero once :attr:`done`."""
        return np.zeros_like(self._y) if self._done else self._rates[0].copy()

    def step(self, y_measured: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
        """Advance one step of ``dt`` (step 4 of Algorithm 1).

        Parameters
        ----------
        y_measured : array-like, shape (n_dims,), optional
            Measured position that replaces the current one before the step (closed loop).

        Returns
        -------
        y, yd : ndarray, shape (n_dims,)
            Position and velocity at the new time; after the end, the end position and zero.
        """
        if self._done:
            return self._y.copy(), np.zeros_like(self._y)
        if y_measured is not None:
            self._y = check_vector(y_measured, "y_measured", self._y.size).copy()
            self._rates = self._derivatives()
        yd, zd, xd = self._rates
        h = self.dt
        if self._x + xd * h <= self._x_end:
            h = (self._x - self._x_end) / -xd
            self._done = True
        self._y += yd * h
        self._z += zd * h
        self._x = self._x_end if self._done else self._x + xd * h
        self._t += h
        self.k += 1
        self._rates = self._derivatives()
        return self._y.copy(), self.yd
