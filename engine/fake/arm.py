"""The fake arm (implements :class:`engine.ports.Arm`) on the kinematic stand-in of
:mod:`engine.fake.kinematics`.

Trajectories are checked before anything moves (shape, start, joint position and velocity
limits) and then tracked exactly by linear interpolation between samples as the clock advances.
Cartesian trajectories are world poses computed with the base where it is when the motion
starts; they are turned into joint samples once, relative to that base (like a controller that
knows only its own base frame). Latched to the rail anchor with the brakes released, this makes
the base slide instead of the flange (thesis 3.2, step 4).

Hand guiding latched onto a passive part with its brakes released guides the part with
Cartesian nudges (:mod:`engine.fake.guiding`, rule 10); joint nudges are refused there
(:func:`engine.interlocks.check_joint_guide`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import DeviceError, ProtectiveStop
from ..interlocks import (
    ARM,
    check_gravity_compensation_switch,
    check_guide,
    check_joint_guide,
    check_motion,
)
from ..ports import ArmState, Motion, MotionStatus
from ..trajectories import (
    JointLimits,
    check_cartesian_trajectory,
    check_joint_path,
    check_joint_trajectory,
)
from .guiding import guided_event, guided_q
from .kinematics import (
    JOINT_NAMES,
    Q_MAX,
    Q_MIN,
    QD_MAX,
    limit_violation,
    null_space_offset,
    q_from_flange_in_base,
)
from .motion import FakeMotion
from .poses import pose_error, qmul, quaternion_from_rotvec
from .world import ArmJob, FakeWorld

if TYPE_CHECKING:      # the skill maths (scipy) is loaded by whoever built the primitive
    from skills import DMP, CartesianDMP

FloatArray = NDArray[np.float64]
#: The stand-in's joint limits (those of the Panda, :mod:`engine.fake.kinematics`).
LIMITS = JointLimits(Q_MIN, Q_MAX, QD_MAX)
GUIDE_LIMITS = (0.05, 0.2)     # largest nudge [m], [rad] (joint nudges: rad per joint)


def _float_array(a: ArrayLike, name: str) -> FloatArray:
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise DeviceError(f"Expected {name} as an array of numbers, got {type(a).__name__}",
                          device=ARM) from err
    if not np.all(np.isfinite(arr)):
        raise DeviceError(f"Expected finite {name}, got NaN or inf; nothing moved", device=ARM)
    return arr


class FakeArm:
    """Arm of the fake cell; see the module docstring."""

    joint_names: tuple[str, ...] = JOINT_NAMES

    def __init__(self, world: FakeWorld) -> None:
        self._w = world

    def state(self) -> ArmState:
        """Current joint state and flange pose (torques are not modelled: zeros)."""
        self._w.sync()
        return self._w.arm_state()

    # --- motion ------------------------------------------------------------------------------

    def _check_can_move(self, what: str) -> None:
        w = self._w
        w.sync()
        with w.refusals():
            check_motion(what, w.arm_state(), w.attachment())

    def _start(self, times: FloatArray, qs: FloatArray, what: str) -> FakeMotion:
        w = self._w
        now = w.clock.now()
        motion = FakeMotion(w.sync, w.clock.now, now, float(times[-1]), self._cancel)
        job = ArmJob(motion, times + now, qs)
        if w.take_fault("collision", ARM):
            job.collision_at = now + 0.5 * float(times[-1])
        w.arm_job = job
        w.emit(ARM, "motion_started", f"{what} started ({times[-1]:.2f} s)")
        return motion

    def _cancel(self, motion: FakeMotion) -> None:
        job = self._w.arm_job
        if job is not None and job.motion is motion:
            self._w.stop_arm(job, MotionStatus.STOPPED)

    def follow_joint_trajectory(self, t: ArrayLike, q: ArrayLike) -> Motion:
        """Track joint samples ``q`` (K, 7) at times ``t`` (K,) [s] from now."""
        self._check_can_move("follow a joint trajectory")
        times, qs = check_joint_trajectory(t, q, self._w.q, LIMITS, ARM)
        return self._start(times, qs, "Joint trajectory")

    def follow_cartesian_trajectory(self, t: ArrayLike, poses: ArrayLike) -> Motion:
        """Track flange poses (K, 7) at times ``t`` (K,); see the module docstring."""
        self._check_can_move("follow a Cartesian trajectory")
        flange = self._w.flange()
        times, p = check_cartesian_trajectory(t, poses, lambda pose: pose_error(pose, flange),
                                              ARM)
        base = self._w.base_position()
        fib = p.copy()
        fib[:, :3] -= base
        null = null_space_offset(self._w.q)
        qs = np.array([q_from_flange_in_base(x) for x in fib]) + null
        qs[0] = self._w.q
        check_joint_path(times, qs, LIMITS, ARM)
        return self._start(times, qs, "Cartesian trajectory")

    def play(self, primitive: DMP | CartesianDMP, dt: float = 0.001) -> Motion:
        """Roll the primitive out from the current state (open loop in the fake) and track it."""
        from skills import DMP, CartesianDMP

        if isinstance(primitive, CartesianDMP):
            t, poses = primitive.retarget(start=self.state().tool_pose).rollout(dt)
            return self.follow_cartesian_trajectory(t, poses)
        if isinstance(primitive, DMP):
            if primitive.n_dims != 7:
                raise DeviceError(f"Expected a joint-space DMP with 7 dimensions, got "
                                  f"{primitive.n_dims}", device=ARM)
            t, q = primitive.retarget(start=self.state().q).rollout(dt)
            return self.follow_joint_trajectory(t, q)
        raise DeviceError(f"Expected a DMP or CartesianDMP, got {type(primitive).__name__}",
                          device=ARM)

    # --- guidance ----------------------------------------------------------------------------

    def set_gravity_compensation(self, on: bool) -> None:
        """Enter or leave hand-guiding mode; refused while a motion runs."""
        w = self._w
        w.sync()
        with w.refusals():
            check_gravity_compensation_switch(w.arm_state())
        if w.gravity_compensation != bool(on):
            w.gravity_compensation = bool(on)
            w.emit(ARM, "gravity_compensation", f"Gravity compensation {'on' if on else 'off'}")

    def _check_can_guide(self) -> None:
        w = self._w
        w.sync()
        with w.refusals():
            check_guide(w.arm_state(), w.attachment())

    def _guide_to(self, q_new: FloatArray) -> None:
        w = self._w
        bad = limit_violation(q_new)
        if bad:
            raise DeviceError(f"arm: the nudge would pass the joint limits: {bad}; nothing "
                              f"moved", device=ARM)
        reason = w.apply_q(q_new)
        if reason:
            w.protective_stop = reason
            w.emit(ARM, "protective_stop", f"Protective stop: {reason}", "error")
            w.make_safe()
            raise ProtectiveStop(f"Protective stop while guiding: {reason}", device=ARM)

    def guide_joint(self, dq: ArrayLike) -> None:
        """Nudge the joints by ``dq`` (7,) [rad], at most 0.2 rad per joint."""
        self._check_can_guide()
        with self._w.refusals():
            check_joint_guide(self._w.attachment())
        d = _float_array(dq, "dq")
        if d.shape != (7,):
            raise DeviceError(f"Expected dq with shape (7,), got {d.shape}", device=ARM)
        if np.abs(d).max() > GUIDE_LIMITS[1]:
            raise DeviceError(f"A guiding nudge is at most {GUIDE_LIMITS[1]} rad per joint, got "
                              f"{np.abs(d).max():.3f} rad; nudge in smaller steps", device=ARM)
        self._guide_to(self._w.q + d)

    def guide_cartesian(self, twist: ArrayLike) -> None:
        """Nudge the flange by ``[dx, dy, dz, rx, ry, rz]`` (world; <= 0.05 m, <= 0.2 rad);
        latched onto a released part, guide the part (module docstring)."""
        self._check_can_guide()
        v = _float_array(twist, "twist")
        if v.shape != (6,):
            raise DeviceError(f"Expected twist with shape (6,), got {v.shape}", device=ARM)
        if np.linalg.norm(v[:3]) > GUIDE_LIMITS[0] or np.linalg.norm(v[3:]) > GUIDE_LIMITS[1]:
            raise DeviceError(f"A guiding nudge is at most {GUIDE_LIMITS[0]} m and "
                              f"{GUIDE_LIMITS[1]} rad; nudge in smaller steps", device=ARM)
        w = self._w
        held = w.attachment()
        if held.free_passive:
            kind = w.kind_of(held.name)
            self._guide_to(guided_q(w, kind, v))
            event = guided_event(w, kind)
            if event is not None:
                w.emit(event[0], "guided", event[1])
            return
        pose = w.flange()
        target = np.concatenate([pose[:3] + v[:3] - w.base_position(),
                                 qmul(quaternion_from_rotvec(v[3:]), pose[3:])])
        self._guide_to(q_from_flange_in_base(target) + null_space_offset(w.q))

    def stop(self) -> None:
        """Stop any motion now and hold position."""
        w = self._w
        w.sync()
        if w.arm_job is not None:
            w.stop_arm(w.arm_job, MotionStatus.STOPPED)
            w.emit(ARM, "stopped", "Arm stopped")

    def reset_protective_stop(self) -> None:
        """Clear the protective stop."""
        w = self._w
        w.sync()
        if w.protective_stop:
            w.emit(ARM, "protective_stop_reset", f"Protective stop reset ({w.protective_stop})")
            w.protective_stop = ""
