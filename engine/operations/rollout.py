"""Rolling a stored skill out: the motion it reproduces, sampled at a constant time step.

``cell skills rollout`` writes it as CSV, ``cell skills plot`` and the console's Skills screen
draw it beside the demonstration: one implementation for all three.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..demonstration import POSE_COLUMNS, joint_columns
from ..errors import BadInput
from ..store import Skill

FloatArray = NDArray[np.float64]


def reproduce(skill: Skill, dt: float) -> tuple[FloatArray, FloatArray, list[str]]:
    """Roll a stored skill out: ``t`` (K,) [s], ``y`` (K, d) and the names of ``y``'s columns.

    Parameters
    ----------
    skill : Skill
        A ``dmp``, ``aldmp``, ``cartesian_dmp`` or ``ptp`` skill (a family generalises first).
    dt : float
        Time step [s], > 0.

    Raises
    ------
    BadInput
        Another kind, a bad time step, or a ptp skill without a stored start.
    """
    if dt <= 0:
        raise BadInput(f"Expected a time step dt > 0 s, got {dt}")
    kind = skill.kind
    if kind in ("dmp", "aldmp"):
        t, y = skill.to_object().rollout(dt)
        return t, y, list(joint_columns(y.shape[1]))
    if kind == "cartesian_dmp":
        t, y = skill.to_object().rollout(dt)
        return t, y, list(POSE_COLUMNS)
    if kind == "ptp":
        return _ptp_rollout(skill.payload, dt)
    if kind == "reconfiguration":
        raise BadInput(f"{skill.name} is a taught reconfiguration program, not a motion to roll "
                       f"out; `cell skills show {skill.name}` prints its steps and `cell sim "
                       f"program {skill.name}` runs it")
    raise BadInput(f"{skill.name} is a {kind}; rollout works on dmp, aldmp, cartesian_dmp and "
                   "ptp skills" + (" (generalize the family first)" if kind == "family" else ""))


def _ptp_rollout(p: dict[str, Any], dt: float) -> tuple[FloatArray, FloatArray, list[str]]:
    from skills.ptp import minimum_jerk, minimum_jerk_pose, trapezoidal_trajectory

    if "start" not in p:
        raise BadInput("this ptp skill stores no start; it can only be run from the robot's "
                       "current position")
    if p.get("profile", "trapezoidal" if "v_max" in p else "minimum_jerk") == "trapezoidal":
        traj = trapezoidal_trajectory(p["start"], p["goal"], p["v_max"], p["a_max"], dt)
        return traj.t, traj.y, list(joint_columns(traj.y.shape[1]))
    duration = float(p["duration"])
    n = int(np.ceil(duration / dt - 1e-9))
    t = np.minimum(np.arange(n + 1) * dt, duration)
    if p["space"] == "cartesian":
        return t, minimum_jerk_pose(p["start"], p["goal"], duration, t).pose, list(POSE_COLUMNS)
    traj = minimum_jerk(p["start"], p["goal"], duration, t)
    return traj.t, traj.y, list(joint_columns(traj.y.shape[1]))
