"""The registry of the simulated cell's part models, by name, built from the scene.

``parts[name]`` is the :class:`~sim.cell.parts.base.Part` whose coupling is called ``name``
(``rail_anchor``, ``table_handle``, each hexapod, each tool, each trolley): one entry per
couplable component, in the order the tool changer looks for an aligned coupling. The typed
attributes (:attr:`PartRegistry.rail`, ``table``, ``hexapods``, ``rack``, ``trolleys``) and the
tool changer's :attr:`PartRegistry.latch` are the same objects, for the devices that drive one
of them.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import numpy as np
from numpy.typing import NDArray

from sim.robot.bullet import BulletRobot

from ..config import CellConfig
from ..poses import alignment_error, transform_from_euler
from ..scene import Scene
from ..world import BulletWorld
from .base import BrakedPart, Part
from .hexapod import HexapodModel
from .latch import Latch
from .rack import ToolRack
from .rail import RailModel
from .table import TableModel
from .trolley import TrolleyModel

FloatArray = NDArray[np.float64]


class PartRegistry(Mapping[str, Part]):
    """Every part model of the cell by coupling name (module docstring).

    Parameters
    ----------
    rail, table : RailModel, TableModel
    hexapods : list of HexapodModel
    rack : ToolRack
        With its tools.
    trolleys : list of TrolleyModel
    latch : Latch
        The tool changer's latch (not a part: what latches onto them).
    """

    def __init__(self, rail: RailModel, table: TableModel, hexapods: list[HexapodModel],
                 rack: ToolRack, trolleys: list[TrolleyModel], latch: Latch) -> None:
        self.rail = rail
        self.table = table
        self.hexapods = {h.name: h for h in hexapods}
        self.rack = rack
        self.trolleys = {t.name: t for t in trolleys}
        self.latch = latch
        self._by_name: dict[str, Part] = {rail.name: rail, table.name: table, **self.hexapods,
                                          **rack.tools, **self.trolleys}
        #: The parts held by brakes or plungers, checked after every physics step.
        self.braked: tuple[BrakedPart, ...] = (rail, table, *self.hexapods.values())

    def __getitem__(self, name: str) -> Part:
        return self._by_name[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._by_name)

    def __len__(self) -> int:
        return len(self._by_name)

    def couplable(self) -> list[Part]:
        """The parts the tool changer can latch onto now (tools only when docked)."""
        return [part for part in self._by_name.values() if part.available]

    def aligned(self, tool2world: FloatArray) -> tuple[Part | None, float, float]:
        """The couplable part closest to the tool frame ``tool2world`` (4, 4) and its
        (distance [m], angle [rad]); ``(None, inf, inf)`` when there is none."""
        best: tuple[Part | None, float, float] = (None, float("inf"), float("inf"))
        for part in self.couplable():
            d, a = alignment_error(tool2world, part.coupling2world())
            if d < best[1]:
                best = (part, d, a)
        return best

    def engage_safe(self) -> None:
        """Safe state after a stop: every brake and plunger that can engage engages."""
        for part in self.braked:
            part.engage_safe()

    def configure_motors(self) -> None:
        """Set the parts' joint motors from their brake states (before dynamic steps)."""
        for part in self.braked:
            part.configure_motor()


def build_parts(world: BulletWorld, scene: Scene, cfg: CellConfig) -> PartRegistry:
    """The part models of the bodies of ``scene`` as ``cfg`` describes them, in their
    configured initial state (brakes engaged; no PyBullet state is changed here)."""
    robot: BulletRobot = scene.robot
    rail_cfg = cfg.section("rail")
    table_cfg = cfg.section("table")
    latch_cfg = cfg.section("latch")
    indices = [float(a) for a in table_cfg["indices"]]
    rail = RailModel(world.client_id, robot.body_id, scene.carriage_joint,
                     length=float(rail_cfg["length"]),
                     anchor2world=transform_from_euler(rail_cfg["anchor"]),
                     axis=scene.rail2world[:3, 0],
                     brake_force=float(rail_cfg["brake_force"]),
                     friction=float(rail_cfg["friction"]), position=float(rail_cfg["position"]))
    table = TableModel(world, scene.table, scene.table_joint, scene.table_handle_link,
                       centre2world=scene.table_centre2world,
                       handle2top=transform_from_euler(table_cfg["handle"]), indices=indices,
                       index_tolerance=float(table_cfg["index_tolerance"]),
                       plunger_torque=float(table_cfg["plunger_torque"]),
                       friction=float(table_cfg["friction"]),
                       angle=indices[int(table_cfg["index"])])
    hexapods = [HexapodModel(world, hb) for hb in scene.hexapods]
    rack = ToolRack(world, robot.tool_pose, scene.parts)
    for t in cfg.tools:
        rack.add(t.name, t.kind, scene.tools[t.name], transform_from_euler(t.slot))
    trolleys = [TrolleyModel(t.name, transform_from_euler(t.pose)) for t in cfg.trolleys]
    latch = Latch(world, (robot.body_id, robot.link_index(robot.tool_link)),
                  (float(latch_cfg["position_tolerance"]), float(latch_cfg["angle_tolerance"])),
                  float(latch_cfg["max_force"]))
    return PartRegistry(rail, table, hexapods, rack, trolleys, latch)
