"""The simulated Panda (:class:`engine.ports.Arm`).

Cartesian targets are world poses computed with the robot base where it stands when the motion
starts (a robot controller knows only its own base frame); they are turned into joint samples
once, by IK at knots every 20 ms. Latched to the rail anchor with the brakes released, a
Cartesian motion that moves the flange by -d along the rail therefore pushes the base by +d
(thesis 3.2, step 4): the flange cannot move, the carriage can. ``tool_pose`` is always the
true world pose (forward kinematics of the measured joints and carriage).

Hand guiding (gravity compensation) is kinematic: a nudge teleports the joints. Latched onto
a passive part with its brakes released, a Cartesian nudge guides the part instead (the rail
carriage slides, the table turns, a hexapod's top plate follows the flange) and the arm
follows its coupling, :mod:`sim.cell.devices.guiding` (thesis 3.2, rule 10); a joint nudge is
refused there (:func:`engine.interlocks.check_joint_guide`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from engine.errors import DeviceError
from engine.interlocks import (
    ARM,
    check_gravity_compensation_switch,
    check_guide,
    check_joint_guide,
    check_motion,
)
from engine.ports import ArmState, Motion
from engine.trajectories import (
    JointLimits,
    check_cartesian_trajectory,
    check_joint_path,
    check_joint_trajectory,
)
from sim.conventions import pose7_from_transform, transform_from_pose7
from sim.robot.errors import IKError
from skills import DMP, CartesianDMP
from skills.rotations import matrix_from_compact_axis_angle, matrix_from_quaternion

from ..core import IK_KNOT_SPACING, CellCore
from ..motion import ArmMotion, JointTrajectory
from ..parts import BrakedPart
from ..poses import alignment_error
from .guiding import guide_part

FloatArray = NDArray[np.float64]


class SimArm:
    """The arm of a :class:`~sim.cell.core.CellCore`; see :class:`engine.ports.Arm`."""

    def __init__(self, core: CellCore) -> None:
        self._c = core
        self.joint_names: tuple[str, ...] = tuple(core.robot.joint_names)
        self._limits = JointLimits(core.lower, core.upper, core.vmax)

    # ----------------------------------------------------------------- state
    def state(self) -> ArmState:
        """Joint state, flange pose, modes."""
        return self._c.arm_state()

    # ---------------------------------------------------------------- checks
    def _may_move(self, action: str) -> None:
        c = self._c
        with c.refusals():
            check_motion(action, c.arm_state(), c.attachment())

    def _may_guide(self) -> BrakedPart | None:
        """Rules 5 and 6; the released part latched onto (guided with the flange), if any."""
        c = self._c
        held = c.attachment()
        with c.refusals():
            check_guide(c.arm_state(), held)
        part = c.latch.part
        if held.free_passive and isinstance(part, BrakedPart):
            return part
        return None

    def _start(self, t: FloatArray, q: FloatArray, kind: str) -> Motion:
        c = self._c
        c.emit(ARM, "motion_started", f"arm: {kind} motion of {t[-1]:.2f} s", motion=kind,
               duration=float(t[-1]))
        collide = 0.5 if c.faults.take("collision", ARM) else None
        traj = JointTrajectory(t, q)
        m = ArmMotion(traj, c.time, kind, on_cancel=self._on_cancel, collide_at=collide)
        c.motion = m
        return m

    def _on_cancel(self) -> None:
        c = self._c
        c.hold()
        c.emit(ARM, "motion_stopped", "arm: motion cancelled; holding")

    # ---------------------------------------------------------------- motion
    def follow_joint_trajectory(self, t: ArrayLike, q: ArrayLike) -> Motion:
        """Track joint positions ``q`` (K, 7) at times ``t`` (K,) [s] from now."""
        self._may_move("follow a joint trajectory")
        q_now, _ = self._c.robot.joint_states()
        ta, qa = check_joint_trajectory(t, q, q_now, self._limits, ARM)
        return self._start(ta, qa, "joint")

    def follow_cartesian_trajectory(self, t: ArrayLike, poses: ArrayLike) -> Motion:
        """Track tool-frame poses (K, 7) at times ``t`` (K,); see the module docstring."""
        c = self._c
        self._may_move("follow a Cartesian trajectory")
        flange = c.tool2world()
        ta, pa = check_cartesian_trajectory(
            t, poses, lambda pose: alignment_error(transform_from_pose7(pose), flange), ARM)
        knots = self._knots(ta)
        P = np.array([self._interp_pose(ta, pa, tk) for tk in knots])
        T = np.zeros((len(P), 4, 4))
        T[:, :3, :3] = matrix_from_quaternion(P[:, 3:])
        T[:, :3, 3] = P[:, :3]
        T[:, 3, 3] = 1.0
        q_now, _ = c.robot.joint_states()
        qk = c.ik_path(T, q_now, c.base2world())
        qk[0] = q_now
        check_joint_path(knots, qk, self._limits, ARM)
        return self._start(knots, qk, "cartesian")

    @staticmethod
    def _knots(t: FloatArray) -> FloatArray:
        n = max(int(np.ceil((t[-1] - t[0]) / IK_KNOT_SPACING)), 1)
        return np.union1d(np.linspace(t[0], t[-1], n + 1), t[[0, -1]])

    @staticmethod
    def _interp_pose(t: FloatArray, poses: FloatArray, tk: float) -> FloatArray:
        if tk <= t[0]:
            return poses[0]
        if tk >= t[-1]:
            return poses[-1]
        k = int(np.searchsorted(t, tk, side="right")) - 1
        u = (tk - t[k]) / (t[k + 1] - t[k])
        q0, q1 = poses[k, 3:], poses[k + 1, 3:]
        if float(np.dot(q0, q1)) < 0.0:
            q1 = -q1
        q = (1 - u) * q0 + u * q1
        return np.concatenate([(1 - u) * poses[k, :3] + u * poses[k + 1, :3],
                               q / np.linalg.norm(q)])

    def play(self, primitive: DMP | CartesianDMP, dt: float = 0.001) -> Motion:
        """Roll a joint DMP (7 dims) or a Cartesian DMP out from the current state and track it."""
        c = self._c
        if isinstance(primitive, CartesianDMP):
            start = c.robot.tool_pose()
            t, y = primitive.retarget(start=start).rollout(dt)
            return self.follow_cartesian_trajectory(t, y)
        if isinstance(primitive, DMP):
            if primitive.n_dims != 7:
                raise DeviceError(f"arm: expected a joint-space DMP with 7 dims, got "
                                  f"{primitive.n_dims}", device=ARM)
            q_now, _ = c.robot.joint_states()
            t, y = primitive.retarget(start=q_now).rollout(dt)
            return self.follow_joint_trajectory(t, y)
        raise DeviceError(f"arm: expected a DMP or CartesianDMP, got {type(primitive).__name__}",
                          device=ARM)

    # --------------------------------------------------------------- guiding
    def set_gravity_compensation(self, on: bool) -> None:
        """Enter or leave hand guiding; refused while moving."""
        c = self._c
        with c.refusals():
            check_gravity_compensation_switch(c.arm_state())
        if bool(on) != c.gravity_comp:
            c.gravity_comp = bool(on)
            word = "on" if on else "off"
            c.emit(ARM, "gravity_compensation", f"arm: gravity compensation {word}", on=bool(on))

    def guide_joint(self, dq: ArrayLike) -> None:
        """Nudge the joints by ``dq`` (7,) rad; only in gravity compensation, and not while
        latched onto a released part (rule 10: Cartesian nudges guide it)."""
        c = self._c
        if self._may_guide() is not None:
            with c.refusals():
                check_joint_guide(c.attachment())
        d = np.asarray(dq, dtype=np.float64)
        if d.shape != (7,) or not np.all(np.isfinite(d)):
            raise DeviceError(f"arm: expected dq of shape (7,), got {d.shape}", device=ARM)
        q, _ = c.robot.joint_states()
        self._guide_to(q + d)

    def _guide_to(self, q_new: FloatArray) -> None:
        c = self._c
        if np.any(q_new < c.lower) or np.any(q_new > c.upper):
            j = int(np.argmax(np.maximum(c.lower - q_new, q_new - c.upper)))
            raise DeviceError(f"arm: the nudge would put joint {j + 1} at {q_new[j]:.3f} rad, "
                              f"outside [{c.lower[j]:.3f}, {c.upper[j]:.3f}] rad", device=ARM)
        c.robot.reset_joints(q_new)
        c.follow_attachments()

    def guide_cartesian(self, twist: ArrayLike) -> None:
        """Nudge the tool frame by ``[dx, dy, dz, rx, ry, rz]`` (world, m and rad); latched
        onto a released part, guide the part (module docstring)."""
        c = self._c
        part = self._may_guide()
        w = np.asarray(twist, dtype=np.float64)
        if w.shape != (6,) or not np.all(np.isfinite(w)):
            raise DeviceError(f"arm: expected a twist of shape (6,), got {w.shape}", device=ARM)
        if part is not None:
            guide_part(c, part, w)
            return
        T = c.tool2world()
        target = T.copy()
        target[:3, 3] += w[:3]
        target[:3, :3] = matrix_from_compact_axis_angle(w[3:]) @ T[:3, :3]
        q, _ = c.robot.joint_states()
        try:
            q_new = c.model.inverse_kinematics(np.linalg.inv(c.base2world()) @ target, q)
        except IKError as exc:
            raise DeviceError(f"arm: cannot guide the tool to "
                              f"{pose7_from_transform(target)[:3].round(3).tolist()} ({exc})",
                              device=ARM) from None
        self._guide_to(q_new)

    # ------------------------------------------------------------------ stop
    def stop(self) -> None:
        """Stop any motion now and hold."""
        c = self._c
        if c.moving and c.motion is not None:
            c.motion.cancel()
        c.hold()

    def reset_protective_stop(self) -> None:
        """Clear a protective stop."""
        c = self._c
        if c.pstop:
            c.emit(ARM, "protective_stop_reset", f"arm: protective stop cleared ({c.pstop})")
            c.pstop = ""
