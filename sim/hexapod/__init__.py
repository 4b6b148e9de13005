"""Passive hexapods (Stewart platforms with braked legs): geometry and inverse kinematics.

Thesis 2.1.4.3 and 3.1.1, eqs. (3.1)-(3.7). See :mod:`sim.hexapod.geometry` and
:mod:`sim.hexapod.kinematics`.
"""

from __future__ import annotations

from .errors import GeometryError, HexapodError
from .geometry import HexapodGeometry, default_geometry, neutral_top2base
from .kinematics import (
    LIMIT_NAMES,
    MARGIN_KINDS,
    Violation,
    check_pose,
    joint_angles,
    leg_lengths,
    leg_vectors,
    limit_margins,
    top_rotation_angle,
)

__all__ = [
    "LIMIT_NAMES",
    "MARGIN_KINDS",
    "GeometryError",
    "HexapodError",
    "HexapodGeometry",
    "Violation",
    "check_pose",
    "default_geometry",
    "joint_angles",
    "leg_lengths",
    "leg_vectors",
    "limit_margins",
    "neutral_top2base",
    "top_rotation_angle",
]
