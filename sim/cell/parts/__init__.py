"""One model object per part of the simulated cell, each owning its state, constraints,
motors and per-step checks, looked up by name in a :class:`PartRegistry`.

=====================  ====================================================================
model                  what it owns
=====================  ====================================================================
:class:`RailModel`     carriage position, brakes, held position, end stops, brake/friction
                       motor
:class:`TableModel`    angle, plungers, indices, held angle, plunger/friction motor, handle
:class:`HexapodModel`  top plate, leg brakes and their constraint, leg and joint limit
                       checks per physics step, the margin cache, the leg visuals
:class:`Latch`         the tool changer's latch: locked, air, the part latched onto, the
                       fixed constraint
:class:`ToolRack`      slots, docked tools (:class:`ToolModel`), the tool on the flange,
                       what the gripper holds
:class:`TrolleyModel`  a trolley's calibration coupling (fixed in the cell)
=====================  ====================================================================

The interface every couplable part answers is :class:`Part` (:mod:`sim.cell.parts.base`).
"""

from __future__ import annotations

from .base import BrakedPart, Part, StepInfo, Stop
from .hexapod import HexapodModel, motion_bound
from .latch import Latch
from .rack import ToolModel, ToolRack
from .rail import RailModel
from .registry import PartRegistry, build_parts
from .table import TableModel
from .trolley import TrolleyModel

__all__ = ["BrakedPart", "HexapodModel", "Latch", "Part", "PartRegistry", "RailModel", "StepInfo",
           "Stop", "TableModel", "ToolModel", "ToolRack", "TrolleyModel", "build_parts",
           "motion_bound"]
