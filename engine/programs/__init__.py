"""Reconfiguration programs written only against :mod:`engine.ports` (thesis 3.2).

They drive the real cell, the simulation and the fake alike. Each returns a
:class:`ProgramReport` (steps with cell-clock times, checks with margins); on a device error it
makes the cell safe (``cell.safe_stop()``) and re-raises the same error class with the program
and step in the message. Preconditions are checked first and fail early (InterlockError for the
cell's state, BadInput / NotFound for arguments), before anything moves.
"""

from __future__ import annotations

from . import taught
from .moves import approach, latch, move_linear, withdraw
from .passive import HexapodPlan, move_rail, reconfigure_hexapods, turn_table
from .recovery import Finding, recover, survey
from .report import CheckRecord, ProgramReport, ProgramRun, StepRecord
from .tools import calibrate_component, pick_tool, place_tool, slot_of

__all__ = ["CheckRecord", "Finding", "HexapodPlan", "ProgramReport", "ProgramRun",
           "StepRecord", "approach", "calibrate_component", "latch", "move_linear", "move_rail",
           "pick_tool", "place_tool", "reconfigure_hexapods", "recover", "slot_of", "survey",
           "taught", "turn_table", "withdraw"]
