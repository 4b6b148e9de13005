"""The tool rack: its slots, the tools docked in them, the tool on the flange, what it holds.

A tool is a part (:class:`ToolModel`) the latch mounts on the flange instead of joining it
with a constraint: it then follows the tool frame kinematically (its mass is not part of the
arm's dynamics), and so does the part the gripper holds (:meth:`ToolRack.follow`). Unlatching
docks the tool in its slot; the interlocks allow that only while it is there
(:meth:`ToolModel.dock_offset`, rule 3 of :mod:`engine.interlocks`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from engine.interlocks import Attachment, Offset
from sim.conventions import pose7_from_transform

from ..poses import alignment_error
from ..world import BulletWorld
from .base import Part
from .latch import Latch

FloatArray = NDArray[np.float64]


class ToolModel(Part):
    """A tool: its body, its rack slot and whether it is docked there.

    Parameters
    ----------
    name : str
    tool_kind : {"gripper", "screwdriver"}
        What the tool is (``tools[].kind`` of ``cell.yaml``).
    world : BulletWorld
    body : int
        The tool's body (its frame is the tool's coupling).
    slot2world : ndarray, shape (4, 4)
        Its rack slot.
    rack : ToolRack
        The rack it belongs to.
    """

    kind = "tool"

    def __init__(self, name: str, tool_kind: str, world: BulletWorld, body: int,
                 slot2world: FloatArray, rack: ToolRack) -> None:
        super().__init__(name)
        self.tool_kind: str = tool_kind
        self._world = world
        self.body = body
        self.slot2world = slot2world
        self._rack = rack

    @property
    def docked(self) -> bool:
        """True unless the tool is mounted on the flange."""
        return self._rack.mounted is not self

    @property
    def available(self) -> bool:
        """A tool is latched onto only while docked."""
        return self.docked

    def coupling2world(self) -> FloatArray:
        """(4, 4) world pose of the tool's coupling (its body frame)."""
        return self._world.base_transform(self.body)

    def coupling_pose(self) -> FloatArray:
        """Pose (7,) of the tool's coupling."""
        return self._world.base_pose(self.body)

    def attachment(self) -> Attachment:
        """A tool mounted on the tool changer."""
        return Attachment.tool(self.name)

    def dock_offset(self, tolerance: tuple[float, float]) -> Offset:
        """How far the tool is from its rack slot (rule 3 of :mod:`engine.interlocks`):
        ``tolerance`` [m], [rad] is the latch's."""
        return Offset(f"slot_{self.name}", *alignment_error(self.coupling2world(),
                                                            self.slot2world), tolerance)

    def attach(self, latch: Latch, target2world: FloatArray) -> None:
        """Mounted on the flange: it follows the tool frame from now on."""
        self._rack.mount(self)

    def detach(self, latch: Latch) -> None:
        """Docked in its slot again."""
        self._rack.dock(self)


class ToolRack:
    """The rack's tools, the one on the flange and the part the gripper holds.

    Parameters
    ----------
    world : BulletWorld
    flange_pose : callable
        Returns the world pose (7,) of the robot's tool frame (where a mounted tool sits).
    loose_parts : dict of str to int
        Bodies of the parts on the trolleys the gripper can pick.
    """

    def __init__(self, world: BulletWorld, flange_pose: Callable[[], FloatArray],
                 loose_parts: dict[str, int]) -> None:
        self._world = world
        self._flange_pose = flange_pose
        self.loose_parts = loose_parts
        self.tools: dict[str, ToolModel] = {}
        #: The tool on the flange (None when every tool is docked).
        self.mounted: ToolModel | None = None
        #: The part the gripper holds ("" when none).
        self.holding = ""

    def add(self, name: str, tool_kind: str, body: int, slot2world: FloatArray
            ) -> ToolModel:
        """A tool docked in its slot."""
        tool = ToolModel(name, tool_kind, self._world, body, slot2world, self)
        self.tools[name] = tool
        return tool

    @property
    def mounted_name(self) -> str:
        """Name of the tool on the flange ("" when none)."""
        tool = self.mounted
        return "" if tool is None else tool.name

    def slots(self) -> dict[str, FloatArray]:
        """(4, 4) pose of every tool's slot, by slot name ``slot_<tool>``."""
        return {f"slot_{n}": t.slot2world for n, t in self.tools.items()}

    def mount(self, tool: ToolModel) -> None:
        """Put ``tool`` on the flange (it follows the tool frame)."""
        self.mounted = tool
        self.follow()

    def dock(self, tool: ToolModel) -> None:
        """Put ``tool`` back in its slot."""
        self._world.set_base_pose(tool.body, pose7_from_transform(tool.slot2world))
        if self.mounted is tool:
            self.mounted = None

    def follow(self) -> None:
        """Move the mounted tool and the held part with the tool frame (kinematic)."""
        tool = self.mounted
        if tool is not None:
            pose = self._flange_pose()  # the one PyBullet -> 7-vector conversion
            self._world.set_base_pose(tool.body, pose)
            if self.holding:
                self._world.set_base_pose(self.loose_parts[self.holding], pose)

    def part_poses(self) -> dict[str, list[float]]:
        """World pose (7,) of every loose part (:meth:`sim.cell.SimCell.sim_state`)."""
        return {n: self._world.base_pose(b).tolist() for n, b in self.loose_parts.items()}

    def restore_part_poses(self, poses: dict[str, list[float]]) -> None:
        """Put the loose parts at :meth:`part_poses` (KeyError for an unknown part)."""
        for n, pose in poses.items():
            self._world.set_base_pose(self.loose_parts[n], pose)
