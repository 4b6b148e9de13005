"""What the simulated arm can reach from where its base is (inverse kinematics, thesis 2.2)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.conventions import transform_from_pose7
from sim.robot.errors import IKError

if TYPE_CHECKING:
    from .core import CellCore


def reachable(core: CellCore, poses: ArrayLike) -> NDArray[np.bool_]:
    """Whether IK finds joint positions putting the tool frame at each pose.

    Parameters
    ----------
    core : CellCore
        The cell; its base is where the carriage is now.
    poses : array-like, shape (K, 7)
        Tool-frame targets in the world frame.

    Returns
    -------
    ndarray of bool, shape (K,)
        Seeded at the ready configuration (``RobotModel.home``), with random restarts.
    """
    targets = np.asarray(poses, dtype=np.float64).reshape(-1, 7)
    out = np.ones(len(targets), dtype=bool)
    for k, pose in enumerate(targets):
        try:
            core.ik(transform_from_pose7(pose), core.model.home)
        except IKError:
            out[k] = False
    return out
