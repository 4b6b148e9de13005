"""Teach the example workspace's reconfiguration programs by guidance (thesis 3.2).

A scripted operator runs the teaching procedure of :mod:`engine.operations.teach_program`
exactly as a person does on the Teach screen, through the ports: carry the flange to the rail
anchor (a person guides it there by hand; the script uses the arm's own straight approach),
lock the tool changer, record the initial pose (button A), release the rail brakes, guide the
robot base along the rail in small hand-guiding nudges (``arm.guide_cartesian`` in gravity
compensation, :data:`NUDGE` per press), engage the brakes, record the final pose, unlock and
back off. The generated program is saved as a named ``reconfiguration`` entry, then the
return trip is taught the same way.

``rail_to_station_b`` pushes the robot :data:`STATION_OFFSET` along the rail from where it
starts; ``rail_to_station_a`` brings it back. The example behaviour ``rail_taught_stations``
uses both by name.
"""

from __future__ import annotations

import numpy as np

from ...errors import DeviceError
from ...operations import teach
from ...operations.teach_program import ProgramTeaching, prepare_program
from ...ports import Cell
from ...programs.moves import approach, find_component, free_tool_changer, latch, withdraw
from ...programs.passive import APPROACH
from ...store import SkillStore
from .teach import move_joints_to

#: How far station B is from the rail's start position, along the rail axis [m].
STATION_OFFSET = 0.1
#: One hand-guiding nudge [m] (a press of a guiding key on the console moves about this much).
NUDGE = 0.002
#: The example programs: name -> (description, displacement along the rail [m]).
EXAMPLE_PROGRAMS: dict[str, tuple[str, float]] = {
    "rail_to_station_b": ("push the robot to station B (taught by guidance)", STATION_OFFSET),
    "rail_to_station_a": ("bring the robot back to station A (taught by guidance)",
                          -STATION_OFFSET),
}


def guide_rail(cell: Cell, distance: float, nudge: float = NUDGE) -> None:
    """Guide the robot base ``distance`` [m] along the rail axis by hand: gravity compensation
    on, nudges of at most ``nudge`` [m], gravity compensation off (the rail's brakes released,
    the tool changer latched onto the anchor)."""
    axis = np.asarray(cell.status().get("rail", {}).get("axis", [1.0, 0.0, 0.0]),
                      dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    target = cell.rail.state().position + distance
    cell.arm.set_gravity_compensation(True)
    try:
        for _ in range(int(np.ceil(abs(distance) / nudge)) + 20):
            left = target - cell.rail.state().position
            if abs(left) < 1e-4:
                break
            step = float(np.clip(left, -nudge, nudge))
            cell.arm.guide_cartesian(np.concatenate([step * axis, np.zeros(3)]))
            cell.clock.sleep(0.01)
    finally:
        cell.arm.set_gravity_compensation(False)


def teach_rail_program(store: SkillStore, cell: Cell, name: str, distance: float,
                       description: str) -> None:
    """Teach one rail program by guidance (module docstring) and save it as ``name``."""
    t = ProgramTeaching(cell, "rail")
    anchor = find_component(cell, kind="rail_anchor")
    free_tool_changer(cell, "teaching")
    approach(cell, anchor.coupling, APPROACH, "guide to the rail anchor")
    latch(cell, anchor.name)
    try:
        t.record()
        t.toggle_brakes()
        try:
            guide_rail(cell, distance)
        finally:
            if not t.engaged():
                t.toggle_brakes()
        t.record()
    finally:                          # braked where it is: unlatch and back off, as a person
        if t.latched() and t.engaged():
            cell.tool_changer.unlock()
            withdraw(cell, APPROACH)
    if t.step().key != "finish":
        raise DeviceError(f"teaching {name}: ended at step {t.step().title!r}", device="rail")
    prepared = prepare_program(store, name, t, robot=str(cell.status().get("implementation",
                                                                            cell.name)),
                               description=description)
    existing = prepared.existing
    teach.commit(store, prepared, None if existing is None else existing.version)


def teach_example_programs(store: SkillStore, cell: Cell, *, overwrite: bool = False
                           ) -> list[str]:
    """Teach the example reconfiguration programs (:data:`EXAMPLE_PROGRAMS`) into ``store``
    on ``cell``; programs already there are kept unless ``overwrite``. The rail ends where it
    started. Returns the names written."""
    have = set(store.names())
    written: list[str] = []
    home = np.asarray(cell.arm.state().q, dtype=np.float64)
    try:
        for name, (description, distance) in EXAMPLE_PROGRAMS.items():
            if name in have and not overwrite:
                continue
            teach_rail_program(store, cell, name, distance, description)
            written.append(name)
    finally:
        move_joints_to(cell, home)
    return written
