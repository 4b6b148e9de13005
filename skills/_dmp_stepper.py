"""Step-by-step integration of a DMP for a control loop (re-exported by :mod:`skills.dmp`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._lti import discretise
from .basis import RBFBasis
from .validation import check_positive, check_vector

if TYPE_CHECKING:
    from .dmp import DMP

FloatArray = NDArray[np.float64]
#: Time-stamp tolerance [s] when deciding whether ``tau`` is a whole number of steps.
TIME_TOL = 1e-9


def amplitude_factor(start: FloatArray, goal: FloatArray, scaling: str) -> FloatArray:
    """Diagonal of the amplitude factor ``S`` of (A.41), shape (d,): ``g - y0`` or ones."""
    if scaling == "amplitude":
        return goal - start
    return np.ones_like(goal)


class DMPStepper:
    """Step-by-step integration of a :class:`DMP` for a control loop.

    Each :meth:`step` advances ``dt`` with the exact one-step matrices of
    :func:`skills._lti.discretise` (first-order hold on the forcing input), so the sequence
    of steps reproduces :meth:`DMP.rollout` sample for sample. After ``t >= tau`` the
    attractor keeps integrating (the phase keeps decaying) and :attr:`done` is True.

    Attributes
    ----------
    dt : float
        Step [s].
    k : int
        Steps taken since :meth:`reset`.
    """

    def __init__(self, dmp: DMP, dt: float) -> None:
        self.dt = check_positive(dt, "dt")
        self.dmp = dmp
        tau = dmp.duration_
        self._tau = tau
        self._h = self.dt / tau
        self._ax = dmp.alpha_x
        phi, g0, g1 = discretise(dmp.alpha_z, dmp.beta_z, self._h)
        #: X[k+1] = M @ [y; z; F_k; F_{k+1}] + C, with the constant goal input folded into C.
        self._m = np.column_stack([phi, g0, g1])
        self._c = np.outer(g0 + g1, dmp.alpha_z * dmp.beta_z * dmp.goal_)
        basis = RBFBasis(dmp.n_weights, dmp.alpha_x)
        self._centres = basis.centres
        self._widths = basis.widths
        self._w = dmp.weights_ * amplitude_factor(dmp.start_, dmp.goal_, dmp.scaling)
        d = dmp.n_dims
        self._buf = np.zeros((4, d))
        self._next = np.zeros((2, d))
        self._e = np.zeros(dmp.n_weights)
        self.reset()

    def _forcing_into(self, x: float, out: FloatArray) -> None:
        e = self._e
        np.subtract(x, self._centres, out=e)
        np.multiply(e, e, out=e)
        np.multiply(e, self._widths, out=e)
        np.subtract(e.min(), e, out=e)
        np.exp(e, out=e)
        np.multiply(e, x / e.sum(), out=e)
        np.dot(e, self._w, out=out)

    def reset(self) -> None:
        """Return to the start state, ``t = 0``: at the start, moving with ``start_velocity_``
        (zero: at rest)."""
        self.k = 0
        self._buf[0] = self.dmp.start_
        self._buf[1] = self._tau * self.dmp.start_velocity_
        self._forcing_into(1.0, self._buf[2])

    @property
    def t(self) -> float:
        """Current time ``k dt`` [s]."""
        return self.k * self.dt

    @property
    def x(self) -> float:
        """Current phase ``exp(-alpha_x t / tau)``."""
        return math.exp(-self._ax * self._h * self.k)

    @property
    def done(self) -> bool:
        """True once ``t >= tau`` (up to 1e-9 s)."""
        return self.k * self.dt >= self._tau - TIME_TOL

    @property
    def y(self) -> FloatArray:
        """Current position, shape (n_dims,) (a copy)."""
        return self._buf[0].copy()

    @property
    def yd(self) -> FloatArray:
        """Current velocity ``z / tau``, shape (n_dims,)."""
        return self._buf[1] / self._tau

    def step(self, y_measured: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
        """Advance one step of ``dt``.

        Parameters
        ----------
        y_measured : array-like, shape (n_dims,), optional
            Measured position that replaces the current one before the step (closed loop).

        Returns
        -------
        y, yd : ndarray, shape (n_dims,)
            Position and velocity at the new time ``t``.
        """
        buf = self._buf
        if y_measured is not None:
            buf[0] = check_vector(y_measured, "y_measured", buf.shape[1])
        self.k += 1
        self._forcing_into(math.exp(-self._ax * self._h * self.k), buf[3])
        nxt = self._next
        np.dot(self._m, buf, out=nxt)
        nxt += self._c
        buf[:2] = nxt
        buf[2] = buf[3]
        return nxt[0].copy(), nxt[1] / self._tau
