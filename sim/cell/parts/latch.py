"""The tool changer's latch: open or closed, compressed air, and the part it holds.

Closing the latch onto a part (:meth:`Latch.couple`) asks the part to attach itself: a passive
part or a trolley is joined to the tool frame by a ``JOINT_FIXED`` constraint with
``latch.max_force`` (:meth:`Latch.fix`), a tool is mounted on the flange. Opening it
(:meth:`Latch.open`) asks the part to detach itself. Whether the cell steps full dynamics is
the latch's answer too (:attr:`Latch.dynamic`: latched onto a free passive part).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from engine.interlocks import Attachment
from engine.ports import ToolChangerState

from ..world import BulletWorld
from .base import Part, StepInfo, Stop

FloatArray = NDArray[np.float64]


class Latch:
    """The latch of the tool changer.

    Parameters
    ----------
    world : BulletWorld
    tool : (int, int)
        (body, link) of the robot's tool frame (the tool changer's mating face).
    tolerance : (float, float)
        How far [m] and how much turned [rad] a coupling may be from the tool frame and still
        be latched onto (``latch.position_tolerance``, ``latch.angle_tolerance``).
    max_force : float
        Force cap of the latch constraint [N] (``latch.max_force``).
    """

    def __init__(self, world: BulletWorld, tool: tuple[int, int], tolerance: tuple[float, float],
                 max_force: float) -> None:
        self._world = world
        self._tool = tool
        self.tolerance = tolerance
        self.max_force = max_force
        self.locked = False
        self.air = True
        #: The part latched onto (None when open or closed on nothing).
        self.part: Part | None = None
        #: The fixed constraint to a passive part or trolley (None otherwise).
        self.constraint: int | None = None

    @property
    def attached(self) -> str:
        """Name of the part latched onto ("" when none)."""
        part = self.part
        return "" if part is None else part.name

    def state(self) -> ToolChangerState:
        """The tool changer's port state."""
        return ToolChangerState(locked=self.locked, air=self.air, attached=self.attached)

    def attachment(self) -> Attachment:
        """What the latch holds, as the interlocks see it."""
        part = self.part
        return part.attachment() if self.locked and part is not None else Attachment()

    @property
    def dynamic(self) -> bool:
        """True when latched onto a free passive part (read every physics step)."""
        part = self.part
        return self.locked and part is not None and part.free

    def within(self, distance: float, angle: float) -> bool:
        """Whether a coupling ``distance`` [m] / ``angle`` [rad] away can be latched onto."""
        return distance <= self.tolerance[0] and angle <= self.tolerance[1]

    # ------------------------------------------------------------ coupling
    def fix(self, child: tuple[int, int] | None, target2world: FloatArray) -> None:
        """Join the tool frame to ``child`` (body, link; None = the world) at
        ``target2world`` (4, 4) with a fixed constraint."""
        self.constraint = self._world.fix(self._tool, child, target2world, self.max_force)

    def unfix(self) -> None:
        """Remove the fixed constraint, if any."""
        if self.constraint is not None:
            self._world.remove_constraint(self.constraint)
            self.constraint = None

    def couple(self, part: Part, target2world: FloatArray) -> None:
        """Latch onto ``part``, its coupling at ``target2world`` (the arm already there)."""
        part.attach(self, target2world)
        self.part = part

    def close(self) -> None:
        """The latch is closed (on :attr:`part` or on nothing)."""
        self.locked = True

    def open(self) -> None:
        """Open the latch; the part latched onto detaches itself."""
        part = self.part
        if part is not None:
            part.detach(self)
        else:
            self.unfix()
        self.part = None
        self.locked = False

    # ------------------------------------------------------------ checks
    def check_after_step(self, step: StepInfo) -> Stop | None:
        """A motion latched onto a part that cannot move drags it."""
        part = self.part
        if step.moving and self.locked and part is not None and part.fixed:
            return Stop(f"the arm would drag {part.name}, whose brakes are engaged; stopped",
                        part.name)
        return None

    # ------------------------------------------------------------ persistence
    def to_state(self) -> dict[str, Any]:
        """``{"locked", "air", "attached"}`` (:meth:`sim.cell.SimCell.sim_state`)."""
        return {"locked": self.locked, "air": self.air, "attached": self.attached}
