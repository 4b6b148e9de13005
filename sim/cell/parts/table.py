"""The passive rotary table (thesis 2.1.4.2): the table axis, its index plungers and handle.

The robot latches onto the handle (a fixed link of the table top), the plungers retract, the
arm carries the handle along the circle about the axis and the plungers engage at an index.
Engaged plungers hold the top at :attr:`TableModel.hold` with a position motor capped at
``table.plunger_torque``; retracted ones leave only friction (``table.friction``).

Hand guiding (thesis 3.2), latched onto the handle with the plungers retracted: the nudge's
translation is projected on the handle's tangent about the table axis and turns the table by
that arc, ``dtheta = (d . t) / r`` (``t`` the unit tangent ``z x r / |r|``, ``r`` the handle's
distance from the axis); the other components are resisted by the axis and ignored, and the
flange follows the handle. The table turns without limits; the plungers engage at an index
(rule 8) once the operator has guided it there.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from engine.interlocks import TABLE, TABLE_HANDLE, PassivePart, index_at, nearest_index, table_part
from engine.ports import TableState

from ..poses import rot_z
from ..world import BulletWorld
from .base import BrakedPart, GuideStep, StepInfo, Stop
from .joint import HeldJoint
from .latch import Latch

FloatArray = NDArray[np.float64]

#: Deviation of the plunged top from its held angle that counts as a drag [rad].
DRAG_ANGLE = 2e-3
#: Table turn between two "guided" device events [rad] (arriving at an index is one too).
GUIDE_EVENT_STEP = np.radians(10.0)


class TableModel(BrakedPart):
    """The table top, turned through its handle.

    Parameters
    ----------
    world : BulletWorld
    body, joint, handle_link : int
        The table's body, its axis joint and the handle's link.
    centre2world : ndarray, shape (4, 4)
        The table centre (axis along z).
    handle2top : ndarray, shape (4, 4)
        The handle coupling in the table-top frame.
    indices : sequence of float
        Index angles [rad]; ``index_tolerance`` [rad] says when the top is at one.
    plunger_torque, friction : float
        Holding torque of the plungers and friction of the free top [N m].
    angle : float
        Initial angle [rad] (held by the plungers).
    """

    kind = "table_handle"

    def __init__(self, world: BulletWorld, body: int, joint: int, handle_link: int, *,
                 centre2world: FloatArray, handle2top: FloatArray, indices: list[float],
                 index_tolerance: float, plunger_torque: float, friction: float,
                 angle: float) -> None:
        super().__init__(TABLE_HANDLE, TABLE)
        self._world = world
        self._body = body
        self._joint = HeldJoint(world.client_id, body, joint, hold_force=plunger_torque,
                                friction=friction)
        self._handle_link = handle_link
        self.centre2world = centre2world
        self.handle2top = handle2top
        self.indices = indices
        self.index_tolerance = index_tolerance
        #: Where the engaged plungers hold the top [rad].
        self.hold = angle
        #: Angle measured after the last physics step [rad].
        self.measured = angle
        #: (angle, index) of the last "guided" event (None: none since the release).
        self.guided_at: tuple[float, int | None] | None = None

    # ------------------------------------------------------------ the joint
    def angle(self) -> float:
        """Table angle [rad]."""
        return self._joint.read()

    def set_angle(self, angle: float) -> None:
        """Teleport the table top (kinematic)."""
        self._joint.teleport(angle)

    def measure(self) -> None:
        """Read the angle into :attr:`measured`."""
        self.measured = self._joint.read()

    def state(self) -> TableState:
        """The table's port state (the index within ``index_tolerance``)."""
        angle = self.angle()
        return TableState(angle, index_at(angle, self.indices, self.index_tolerance),
                          self.engaged)

    def nearest_index(self, angle: float) -> tuple[int, float]:
        """Index nearest to ``angle`` and its angular distance [rad]."""
        return nearest_index(angle, self.indices)

    def handle_path(self, angles: FloatArray) -> FloatArray:
        """(K, 4, 4) world poses of the handle coupling at table angles ``angles`` (K,) [rad]."""
        centre = self.centre2world
        return np.array([centre @ rot_z(float(a)) @ self.handle2top for a in angles])

    # ------------------------------------------------------------ the coupling
    def coupling2world(self) -> FloatArray:
        """(4, 4) pose of the handle coupling now."""
        return self._world.link_frame2world(self._body, self._handle_link)

    def coupling_pose(self) -> FloatArray:
        """Pose (7,) of the handle coupling now."""
        return self._world.link_pose(self._body, self._handle_link)

    def passive_part(self) -> PassivePart:
        """The index plungers."""
        return table_part(self.engaged)

    def attach(self, latch: Latch, target2world: FloatArray) -> None:
        """The tool frame is joined to the handle."""
        latch.fix((self._body, self._handle_link), target2world)

    # ------------------------------------------------------------ plungers
    def engage(self) -> None:
        """Engage at the nearest index: the plunger centres the top in the index hole."""
        angle = self.angle()
        k, _ = self.nearest_index(angle)
        target = angle + float(np.angle(np.exp(1j * (self.indices[k] - angle))))
        self.set_angle(target)
        self.engaged = True
        self.hold = target

    def engage_safe(self) -> None:
        """After a stop: engage where the top is, if that is at an index (no centring)."""
        if not self.engaged:
            angle = self.angle()
            if self.nearest_index(angle)[1] <= self.index_tolerance:
                self.engaged = True
                self.hold = angle

    def release(self) -> None:
        """Retract the plungers."""
        self.engaged = False
        angle = self.angle()
        self.guided_at = (angle, index_at(angle, self.indices, self.index_tolerance))

    def configure_motor(self) -> None:
        """The plunger motor (engaged) or the friction motor (retracted), module docstring."""
        self._joint.configure_motor(self.engaged, self.hold)

    def check_after_step(self, step: StepInfo) -> Stop | None:
        """Plunged and turned more than DRAG_ANGLE from the held angle."""
        if self.engaged and abs(self.measured - self.hold) > DRAG_ANGLE:
            return Stop("table turned with its plungers engaged", TABLE)
        return None

    # ------------------------------------------------------------ guiding
    def guide_step(self, twist: FloatArray) -> GuideStep:
        """The table turns by the nudge's tangential arc over the handle radius (module
        docstring); no limits."""
        centre = self.centre2world
        z = centre[:3, 2]
        r = self.coupling2world()[:3, 3] - centre[:3, 3]
        r -= float(r @ z) * z
        radius = float(np.linalg.norm(r))
        a0 = self.angle()
        a1 = a0 + float(twist[:3] @ np.cross(z, r)) / (radius * radius)

        def apply() -> None:
            self._joint.teleport(a1)
            self.measured = a1

        def undo() -> None:
            self._joint.teleport(a0)
            self.measured = a0

        return GuideStep(None, apply, undo)

    def guided_event(self) -> str | None:
        """``"table: guided to 90.0 deg (index 2)"`` every GUIDE_EVENT_STEP and on arriving
        at (or leaving) an index."""
        a = self.measured
        k = index_at(a, self.indices, self.index_tolerance)
        last = self.guided_at
        if last is not None and k == last[1] and abs(a - last[0]) < GUIDE_EVENT_STEP:
            return None
        self.guided_at = (a, k)
        where = "between indices" if k is None else f"index {k}"
        return f"{TABLE}: guided to {np.degrees(a):.1f} deg ({where})"

    # ------------------------------------------------------------ persistence
    def to_state(self) -> dict[str, Any]:
        """``{"angle", "plungers_engaged"}`` (:meth:`sim.cell.SimCell.sim_state`)."""
        return {"angle": self.angle(), "plungers_engaged": self.engaged}

    def restore_state(self, state: dict[str, Any]) -> None:
        """Put the top into a :meth:`to_state` (KeyError, TypeError, ValueError when
        malformed)."""
        angle = float(state["angle"])
        self.set_angle(angle)
        self.hold = angle
        self.engaged = bool(state["plungers_engaged"])
