"""Kinematics and dynamics of the Panda on Pinocchio, built from the project's URDF string.

Every pose is expressed in the robot base frame ``panda_link0`` (``<frame>2base``); the caller
composes with ``base2world`` (the robot sits on a rail carriage). Gravity is given in base axes.
Velocities/Jacobians are base-aligned (Pinocchio ``LOCAL_WORLD_ALIGNED``): ``J @ qd`` is
``[v; w]``, the linear velocity of the frame origin and the angular velocity, in base axes.

API
---
``RobotModel(tool="tool_changer", *, gravity=(0, 0, -9.81))``
    attributes ``tool``, ``urdf`` (str), ``joint_names`` (7 str), ``n_joints`` = 7,
    ``flange_frame`` (``"panda_link8"``), ``tool_frame`` (``"tool_changer_face"`` or the flange),
    ``limits`` (:class:`~sim.robot.limits.JointLimits`), ``home`` (7,), ``model``/``data``
    (Pinocchio; one ``data`` per instance, so a RobotModel is not thread-safe).
``frame_transform(q, frame) -> (4, 4)``, ``frame_pose(q, frame) -> (7,)`` [x,y,z,qw,qx,qy,qz];
``flange_transform/flange_pose/tool_transform/tool_pose(q)``.
``jacobian(q, frame=None) -> (6, 7)`` (``frame=None``: tool frame).
``inverse_kinematics(target2base (4,4), q_seed, frame=None, *, position_tolerance=1e-5,
orientation_tolerance=1e-4, max_iterations=300, restarts=0, rng=None) -> (7,)``;
``inverse_kinematics_pose(pose (7,), q_seed, ...)``; raise :class:`~sim.robot.errors.IKError`.
``rnea(q, qd, qdd, wrench=None) -> (7,)``; ``gravity_torques(q)``; ``mass_matrix(q) -> (7, 7)``;
``friction_torques(qd)`` (Gaz et al. 2019); ``torques_along(q, qd, qdd, wrenches=None) -> (K, 7)``.
``check_limits(q=None, qd=None, tau=None, *, tolerance=0.0) -> list[LimitViolation]``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from skills.rotations import check_matrix
from skills.validation import as_float_array, check_finite

from ..conventions import pose7_from_transform, transform_from_pose7
from .errors import IKError, RobotError, UnknownFrameError
from .ik import IKResult, solve_ik
from .limits import LimitViolation, check_limits, panda_limits
from .params import N_JOINTS, panda_params
from .urdf import FLANGE_LINK, Tool, panda_urdf, tool_frame_name

FloatArray = NDArray[np.float64]


def _checked(a: ArrayLike, name: str, shape: tuple[int, ...]) -> FloatArray:
    arr = check_finite(as_float_array(a, name), name)
    if arr.shape != shape:
        raise RobotError(f"Expected {name} with shape {shape}, got shape {arr.shape}")
    return arr


def _rows(a: ArrayLike, name: str, n_rows: int | None = None) -> FloatArray:
    arr = check_finite(as_float_array(a, name), name)
    if arr.ndim != 2 or arr.shape[1] != N_JOINTS or (n_rows is not None and
                                                      arr.shape[0] != n_rows):
        rows = "K" if n_rows is None else str(n_rows)
        raise RobotError(f"Expected {name} with shape ({rows}, {N_JOINTS}), got shape "
                         f"{arr.shape}")
    return arr


class RobotModel:
    """The Panda (with the tool changer by default) as a Pinocchio model; see module docstring.

    Parameters
    ----------
    tool : {"tool_changer", None}
        Passed to :func:`~sim.robot.urdf.panda_urdf`.
    gravity : sequence of 3 floats
        Gravity in base axes, m/s^2.
    """

    n_joints = N_JOINTS

    def __init__(self, tool: Tool = "tool_changer", *,
                 gravity: Sequence[float] = (0.0, 0.0, -9.81)) -> None:
        self.tool = tool
        self.urdf = panda_urdf(tool)
        self.model = pin.buildModelFromXML(self.urdf)
        g = _checked(gravity, "gravity", (3,))
        self.model.gravity = pin.Motion(np.concatenate([g, np.zeros(3)]))
        self.data = self.model.createData()
        self.limits = panda_limits()
        self.joint_names = self.limits.names
        self.flange_frame = FLANGE_LINK
        self.tool_frame = tool_frame_name(tool)
        self.home = panda_params().home
        self._frame_ids = {f.name: i for i, f in enumerate(self.model.frames)
                           if f.type == pin.FrameType.BODY}
        self._phi = panda_params().friction_phi

    # ----------------------------------------------------------------- frames
    @property
    def frame_names(self) -> tuple[str, ...]:
        """Names of the link frames, base first."""
        return tuple(self._frame_ids)

    def frame_id(self, frame: str | None) -> int:
        """Pinocchio id of link frame ``frame`` (``None``: the tool frame)."""
        name = self.tool_frame if frame is None else frame
        try:
            return self._frame_ids[name]
        except KeyError:
            raise UnknownFrameError(f"Expected a link frame of the Panda model, one of "
                                    f"{self.frame_names}, got {name!r}") from None

    def _q(self, q: ArrayLike, name: str = "q") -> FloatArray:
        return _checked(q, name, (N_JOINTS,))

    def frame_transform(self, q: ArrayLike, frame: str | None = None) -> FloatArray:
        """Pose of link frame ``frame`` in the base frame (``frame2base``).

        Parameters
        ----------
        q : array-like, shape (7,)
            Joint positions, rad.
        frame : str, optional
            Link name; default the tool frame.

        Returns
        -------
        ndarray, shape (4, 4)
        """
        fid = self.frame_id(frame)
        pin.forwardKinematics(self.model, self.data, self._q(q))
        return np.array(pin.updateFramePlacement(self.model, self.data, fid).homogeneous)

    def frame_pose(self, q: ArrayLike, frame: str | None = None) -> FloatArray:
        """:meth:`frame_transform` as ``[x, y, z, qw, qx, qy, qz]`` (m, unit quaternion), (7,)."""
        return pose7_from_transform(self.frame_transform(q, frame))

    def flange_transform(self, q: ArrayLike) -> FloatArray:
        """``flange2base`` (4, 4) of ``panda_link8`` (0.107 m beyond joint 7)."""
        return self.frame_transform(q, self.flange_frame)

    def flange_pose(self, q: ArrayLike) -> FloatArray:
        """Flange pose ``[x, y, z, qw, qx, qy, qz]`` in the base frame, (7,)."""
        return self.frame_pose(q, self.flange_frame)

    def tool_transform(self, q: ArrayLike) -> FloatArray:
        """``tool2base`` (4, 4) of the tool frame (tool changer mating face)."""
        return self.frame_transform(q, self.tool_frame)

    def tool_pose(self, q: ArrayLike) -> FloatArray:
        """Tool-frame pose ``[x, y, z, qw, qx, qy, qz]`` in the base frame, (7,)."""
        return self.frame_pose(q, self.tool_frame)

    def jacobian(self, q: ArrayLike, frame: str | None = None) -> FloatArray:
        """Base-aligned frame Jacobian: ``[v; w] = J qd``.

        Parameters
        ----------
        q : array-like, shape (7,)
            rad.
        frame : str, optional
            Link name; default the tool frame.

        Returns
        -------
        ndarray, shape (6, 7)
            Rows 0-2: linear velocity of the frame origin (m/s per rad/s); rows 3-5: angular
            velocity (rad/s per rad/s); base axes.
        """
        fid = self.frame_id(frame)
        return np.array(pin.computeFrameJacobian(self.model, self.data, self._q(q), fid,
                                                 pin.LOCAL_WORLD_ALIGNED))

    # --------------------------------------------------------------------- IK
    def inverse_kinematics(self, target2base: ArrayLike, q_seed: ArrayLike,
                           frame: str | None = None, *, position_tolerance: float = 1e-5,
                           orientation_tolerance: float = 1e-4, max_iterations: int = 300,
                           restarts: int = 0, rng: np.random.Generator | None = None
                           ) -> FloatArray:
        """Joint positions within the limits that put ``frame`` at ``target2base``.

        Damped least-squares CLIK from ``q_seed`` (see :mod:`sim.robot.ik`); with
        ``restarts > 0`` and an ``rng``, it retries from uniform random configurations.

        Parameters
        ----------
        target2base : array-like, shape (4, 4)
            Target pose of the frame in the base frame.
        q_seed : array-like, shape (7,)
            Start configuration, rad.
        frame : str, optional
            Link name; default the tool frame.
        position_tolerance : float
            m.
        orientation_tolerance : float
            rad (rotation angle of the remaining error).
        max_iterations : int
            Per attempt.
        restarts : int
            Extra attempts from random seeds (needs ``rng``).
        rng : numpy.random.Generator, optional

        Returns
        -------
        ndarray, shape (7,)
            rad, inside ``[limits.lower, limits.upper]``.

        Raises
        ------
        IKError
            When no attempt converged; carries the residuals and the best ``q``.
        """
        T = _checked(target2base, "target2base", (4, 4))
        check_matrix(T[:3, :3], "target2base rotation")
        q0 = self._q(q_seed, "q_seed")
        if restarts and rng is None:
            raise RobotError(f"Expected an rng (numpy.random.Generator) for restarts="
                             f"{restarts}, got None; pass rng=np.random.default_rng(seed)")
        fid = self.frame_id(frame)
        lo, hi = self.limits.lower, self.limits.upper

        def attempt(seed: FloatArray) -> IKResult:
            return solve_ik(self.model, self.data, fid, T, seed, lo, hi,
                            position_tolerance=position_tolerance,
                            orientation_tolerance=orientation_tolerance,
                            max_iterations=max_iterations)

        def score(r: IKResult) -> float:
            return (r.position_residual / position_tolerance
                    + r.orientation_residual / orientation_tolerance)

        best = attempt(q0)
        total = best.iterations
        for _ in range(restarts if rng is not None else 0):
            if best.converged:
                break
            res = attempt(rng.uniform(lo, hi))  # type: ignore[union-attr]
            total += res.iterations
            if res.converged or score(res) < score(best):
                best = res
        if best.converged:
            return best.q
        name = self.frame_names[self.frame_names.index(frame or self.tool_frame)]
        raise IKError(
            f"Expected inverse kinematics of frame {name!r} to reach the target within "
            f"{position_tolerance:g} m and {orientation_tolerance:g} rad, got residuals "
            f"{best.position_residual:.3g} m and {best.orientation_residual:.3g} rad after "
            f"{total} iterations ({restarts + 1} attempt(s)); the target may be out of reach or "
            f"beyond the joint limits: try another q_seed, restarts with an rng, or more "
            f"max_iterations",
            position_residual=best.position_residual,
            orientation_residual=best.orientation_residual, iterations=total, q_best=best.q)

    def inverse_kinematics_pose(self, pose: ArrayLike, q_seed: ArrayLike,
                                frame: str | None = None, *, position_tolerance: float = 1e-5,
                                orientation_tolerance: float = 1e-4, max_iterations: int = 300,
                                restarts: int = 0, rng: np.random.Generator | None = None
                                ) -> FloatArray:
        """:meth:`inverse_kinematics` for a target ``[x, y, z, qw, qx, qy, qz]`` (7,)."""
        return self.inverse_kinematics(transform_from_pose7(pose), q_seed, frame,
                                       position_tolerance=position_tolerance,
                                       orientation_tolerance=orientation_tolerance,
                                       max_iterations=max_iterations, restarts=restarts, rng=rng)

    # --------------------------------------------------------------- dynamics
    def _fext(self, q: FloatArray, wrench: FloatArray, frame: str | None) -> list[pin.Force]:
        """A base-aligned wrench at ``frame``'s origin as Pinocchio joint-local forces."""
        fid = self.frame_id(frame)
        jid = self.model.frames[fid].parentJoint
        pin.forwardKinematics(self.model, self.data, q)
        oMi = self.data.oMi[jid]
        iMf = self.model.frames[fid].placement
        iMa = pin.SE3(oMi.rotation.T, iMf.translation)   # frame origin, base-aligned axes
        fext = [pin.Force.Zero() for _ in range(self.model.njoints)]
        fext[jid] = iMa.act(pin.Force(wrench[:3], wrench[3:]))
        return fext

    def rnea(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, wrench: ArrayLike | None = None,
             frame: str | None = None) -> FloatArray:
        """Inverse dynamics ``tau = M(q) qdd + C(q, qd) qd + g(q) - J(q)^T w`` (RNEA).

        Parameters
        ----------
        q, qd, qdd : array-like, shape (7,)
            rad, rad/s, rad/s^2.
        wrench : array-like, shape (6,), optional
            ``w = [fx, fy, fz, mx, my, mz]`` (N, Nm) exerted BY the environment ON the robot at
            the origin of ``frame``, base axes. (A tool pushing with force F on a part feels
            ``w = [-F, ...]``.)
        frame : str, optional
            Where the wrench acts; default the tool frame.

        Returns
        -------
        ndarray, shape (7,)
            Joint torques, Nm (no friction; add :meth:`friction_torques`).
        """
        qa, qda, qdda = self._q(q), self._q(qd, "qd"), self._q(qdd, "qdd")
        if wrench is None:
            return np.array(pin.rnea(self.model, self.data, qa, qda, qdda))
        w = _checked(wrench, "wrench", (6,))
        fext = self._fext(qa, w, frame)
        return np.array(pin.rnea(self.model, self.data, qa, qda, qdda, fext))

    def gravity_torques(self, q: ArrayLike) -> FloatArray:
        """``g(q)``, the torques holding the arm still against gravity, (7,) Nm."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, self._q(q)))

    def mass_matrix(self, q: ArrayLike) -> FloatArray:
        """Joint-space inertia matrix ``M(q)``, (7, 7) kg m^2 (symmetric)."""
        M = np.array(pin.crba(self.model, self.data, self._q(q)))
        return np.triu(M) + np.triu(M, 1).T

    def friction_torques(self, qd: ArrayLike) -> FloatArray:
        """Identified joint friction of Gaz et al. 2019 at joint velocities ``qd`` (7,) rad/s.

        ``tau_f = phi1 / (1 + exp(-phi2 (qd + phi3))) - phi1 / (1 + exp(-phi2 phi3))`` (Nm), the
        torque the motors spend on friction (it opposes motion; zero at ``qd = 0``).
        """
        v = self._q(qd, "qd")
        phi1, phi2, phi3 = self._phi
        return phi1 / (1.0 + np.exp(-phi2 * (v + phi3))) - phi1 / (1.0 + np.exp(-phi2 * phi3))

    def torques_along(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                      wrenches: ArrayLike | None = None, frame: str | None = None
                      ) -> FloatArray:
        """:meth:`rnea` at every sample of a joint trajectory.

        Parameters
        ----------
        q, qd, qdd : array-like, shape (K, 7)
            rad, rad/s, rad/s^2.
        wrenches : array-like, shape (K, 6), optional
            Base-aligned wrenches on the robot at ``frame`` (see :meth:`rnea`).
        frame : str, optional

        Returns
        -------
        ndarray, shape (K, 7)
            Nm.
        """
        qa = _rows(q, "q")
        k = qa.shape[0]
        qda, qdda = _rows(qd, "qd", k), _rows(qdd, "qdd", k)
        tau = np.empty_like(qa)
        if wrenches is None:
            for i in range(k):
                tau[i] = pin.rnea(self.model, self.data, qa[i], qda[i], qdda[i])
            return tau
        w = check_finite(as_float_array(wrenches, "wrenches"), "wrenches")
        if w.shape != (k, 6):
            raise RobotError(f"Expected wrenches with shape ({k}, 6), got shape {w.shape}")
        for i in range(k):
            tau[i] = pin.rnea(self.model, self.data, qa[i], qda[i], qdda[i],
                              self._fext(qa[i], w[i], frame))
        return tau

    def check_limits(self, q: ArrayLike | None = None, qd: ArrayLike | None = None,
                     tau: ArrayLike | None = None, *, tolerance: float = 0.0
                     ) -> list[LimitViolation]:
        """Named violations of the datasheet limits; see :func:`sim.robot.limits.check_limits`."""
        return check_limits(self.limits, q, qd, tau, tolerance=tolerance)
