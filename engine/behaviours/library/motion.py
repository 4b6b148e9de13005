"""Arm motion states: move to a taught pose, a point-to-point move, play a movement primitive.

Every state here is a :class:`~engine.behaviours.library._base.MotionState`: ``on_enter`` loads
the skill by name (the skill source journals its name and version, so a re-taught skill changes
the next run without touching the behaviour), plans from the arm's *current* state and starts
one :class:`~engine.ports.Motion`; ``update`` polls it and reports ``done``; a device refusal or
failure becomes ``failed`` with the device's reason; ``preempt``/``on_exit`` cancel the motion.

Profiles (thesis A.2): joint moves use the synchronised trapezoidal profile (A.17-A.19) or the
minimum-jerk polynomial (A.21-A.28); Cartesian moves use the minimum-jerk straight line with a
SLERP orientation timed by the same polynomial (A.28-A.33). A minimum-jerk move of length ``d``
in time ``T`` peaks at ``1.875 d / T``, so ``T = 1.875 max(d / v, theta / omega)`` keeps the
peak linear and angular speeds at the given limits.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from skills import ALDMP, DMP, CartesianDMP, SkillFamily
from skills.errors import SkillsError
from skills.ptp import minimum_jerk, minimum_jerk_pose, trapezoidal_trajectory
from skills.quaternions import quaternion_distance

from ...errors import BadInput
from ...ports import Motion
from ..state import ArgSpec, Context
from ._base import MotionState, load_skill

FloatArray = NDArray[np.float64]

#: Peak speed of the minimum-jerk profile per unit of (distance / duration) (A.28).
MIN_JERK_PEAK = 1.875
#: Shortest move [s] (planning a 1 mm move in 2 ms helps nobody).
MIN_DURATION = 0.1
#: Joint distance [rad] and Cartesian distance [m / rad] below which a move is skipped.
AT_GOAL = 1e-6


def sample_times(duration: float, dt: float) -> FloatArray:
    """Times ``0, dt, ..., duration`` (K,) [s], the last step shortened to end at ``duration``."""
    n = max(int(np.ceil(duration / dt - 1e-9)), 1)
    t = np.arange(n + 1, dtype=np.float64) * dt
    t[-1] = duration
    return t


def minimum_jerk_duration(distance: float, speed: float) -> float:
    """Duration [s] of a minimum-jerk move whose peak speed is ``speed`` (A.28)."""
    return max(MIN_JERK_PEAK * distance / speed, MIN_DURATION)


def _joint_move(ctx: Context, goal: FloatArray, *, profile: str, v_max: Any, a_max: Any,
                duration: float | None, dt: float) -> Motion | None:
    """Start a joint move from the current configuration to ``goal`` (n_joints,)."""
    q0 = np.asarray(ctx.cell.arm.state().q, dtype=np.float64)
    if goal.shape != q0.shape:
        raise _ShapeMismatch(f"goal has {goal.size} joint values, the arm has {q0.size}")
    if float(np.max(np.abs(goal - q0))) < AT_GOAL:
        return None
    if profile == "trapezoidal":
        traj = trapezoidal_trajectory(q0, goal, v_max, a_max, dt)
    else:
        span = float(np.max(np.abs(goal - q0)))
        T = duration if duration is not None else minimum_jerk_duration(
            span, float(np.min(np.atleast_1d(v_max))))
        traj = minimum_jerk(q0, goal, T, sample_times(T, dt))
    return ctx.cell.arm.follow_joint_trajectory(traj.t, traj.y)


def _cartesian_move(ctx: Context, goal: FloatArray, *, speed: float, angular_speed: float,
                    duration: float | None, dt: float) -> Motion | None:
    """Start a minimum-jerk line + SLERP from the current flange pose to ``goal`` (7,)."""
    p0 = np.asarray(ctx.cell.arm.state().tool_pose, dtype=np.float64)
    d = float(np.linalg.norm(goal[:3] - p0[:3]))
    theta = float(quaternion_distance(p0[3:], goal[3:]))
    if d < AT_GOAL and theta < AT_GOAL:
        return None
    T = duration if duration is not None else max(minimum_jerk_duration(d, speed),
                                                  minimum_jerk_duration(theta, angular_speed))
    traj = minimum_jerk_pose(p0, goal, T, sample_times(T, dt))
    return ctx.cell.arm.follow_cartesian_trajectory(traj.t, traj.pose)


class _ShapeMismatch(Exception):
    """A skill does not fit the arm (caught in on_enter; the state reports failed)."""


_DT_ARG: dict[str, ArgSpec] = {
    "dt": ArgSpec("number", required=False, default=0.01, doc="sample period of the "
                  "commanded trajectory [s]"),
}


class MoveJointPose(MotionState):
    """Move to a taught joint configuration (skill kind ``joint_pose``).

    Args: ``skill`` (joint_pose), ``profile`` (``trapezoidal`` (A.17-A.19) or
    ``minimum_jerk``), ``v_max`` [rad/s] and ``a_max`` [rad/s^2] (same for every joint),
    ``duration`` [s] (minimum-jerk only; default from ``v_max``), ``dt``.
    Outcomes: ``done``, ``failed``.
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "skill": ArgSpec("skill", kinds=("joint_pose",), doc="taught joint configuration"),
        "profile": ArgSpec("enum", required=False, default="trapezoidal",
                           choices=("trapezoidal", "minimum_jerk"), doc="velocity profile"),
        "v_max": ArgSpec("number", required=False, default=1.0, doc="joint speed limit [rad/s]"),
        "a_max": ArgSpec("number", required=False, default=2.0,
                         doc="joint acceleration limit [rad/s^2]"),
        "duration": ArgSpec("number", required=False, doc="minimum-jerk duration [s]"),
        **_DT_ARG,
    }

    def start_motion(self, ctx: Context) -> Motion | None:
        _, _, goal = load_skill(ctx, str(self.args["skill"]))
        a = self.arg
        try:
            return _joint_move(ctx, np.asarray(goal, dtype=np.float64), profile=a("profile"),
                               v_max=float(a("v_max")), a_max=float(a("a_max")),
                               duration=_opt_float(a("duration")), dt=float(a("dt")))
        except _ShapeMismatch as exc:
            self._fail_later(f"skill {self.args['skill']!r}: {exc}")
            return None


class MoveCartesianPose(MotionState):
    """Move the flange to a taught Cartesian pose (skill kind ``cartesian_pose``) on a
    minimum-jerk straight line with SLERP orientation (A.28-A.33).

    Args: ``skill`` (cartesian_pose), ``offset`` ``[dx, dy, dz]`` [m] added to the taught
    position in the world frame (approach and retreat poses above a taught one), ``speed``
    [m/s] and ``angular_speed`` [rad/s] (peak), or a fixed ``duration`` [s]; ``dt``.
    Outcomes: ``done``, ``failed``.
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "skill": ArgSpec("skill", kinds=("cartesian_pose",), doc="taught flange pose"),
        "offset": ArgSpec("vector", required=False, doc="[dx, dy, dz] world offset [m]"),
        "speed": ArgSpec("number", required=False, default=0.25, doc="peak speed [m/s]"),
        "angular_speed": ArgSpec("number", required=False, default=1.0,
                                 doc="peak angular speed [rad/s]"),
        "duration": ArgSpec("number", required=False, doc="fixed duration [s]"),
        **_DT_ARG,
    }

    def start_motion(self, ctx: Context) -> Motion | None:
        _, _, pose = load_skill(ctx, str(self.args["skill"]))
        goal = np.array(pose, dtype=np.float64)
        offset = self.args.get("offset")
        if offset is not None:
            off = np.asarray(offset, dtype=np.float64).reshape(-1)
            if off.size != 3:
                self._fail_later(f"offset must be [dx, dy, dz] in metres, got {list(off)}")
                return None
            goal[:3] += off
        return _cartesian_move(ctx, goal, speed=float(self.arg("speed")),
                               angular_speed=float(self.arg("angular_speed")),
                               duration=_opt_float(self.args.get("duration")),
                               dt=float(self.arg("dt")))


class PtpMove(MotionState):
    """Play a taught point-to-point move (skill kind ``ptp``) from the current state.

    The payload says the space (joint or Cartesian), the goal and the profile: trapezoidal with
    ``v_max``/``a_max`` (A.17-A.19) or minimum-jerk with a ``duration`` (A.21-A.33). The move
    always starts where the arm is (the payload's ``start`` is only where it was taught).
    Args: ``skill`` (ptp), ``dt``. Outcomes: ``done``, ``failed``.
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "skill": ArgSpec("skill", kinds=("ptp",), doc="taught point-to-point move"),
        **_DT_ARG,
    }

    def start_motion(self, ctx: Context) -> Motion | None:
        _, _, payload = load_skill(ctx, str(self.args["skill"]))
        p: dict[str, Any] = dict(payload)
        dt = float(self.arg("dt"))
        goal = np.asarray(p["goal"], dtype=np.float64)
        profile = p.get("profile", "trapezoidal" if "v_max" in p else "minimum_jerk")
        duration = _opt_float(p.get("duration"))
        if p["space"] == "cartesian":
            if duration is None:
                self._fail_later(f"skill {self.args['skill']!r}: a Cartesian move needs a "
                                 "duration (re-teach it with one)")
                return None
            return _cartesian_move(ctx, goal, speed=1.0, angular_speed=1.0,
                                   duration=duration, dt=dt)
        try:
            return _joint_move(ctx, goal, profile=profile, v_max=p.get("v_max", 1.0),
                               a_max=p.get("a_max", 2.0), duration=duration, dt=dt)
        except _ShapeMismatch as exc:
            self._fail_later(f"skill {self.args['skill']!r}: {exc}")
            return None


class PlaySkill(MotionState):
    """Play a movement primitive in closed loop (``arm.play``): a joint DMP, an AL-DMP
    (converted to a DMP for control, 3.3.4), a Cartesian DMP, or a skill family generalised at
    ``query`` by LWR (3.63-3.69).

    Args: ``skill`` (dmp | aldmp | cartesian_dmp | family), ``query`` (vector; required for a
    family — refer to a parameter or userdata key in the behaviour file), ``from_current``
    (bool, default true: the primitive starts where the arm is, (3.33) with a new ``y0``),
    ``speed`` (> 0: duration divided by it), ``dt`` [s] control period.
    Outcomes: ``done``, ``failed`` (device failure, a query outside the taught region, or a
    primitive with the wrong number of joints).
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "skill": ArgSpec("skill", kinds=("dmp", "aldmp", "cartesian_dmp", "family"),
                         doc="movement primitive or skill family"),
        "query": ArgSpec("vector", required=False, doc="query point of a skill family"),
        "from_current": ArgSpec("bool", required=False, default=True,
                                doc="start the primitive at the current state"),
        "speed": ArgSpec("number", required=False, default=1.0, doc="speed factor (> 0)"),
        "dt": ArgSpec("number", required=False, default=0.001, doc="control period [s]"),
    }

    def setup(self, ctx: Context) -> None:
        super().setup(ctx)
        name = str(self.args["skill"])
        if ctx.skills.kind_of(name) == "family" and self.args.get("query") is None:
            raise BadInput(f"state {self.name!r}: skill {name!r} is a family; give a query "
                           "(query: [..] or a reference to a parameter or userdata key)")

    def start_motion(self, ctx: Context) -> Motion | None:
        name = str(self.args["skill"])
        _, _, obj = load_skill(ctx, name)
        dt = float(self.arg("dt"))
        speed = float(self.arg("speed"))
        from_current = self.arg("from_current")
        try:
            prim = self._primitive(obj, dt)
            prim = self._retarget(ctx, prim, from_current is not False, speed)
        except (SkillsError, _ShapeMismatch) as exc:
            self._fail_later(f"skill {name!r}: {exc}")
            return None
        return ctx.cell.arm.play(prim, dt)

    def _primitive(self, obj: Any, dt: float) -> DMP | CartesianDMP:
        if isinstance(obj, SkillFamily):
            query = self.args.get("query")
            if query is None:
                raise _ShapeMismatch("a skill family needs a query")
            obj = obj.generalize(np.asarray(query, dtype=np.float64).reshape(-1))
        if isinstance(obj, ALDMP):
            return obj.to_dmp(dt=max(dt, 0.002))
        if isinstance(obj, DMP | CartesianDMP):
            return obj
        raise _ShapeMismatch(f"cannot play a {type(obj).__name__}")

    @staticmethod
    def _retarget(ctx: Context, prim: DMP | CartesianDMP, from_current: bool, speed: float
                  ) -> DMP | CartesianDMP:
        if speed <= 0.0:
            raise _ShapeMismatch(f"speed must be > 0, got {speed}")
        state = ctx.cell.arm.state()
        if isinstance(prim, CartesianDMP):
            start = np.asarray(state.tool_pose, dtype=np.float64) if from_current else None
            return prim.retarget(start=start, duration=prim.duration_ / speed)
        q = np.asarray(state.q, dtype=np.float64)
        if prim.n_dims != q.size:
            raise _ShapeMismatch(f"the primitive has {prim.n_dims} joints, the arm {q.size}")
        return prim.retarget(start=q if from_current else None, duration=prim.duration_ / speed)


def _opt_float(value: Any) -> float | None:
    return None if value is None else float(value)
