"""engine.trajectories: a trajectory command is accepted exactly when it is well formed, starts
where the arm is and stays within the limits; the refusal names the first offending sample."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from engine.errors import DeviceError
from engine.trajectories import (
    JOINT_START_TOLERANCE,
    JointLimits,
    check_cartesian_trajectory,
    check_joint_trajectory,
)

LIMITS = JointLimits(np.full(3, -1.0), np.full(3, 1.0), np.full(3, 2.0))


@st.composite
def paths(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray]:
    k = draw(st.integers(2, 20))
    steps = draw(st.lists(st.floats(0.01, 0.5), min_size=k - 1, max_size=k - 1))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    q = np.array(draw(st.lists(st.lists(st.floats(-0.99, 0.99), min_size=3, max_size=3),
                               min_size=k, max_size=k)))
    return t, q


@settings(max_examples=200, deadline=None)
@given(paths())
def test_accepted_iff_within_the_limits(path: tuple[np.ndarray, np.ndarray]) -> None:
    t, q = path
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    ok = bool(np.all(speed <= LIMITS.velocity))
    if ok:
        ta, qa = check_joint_trajectory(t, q, q[0], LIMITS)
        assert np.array_equal(ta, t) and np.array_equal(qa, q)
    else:
        k, j = (int(v) for v in np.argwhere(speed > LIMITS.velocity)[0])
        with pytest.raises(DeviceError, match=rf"joint {j + 1} would move .* samples {k} and"):
            check_joint_trajectory(t, q, q[0], LIMITS)


@settings(max_examples=100, deadline=None)
@given(paths(), st.integers(0, 19), st.integers(0, 2), st.sampled_from([-1.5, 1.5]))
def test_a_sample_outside_the_limits_is_named(path: tuple[np.ndarray, np.ndarray], k: int,
                                              j: int, value: float) -> None:
    t, q = path
    k = 1 + k % (len(t) - 1)
    q = q.copy()
    q[k, j] = value
    with pytest.raises(DeviceError, match=rf"sample {k} puts joint {j + 1} at .* outside its "
                                          "joint limits"):
        check_joint_trajectory(t * 100.0, q, q[0], LIMITS)   # slow: only the limit counts


def test_the_start_and_the_form_are_checked() -> None:
    t, q = np.array([0.0, 1.0]), np.zeros((2, 3))
    with pytest.raises(DeviceError, match="from the current configuration"):
        check_joint_trajectory(t, q, np.full(3, 2 * JOINT_START_TOLERANCE), LIMITS)
    with pytest.raises(DeviceError, match="strictly increasing"):
        check_joint_trajectory([1.0, 0.5], q, q[0], LIMITS)
    with pytest.raises(DeviceError, match=r"shape \(K, 3\)"):
        check_joint_trajectory([0.0], q[:1], q[0], LIMITS)
    with pytest.raises(DeviceError, match="as an array of numbers"):
        check_joint_trajectory(t, [["a", "b", "c"]] * 2, q[0], LIMITS)
    poses = np.array([[0, 0, 0, 2.0, 0, 0, 0]] * 2)
    with pytest.raises(DeviceError, match="unit quaternions"):
        check_cartesian_trajectory(t, poses, lambda p: (0.0, 0.0))
    ta, pa = check_cartesian_trajectory(t, poses / [1, 1, 1, 2, 1, 1, 1], lambda p: (0.0, 0.0))
    assert np.allclose(pa[:, 3], 1.0)
    with pytest.raises(DeviceError, match="from the flange"):
        check_cartesian_trajectory(t, pa, lambda p: (0.01, 0.0))
