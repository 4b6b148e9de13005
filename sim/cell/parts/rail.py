"""The passive linear rail (thesis 2.1.4.1): the carriage joint, its brakes and end stops.

The carriage is the prismatic joint ``rail_carriage`` of the robot's own multibody
(:mod:`sim.cell.scene`), so pushing against the fixed rail anchor with the brakes released
moves the robot's base. Engaged brakes hold the carriage at :attr:`RailModel.hold` with a
position motor capped at ``rail.brake_force`` (a stronger push slips and is caught as a drag);
released brakes leave only friction (a velocity motor with target 0 capped at
``rail.friction``).

Hand guiding (thesis 3.2), latched onto the anchor with the brakes released: the flange is held
by the anchor and the operator pushes the arm, so the carriage slides. A Cartesian nudge's
translation along the rail axis (world) moves the carriage by that amount in that direction
("+x" on the keys moves the robot along +x when the rail runs along x); the other components
are resisted by the rail and ignored. A nudge that would take the carriage out of the usable
travel ``[TRAVEL_CLEARANCE, length - TRAVEL_CLEARANCE]`` is refused (rule 10).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from engine.interlocks import RAIL, RAIL_ANCHOR, LimitMargin, PassivePart, rail_part
from sim.conventions import pose7_from_transform

from .base import BrakedPart, GuideStep, StepInfo, Stop
from .joint import HeldJoint
from .latch import Latch

FloatArray = NDArray[np.float64]

#: Deviation of the braked carriage from its held position that counts as a drag [m].
DRAG_POSITION = 1e-3
#: Distance from a hard rail end at which a push counts as hitting the end stop [m].
END_STOP = 2e-3
#: Distance from the hard rail ends that the usable travel keeps (the range ``status()``
#: reports and guiding respects) [m].
TRAVEL_CLEARANCE = 0.01
#: Carriage travel between two "guided" device events [m].
GUIDE_EVENT_STEP = 0.05


class RailModel(BrakedPart):
    """The rail carriage, moved through the fixed rail anchor.

    Parameters
    ----------
    client_id : int
        PyBullet client.
    body, joint : int
        The robot's body and its carriage joint.
    length : float
        Travel [0, length] [m].
    anchor2world : ndarray, shape (4, 4)
        The fixed anchor's coupling.
    axis : ndarray, shape (3,)
        Unit direction of increasing carriage position (world).
    brake_force, friction : float
        Holding force of the brakes and friction of the released carriage [N].
    position : float
        Initial carriage position [m] (held by the brakes).
    """

    kind = "rail_anchor"

    def __init__(self, client_id: int, body: int, joint: int, *, length: float,
                 anchor2world: FloatArray, axis: FloatArray, brake_force: float,
                 friction: float, position: float) -> None:
        super().__init__(RAIL_ANCHOR, RAIL)
        self._joint = HeldJoint(client_id, body, joint, hold_force=brake_force,
                                friction=friction)
        #: Holding force of the engaged brakes [N].
        self.brake_force = brake_force
        self.length = length
        self.anchor2world = anchor2world
        self._anchor_pose = pose7_from_transform(anchor2world)
        self.axis = np.asarray(axis, dtype=np.float64) / float(np.linalg.norm(axis))
        #: Usable travel [m] (module docstring).
        self.travel = (TRAVEL_CLEARANCE, length - TRAVEL_CLEARANCE)
        #: Carriage position of the last "guided" event [m] (None: none since the release).
        self.guided_at: float | None = None
        #: Where the engaged brakes hold the carriage [m].
        self.hold = position
        #: Carriage position measured after the last physics step [m].
        self.measured = position

    # ------------------------------------------------------------ the joint
    def position(self) -> float:
        """Carriage position along the rail [m]."""
        return self._joint.read()

    def set_position(self, position: float) -> None:
        """Teleport the carriage (kinematic)."""
        self._joint.teleport(position)

    def measure(self) -> None:
        """Read the carriage position into :attr:`measured`."""
        self.measured = self._joint.read()

    # ------------------------------------------------------------ the coupling
    def coupling2world(self) -> FloatArray:
        """(4, 4) pose of the rail anchor (fixed in the world)."""
        return self.anchor2world.copy()

    def coupling_pose(self) -> FloatArray:
        """Pose (7,) of the rail anchor."""
        return self._anchor_pose.copy()

    def passive_part(self) -> PassivePart:
        """The carriage brakes."""
        return rail_part(self.engaged)

    def attach(self, latch: Latch, target2world: FloatArray) -> None:
        """The anchor is fixed in the world: the tool frame is held there."""
        latch.fix(None, target2world)

    # ------------------------------------------------------------ brakes
    def engage(self) -> None:
        """Engage the brakes where the carriage is."""
        self.engaged = True
        self.hold = self.position()

    def release(self) -> None:
        """Release the brakes."""
        self.engaged = False
        self.guided_at = self.position()

    def configure_motor(self) -> None:
        """The brake motor (engaged) or the friction motor (released), module docstring."""
        self._joint.configure_motor(self.engaged, self.hold)

    def check_after_step(self, step: StepInfo) -> Stop | None:
        """Braked: dragged more than DRAG_POSITION from the held position; released and
        pushed: within END_STOP of a hard end."""
        x = self.measured
        if self.engaged:
            if abs(x - self.hold) > DRAG_POSITION:
                return Stop(f"rail carriage dragged {1000 * (x - self.hold):.1f} mm with its "
                            f"brakes engaged", RAIL)
        elif step.moving and (x < END_STOP or x > self.length - END_STOP):
            return Stop(f"rail end stop reached at {x:.3f} m (travel [0, {self.length}] m)",
                        RAIL, {"position": x})
        return None

    # ------------------------------------------------------------ guiding
    def guide_step(self, twist: FloatArray) -> GuideStep:
        """The carriage moves by the nudge's translation along the rail axis (module
        docstring); the limit is the usable travel (checked at the end: the path is a line)."""
        x0 = self.position()
        x1 = x0 + float(twist[:3] @ self.axis)
        lo, hi = self.travel
        bound = lo if x1 - lo < hi - x1 else hi
        limit = LimitMargin(f"the rail carriage (travel [{lo:.3f}, {hi:.3f}] m)",
                            min(x1 - lo, hi - x1), "m", x1, bound)

        def apply() -> None:
            self._joint.teleport(x1)
            self.measured = x1

        def undo() -> None:
            self._joint.teleport(x0)
            self.measured = x0

        return GuideStep(limit, apply, undo)

    def guided_event(self) -> str | None:
        """``"rail: guided to 0.312 m"`` every GUIDE_EVENT_STEP of travel."""
        x = self.measured
        if self.guided_at is not None and abs(x - self.guided_at) < GUIDE_EVENT_STEP:
            return None
        self.guided_at = x
        return f"{RAIL}: guided to {x:.3f} m"

    # ------------------------------------------------------------ persistence
    def to_state(self) -> dict[str, Any]:
        """``{"position", "brakes_engaged"}`` (:meth:`sim.cell.SimCell.sim_state`)."""
        return {"position": self.position(), "brakes_engaged": self.engaged}

    def restore_state(self, state: dict[str, Any]) -> None:
        """Put the carriage into a :meth:`to_state` (KeyError, TypeError, ValueError when
        malformed)."""
        position = float(state["position"])
        self.set_position(position)
        self.hold = position
        self.engaged = bool(state["brakes_engaged"])
