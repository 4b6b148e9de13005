"""Joint limits of the Panda as arrays, and a check that names every violation.

API
---
``JointLimits`` (frozen): ``names`` (7 str), ``lower``, ``upper`` (rad), ``velocity`` (rad/s),
``acceleration`` (rad/s^2), ``jerk`` (rad/s^3), ``effort`` (Nm), ``effort_rate`` (Nm/s), each
shape (7,). ``JointLimits.from_params(params)`` / ``panda_limits()``.

``check_limits(limits, q=None, qd=None, tau=None, *, tolerance=0.0) -> list[LimitViolation]``
for one sample (7,) or a trajectory (K, 7). ``LimitViolation``: ``joint`` (name),
``quantity`` (``"position"``, ``"velocity"``, ``"torque"``), ``sample`` (row index), ``value``,
``limit`` (the bound that was crossed, signed) and ``excess`` (> 0, same unit).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skills.validation import as_float_array, check_finite

from .errors import RobotError
from .params import N_JOINTS, PandaParams, panda_params

FloatArray = NDArray[np.float64]
Quantity = Literal["position", "velocity", "torque"]


@dataclass(frozen=True)
class JointLimits:
    """Datasheet limits of the 7 joints (FCI spec, Panda); every array has shape (7,)."""

    names: tuple[str, ...]
    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    jerk: FloatArray
    effort: FloatArray
    effort_rate: FloatArray

    @classmethod
    def from_params(cls, p: PandaParams) -> JointLimits:
        """The limits stored in :class:`~sim.robot.params.PandaParams`."""
        return cls(names=p.joint_names, lower=p.lower, upper=p.upper, velocity=p.velocity,
                   acceleration=p.acceleration, jerk=p.jerk, effort=p.effort,
                   effort_rate=p.effort_rate)


def panda_limits() -> JointLimits:
    """The packaged Panda joint limits."""
    return JointLimits.from_params(panda_params())


@dataclass(frozen=True)
class LimitViolation:
    """One joint quantity outside its limit.

    Attributes
    ----------
    joint : str
        Joint name, e.g. ``"panda_joint4"``.
    quantity : {"position", "velocity", "torque"}
    sample : int
        Row of the checked array (0 for a single sample).
    value : float
        The offending value (rad, rad/s or Nm).
    limit : float
        The bound it crossed (signed: the lower or upper position bound, +-max speed/torque).
    excess : float
        ``|value - limit|`` > 0, same unit.
    """

    joint: str
    quantity: Quantity
    sample: int
    value: float
    limit: float
    excess: float

    def __str__(self) -> str:
        return (f"{self.joint} {self.quantity} {self.value:.6g} beyond limit {self.limit:.6g} "
                f"by {self.excess:.3g} (sample {self.sample})")


def _rows(a: ArrayLike, name: str) -> FloatArray:
    arr = check_finite(as_float_array(a, name), name)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != N_JOINTS:
        raise RobotError(f"Expected {name} with shape ({N_JOINTS},) or (K, {N_JOINTS}), got "
                         f"shape {np.shape(a)}")
    return arr


def _violations(values: FloatArray, lo: FloatArray, hi: FloatArray, quantity: Quantity,
                names: tuple[str, ...], tolerance: float) -> list[LimitViolation]:
    out: list[LimitViolation] = []
    for bound, sign in ((hi, 1.0), (lo, -1.0)):
        excess = sign * (values - bound)
        for k, j in np.argwhere(excess > tolerance):
            out.append(LimitViolation(joint=names[j], quantity=quantity, sample=int(k),
                                      value=float(values[k, j]), limit=float(bound[j]),
                                      excess=float(excess[k, j])))
    return out


def check_limits(limits: JointLimits, q: ArrayLike | None = None, qd: ArrayLike | None = None,
                 tau: ArrayLike | None = None, *, tolerance: float = 0.0
                 ) -> list[LimitViolation]:
    """Every position, velocity and torque outside the datasheet limits.

    Parameters
    ----------
    limits : JointLimits
    q : array-like, shape (7,) or (K, 7), optional
        Joint positions, rad; checked against ``[lower, upper]``.
    qd : array-like, shape (7,) or (K, 7), optional
        Joint velocities, rad/s; checked against ``+-velocity``.
    tau : array-like, shape (7,) or (K, 7), optional
        Joint torques, Nm; checked against ``+-effort``.
    tolerance : float
        Excess tolerated before a value counts as a violation (same unit as the quantity).

    Returns
    -------
    list of LimitViolation
        Sorted by sample, then quantity (position, velocity, torque), then joint; empty if all
        values are within limits.
    """
    out: list[LimitViolation] = []
    if q is not None:
        out += _violations(_rows(q, "q"), limits.lower, limits.upper, "position", limits.names,
                           tolerance)
    if qd is not None:
        out += _violations(_rows(qd, "qd"), -limits.velocity, limits.velocity, "velocity",
                           limits.names, tolerance)
    if tau is not None:
        out += _violations(_rows(tau, "tau"), -limits.effort, limits.effort, "torque",
                           limits.names, tolerance)
    order = {"position": 0, "velocity": 1, "torque": 2}
    return sorted(out, key=lambda v: (v.sample, order[v.quantity], v.joint))
