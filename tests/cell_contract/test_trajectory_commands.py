"""What an arm accepts as a trajectory command (engine/trajectories.py), on every implementation.

Each malformed command is refused before anything moves, by every implementation alike: the
same :class:`DeviceError` message as the scripted fake's (measured numbers aside), and the arm
is where it was.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from engine.errors import DeviceError
from engine.fake import default_fake_cell
from engine.ports import Cell

from .helpers import assert_safe

_NUMBER = re.compile(r"-?\d+(\.\d+)?(e-?\d+)?")


def _q(cell: Cell, k: int = 5, step: float = 0.0, joint: int = 0) -> tuple[Any, Any]:
    q0 = cell.arm.state().q
    t = np.linspace(0.0, 1.0, k)
    q = np.repeat(q0[None, :], k, axis=0)
    q[:, joint] += step * np.linspace(0.0, 1.0, k)
    return t, q


def _poses(cell: Cell, k: int = 5) -> tuple[Any, Any]:
    p0 = cell.arm.state().tool_pose
    return np.linspace(0.0, 1.0, k), np.repeat(p0[None, :], k, axis=0)


def _off_start(cell: Cell) -> Any:
    t, q = _q(cell)
    q += 0.05
    return cell.arm.follow_joint_trajectory(t, q)


def _too_fast(cell: Cell) -> Any:
    t, q = _q(cell, k=3, step=3.0)            # 3 rad in 1 s on joint 1 (limit 2.175 rad/s)
    return cell.arm.follow_joint_trajectory(t, q)


def _out_of_limits(cell: Cell) -> Any:
    t, q = _q(cell, k=50, step=3.0, joint=1)  # joint 2 past its upper limit (1.76 rad)
    t = np.linspace(0.0, 10.0, 50)
    return cell.arm.follow_joint_trajectory(t, q)


def _times_back(cell: Cell) -> Any:
    t, q = _q(cell)
    return cell.arm.follow_joint_trajectory(t[::-1], q)


def _times_short(cell: Cell) -> Any:
    t, q = _q(cell)
    return cell.arm.follow_joint_trajectory(t[:-1], q)


def _one_sample(cell: Cell) -> Any:
    t, q = _q(cell, k=1)
    return cell.arm.follow_joint_trajectory(t, q)


def _nan(cell: Cell) -> Any:
    t, q = _q(cell)
    q[2, 3] = np.nan
    return cell.arm.follow_joint_trajectory(t, q)


def _wrong_width(cell: Cell) -> Any:
    t, q = _q(cell)
    return cell.arm.follow_joint_trajectory(t, q[:, :6])


def _pose_off_start(cell: Cell) -> Any:
    t, p = _poses(cell)
    p[:, 0] += 0.05
    return cell.arm.follow_cartesian_trajectory(t, p)


def _not_unit(cell: Cell) -> Any:
    t, p = _poses(cell)
    p[3, 3:] *= 1.5
    return cell.arm.follow_cartesian_trajectory(t, p)


CASES: dict[str, Callable[[Cell], Any]] = {
    "start away from the arm": _off_start, "too fast": _too_fast,
    "outside the joint limits": _out_of_limits, "times going back": _times_back,
    "times not matching the samples": _times_short, "a single sample": _one_sample,
    "not a number": _nan, "wrong number of joints": _wrong_width,
    "Cartesian start away from the flange": _pose_off_start,
    "Cartesian poses without unit quaternions": _not_unit,
}


def refusal(cell: Cell, command: Callable[[Cell], Any]) -> str:
    before = cell.arm.state().q
    with pytest.raises(DeviceError) as info:
        command(cell)
    message = str(info.value)
    assert message.startswith("arm: ") and "\n" not in message, message
    assert np.array_equal(cell.arm.state().q, before), "a refused command moved the arm"
    assert not cell.arm.state().moving
    assert_safe(cell)
    return _NUMBER.sub("#", message)


@pytest.mark.parametrize("name", list(CASES))
def test_every_implementation_refuses_a_bad_trajectory_alike(cell: Cell, name: str) -> None:
    expected = refusal(default_fake_cell(), CASES[name])
    assert refusal(cell, CASES[name]) == expected
