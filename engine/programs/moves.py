"""Motion building blocks of the reconfiguration programs, written only against the ports.

Cartesian paths are minimum-jerk straight lines with SLERP orientation
(:func:`skills.ptp.minimum_jerk_pose`, A.20-A.37) sampled every ``dt`` seconds; every wait goes
through the cell's clock (:func:`engine.ports.wait`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skills.ptp import minimum_jerk, minimum_jerk_pose
from skills.rotations import (
    matrix_from_quaternion,
    quaternion_conjugate,
    quaternion_distance,
    quaternion_multiply,
)

from ..errors import DeviceError, DeviceFault, InterlockError, NotFound
from ..ports import Cell, Component, ComponentKind, Motion, MotionStatus, wait

FloatArray = NDArray[np.float64]
SAMPLE_DT = 0.02            # s between trajectory samples
TICK = 0.01                 # s between status polls while waiting


def compose_poses(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Poses ``a * b``: ``a`` (..., 7), ``b`` (7,) expressed in ``a``'s frame."""
    a_arr = np.asarray(a, dtype=np.float64)
    b_arr = np.asarray(b, dtype=np.float64)
    R = matrix_from_quaternion(a_arr[..., 3:])
    pos = a_arr[..., :3] + R @ b_arr[:3]
    quat = quaternion_multiply(a_arr[..., 3:], np.broadcast_to(b_arr[3:], a_arr[..., 3:].shape))
    return np.concatenate([pos, quat], axis=-1)


def invert_pose(a: ArrayLike) -> FloatArray:
    """Inverse of one pose (7,)."""
    a_arr = np.asarray(a, dtype=np.float64)
    qc = quaternion_conjugate(a_arr[3:])
    return np.concatenate([-(matrix_from_quaternion(qc) @ a_arr[:3]), qc])


def pose_distance(a: ArrayLike, b: ArrayLike) -> tuple[float, float]:
    """Position distance [m] and rotation angle [rad] between two poses (7,)."""
    a_arr = np.asarray(a, dtype=np.float64)
    b_arr = np.asarray(b, dtype=np.float64)
    return (float(np.linalg.norm(a_arr[:3] - b_arr[:3])),
            float(quaternion_distance(a_arr[3:], b_arr[3:])))


def backed_off(pose: ArrayLike, distance: float) -> FloatArray:
    """``pose`` moved ``distance`` [m] back along its own z axis (the approach direction)."""
    p = np.asarray(pose, dtype=np.float64).copy()
    p[:3] -= distance * matrix_from_quaternion(p[3:])[:, 2]
    return p


def find_component(cell: Cell, *, kind: ComponentKind, name: str = "") -> Component:
    """The one component of ``kind`` (named ``name`` when given); NotFound otherwise."""
    found = [c for c in cell.components() if c.kind == kind and (not name or c.name == name)]
    if len(found) != 1:
        have = sorted(c.name for c in cell.components() if c.kind == kind)
        want = f"{kind} {name!r}" if name else f"exactly one {kind}"
        raise NotFound(f"Expected {want} in cell.components(), found {have}")
    return found[0]


def run_motion(cell: Cell, motion: Motion, duration: float, what: str,
               monitor: Callable[[], None] | None = None) -> None:
    """Wait for ``motion`` (timeout ``2 duration + 2`` s); raise its error if it FAILED and a
    DeviceError if it was stopped. ``monitor`` is called at every tick (checks during a carry)."""
    timeout = 2.0 * duration + 2.0
    if monitor is None:
        status = wait(motion, cell.clock, timeout, TICK)
    else:
        end = cell.clock.now() + timeout
        while motion.status is MotionStatus.RUNNING:
            monitor()
            if cell.clock.now() >= end:
                motion.cancel()
                break
            cell.clock.sleep(TICK)
        monitor()
        status = motion.status
    if status is MotionStatus.FAILED:
        err = motion.error
        raise err if err is not None else DeviceFault(f"{what} failed", device="arm")
    if status is not MotionStatus.SUCCEEDED:
        raise DeviceError(f"{what} did not finish within {timeout:.1f} s of cell time (status "
                          f"{status.value}); the arm was stopped", device="arm")


def follow_poses(cell: Cell, t: FloatArray, poses: FloatArray, what: str,
                 monitor: Callable[[], None] | None = None) -> None:
    """Track flange poses (K, 7) at times ``t`` (K,) and wait for the end."""
    motion = cell.arm.follow_cartesian_trajectory(t, poses)
    run_motion(cell, motion, float(t[-1]), what, monitor)


def sample_times(duration: float, dt: float = SAMPLE_DT) -> FloatArray:
    """``0, dt, ..., duration`` (the last step shorter so it ends exactly at ``duration``)."""
    n = max(2, int(np.ceil(duration / dt - 1e-9)) + 1)
    return np.linspace(0.0, duration, n)


def move_linear(cell: Cell, goal: ArrayLike, what: str, *, speed: float = 0.2,
                angular_speed: float = 0.8, min_duration: float = 0.5) -> float:
    """Minimum-jerk straight line from the current flange pose to ``goal`` (7,); the peak
    speed ``1.875 d / T`` stays below ``speed`` [m/s] and ``angular_speed`` [rad/s].

    Returns the duration [s] (0 when already there).
    """
    start = cell.arm.state().tool_pose
    d, a = pose_distance(start, goal)
    if d < 1e-6 and a < 1e-5:
        return 0.0
    duration = max(min_duration, 1.875 * d / speed, 1.875 * a / angular_speed)
    t = sample_times(duration)
    path = minimum_jerk_pose(start, goal, duration, t)
    follow_poses(cell, t, path.pose, what)
    return duration


def approach(cell: Cell, coupling: ArrayLike, distance: float, what: str) -> None:
    """Thesis 3.2 step 1: point-to-point to ``distance`` in front of the coupling, then a
    straight approach with fixed orientation onto it."""
    move_linear(cell, backed_off(coupling, distance), f"{what} (transfer)")
    move_linear(cell, coupling, f"{what} (linear approach)", speed=0.05)


def withdraw(cell: Cell, distance: float, what: str = "withdraw") -> None:
    """Back the flange off ``distance`` [m] along its own z axis (thesis 3.2 step 7)."""
    move_linear(cell, backed_off(cell.arm.state().tool_pose, distance), what, speed=0.05)


def check_arm_ready(cell: Cell, program: str) -> None:
    """Refuse to start with a protective stop active or in gravity compensation."""
    s = cell.arm.state()
    if s.protective_stop:
        raise InterlockError(f"{program}: cannot start: protective stop active "
                             f"({s.protective_stop}); reset it first (`cell recover` does)",
                             device="arm")
    if s.gravity_compensation:
        raise InterlockError(f"{program}: cannot start in gravity compensation; switch hand "
                             f"guiding off first", device="arm")
    if s.moving:
        raise InterlockError(f"{program}: cannot start while the arm moves", device="arm")


def free_tool_changer(cell: Cell, program: str) -> None:
    """Air on and an open, empty latch, or refuse if a tool or part is attached."""
    tc = cell.tool_changer
    s = tc.state()
    if s.attached:
        raise InterlockError(f"{program}: the tool changer holds {s.attached!r}; place or "
                             f"unlatch it before latching onto another part (`cell recover` puts "
                             f"the cell in a safe state)",
                             device="tool_changer")
    if not s.air:
        tc.set_air(True)
    if s.locked:
        tc.unlock()


def latch(cell: Cell, name: str) -> None:
    """Lock the tool changer and verify it coupled ``name`` (thesis 3.2 step 2)."""
    cell.tool_changer.lock()
    attached = cell.tool_changer.state().attached
    if attached != name:
        raise DeviceFault(f"The latch closed but coupled {attached or 'nothing'} instead of "
                          f"{name}: the flange is not aligned with {name}'s coupling; "
                          f"recalibrate {name}'s frame", device="tool_changer")


#: Peak joint speed [rad/s] of a move to the ready (or a rest) configuration.
READY_SPEED = 0.6


def joint_move(cell: Cell, q1: ArrayLike) -> None:
    """Minimum-jerk joint motion to ``q1`` (peak speed :data:`READY_SPEED`), blocking through
    the cell's clock; DeviceError when it does not succeed."""
    goal = np.asarray(q1, dtype=np.float64)
    q0 = cell.arm.state().q
    span = float(np.max(np.abs(goal - q0)))
    if span < 1e-3:
        return
    duration = max(1.0, 1.875 * span / READY_SPEED)
    t = np.linspace(0.0, duration, int(duration / 0.02) + 1)
    s = minimum_jerk([0.0], [1.0], duration, t).y[:, 0]
    motion = cell.arm.follow_joint_trajectory(t, q0 + s[:, None] * (goal - q0))
    status = wait(motion, cell.clock, 2.0 * duration + 2.0)
    if status is not MotionStatus.SUCCEEDED:
        raise motion.error or DeviceError(f"arm: the joint move to "
                                          f"{np.round(goal, 3).tolist()} ended {status.value}",
                                          device="arm")


def go_ready(cell: Cell) -> None:
    """The ready configuration, where the straight Cartesian programs start: the cell's own
    move (:class:`~engine.capabilities.ReadyPose`), else a joint move to
    ``status()["arm"]["ready_q"]`` (what a served cell reports); nothing when it has neither."""
    from ..capabilities import ReadyPose

    if isinstance(cell, ReadyPose):
        cell.go_ready()
        return
    q = cell.status().get("arm", {}).get("ready_q")
    if q is not None:
        joint_move(cell, q)
