"""The 7-DoF Franka Panda: project URDF, Pinocchio model and PyBullet body.

- :mod:`sim.robot.urdf`: ``panda_urdf(tool="tool_changer") -> str`` (deterministic),
  ``write_panda_urdf(directory) -> Path``; links ``panda_link0..8`` (= modified-DH frames;
  ``panda_link8`` is the flange), ``tool_changer``, ``tool_changer_face`` (the tool frame).
- :mod:`sim.robot.model`: ``RobotModel`` (FK, Jacobian, IK, RNEA, gravity, limits) over Pinocchio.
- :mod:`sim.robot.bullet`: ``load_panda(client_id, base_pose) -> BulletRobot``.
- :mod:`sim.robot.limits`: ``JointLimits``, ``LimitViolation``, ``check_limits``.
- :mod:`sim.robot.params`: ``panda_params()``, the numbers of ``data/panda.yaml`` with sources.
- :mod:`sim.robot.errors`: ``RobotError``, ``IKError``, ``UnknownFrameError``.

Poses are ``[x, y, z, qw, qx, qy, qz]``; conversions to PyBullet's ``xyzw`` live only in
:mod:`sim.conventions`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .bullet import IDENTITY_POSE, BulletRobot, load_panda
    from .errors import IKError, RobotError, UnknownFrameError
    from .limits import JointLimits, LimitViolation, check_limits, panda_limits
    from .model import RobotModel
    from .params import N_JOINTS, PandaParams, panda_params
    from .urdf import (
        BASE_LINK,
        FLANGE_LINK,
        TOOL_CHANGER_LINK,
        TOOL_LINK,
        TOOLS,
        panda_urdf,
        tool_frame_name,
        write_panda_urdf,
    )

_FROM_BULLET = ("IDENTITY_POSE", "BulletRobot", "load_panda")
_FROM_ERRORS = ("IKError", "RobotError", "UnknownFrameError")
_FROM_LIMITS = ("JointLimits", "LimitViolation", "check_limits", "panda_limits")
_FROM_PARAMS = ("N_JOINTS", "PandaParams", "panda_params")
_FROM_URDF = ("BASE_LINK", "FLANGE_LINK", "TOOL_CHANGER_LINK", "TOOL_LINK", "TOOLS",
              "panda_urdf", "tool_frame_name", "write_panda_urdf")


def __getattr__(name: str) -> object:
    """Import the public name from its module on first use: the URDF, the parameters and the
    limits do not load Pinocchio (``model``) or PyBullet (``bullet``)."""
    if name in _FROM_BULLET:
        from . import bullet

        return getattr(bullet, name)
    if name in _FROM_ERRORS:
        from . import errors

        return getattr(errors, name)
    if name in _FROM_LIMITS:
        from . import limits

        return getattr(limits, name)
    if name == "RobotModel":
        from . import model

        return getattr(model, name)
    if name in _FROM_PARAMS:
        from . import params

        return getattr(params, name)
    if name in _FROM_URDF:
        from . import urdf

        return getattr(urdf, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


__all__ = [
    "BASE_LINK",
    "FLANGE_LINK",
    "IDENTITY_POSE",
    "N_JOINTS",
    "TOOLS",
    "TOOL_CHANGER_LINK",
    "TOOL_LINK",
    "BulletRobot",
    "IKError",
    "JointLimits",
    "LimitViolation",
    "PandaParams",
    "RobotError",
    "RobotModel",
    "UnknownFrameError",
    "check_limits",
    "load_panda",
    "panda_limits",
    "panda_params",
    "panda_urdf",
    "tool_frame_name",
    "write_panda_urdf",
]
