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
#: Most samples a rollout may have (7 joints: about 56 MB); ``dt`` must be coarse enough.
MAX_ROLLOUT_SAMPLES = 1_000_000
#: Longest motion [s] a rollout suggests a coarser step for (longer ones are taught wrongly).
MAX_MOTION = 3600.0


def duration_of(skill: Skill) -> float | None:
    """The duration [s] of a skill's motion from its payload, without rolling it out (None for
    kinds that have none); a trapezoidal ptp move's from its limits (A.17-A.19)."""
    p = skill.payload
    if skill.kind in ("dmp", "aldmp", "cartesian_dmp") or (
            skill.kind == "ptp" and "duration" in p and "v_max" not in p):
        return float(p.get("duration", 0.0))
    if skill.kind == "ptp" and "start" in p and "v_max" in p:
        dq = np.abs(np.asarray(p["goal"], dtype=np.float64)
                    - np.asarray(p["start"], dtype=np.float64))
        v = np.broadcast_to(np.asarray(p["v_max"], dtype=np.float64), dq.shape)
        a = np.broadcast_to(np.asarray(p.get("a_max", 1.0), dtype=np.float64), dq.shape)
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            t = np.where(dq > 0, dq / v + v / a, 0.0)
        return float(np.max(t)) if t.size else 0.0
    return None


def _check_samples(skill: Skill, dt: float) -> None:
    """BadInput when rolling ``skill`` out every ``dt`` seconds would exceed
    :data:`MAX_ROLLOUT_SAMPLES` (checked before any sample is made)."""
    duration = duration_of(skill)
    if duration is None:
        return
    n = duration / dt if np.isfinite(duration) else np.inf
    if not np.isfinite(n) or n > MAX_ROLLOUT_SAMPLES:
        span = f"{duration:.3g} s" if np.isfinite(duration) else "an unbounded time"
        need = duration / MAX_ROLLOUT_SAMPLES if np.isfinite(duration) else None
        fix = (f"use --dt {need:.2g} or larger" if need is not None and duration <= MAX_MOTION
               else "a motion that long means its limits are too small: re-teach it with "
               "realistic ones")
        raise BadInput(f"rolling {skill.name} out every {dt:g} s gives "
                       f"{'too many' if not np.isfinite(n) else f'{n:.3g}'} samples over "
                       f"{span}, more than the limit of {MAX_ROLLOUT_SAMPLES:,}; {fix}")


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
    if not np.isfinite(dt) or dt <= 0:
        raise BadInput(f"Expected a time step dt > 0 s, got {dt}")
    kind = skill.kind
    _check_samples(skill, dt)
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
