"""What every part of the simulated cell answers: the couplable-part interface.

A **part** is a component the tool changer can latch onto (:class:`Part`): the rail anchor,
the table handle, a hexapod's top plate, a tool, a trolley's calibration coupling. Each part
model owns its state and its PyBullet constraints and motors, and answers the same questions:

* where its coupling is now (:meth:`Part.coupling2world`, :meth:`Part.coupling_pose`);
* whether it can move (:attr:`Part.fixed`: braked, plunged or fixed in the cell; the drag
  check reads it every physics step) and whether latching onto it means full dynamics
  (:attr:`Part.free`: a passive part with its brakes released);
* what the interlocks see latched (:meth:`Part.attachment`, :mod:`engine.interlocks`);
* what latching and unlatching do to it (:meth:`Part.attach`, :meth:`Part.detach`: a fixed
  constraint to the tool frame, or a tool mounted on the flange).

A **braked part** (:class:`BrakedPart`: rail, table, hexapod) is a passive part the robot moves
through its coupling; it also engages and releases its brakes (plungers), puts itself in the
safe state after a stop (:meth:`BrakedPart.engage_safe`) and checks itself after every physics
step (:meth:`BrakedPart.check_after_step`, returning a :class:`Stop` when a limit is crossed;
the stepper turns it into a protective stop). The checks take a :class:`StepInfo` that the
stepper reuses from step to step, so a step that passes allocates nothing here.

A braked part with its brakes released is also **hand guided** (thesis 3.2: latched onto the
coupling, brakes released, the operator guides the part in gravity compensation): each part
says what a Cartesian nudge of the flange does to it (:meth:`BrakedPart.guide_step`, a
:class:`GuideStep` not yet applied: the part's new state, the worst limit slack along the
nudge for :func:`engine.interlocks.check_guided_nudge`, and how to apply and undo it). The
rail moves its carriage by the nudge's component along the rail axis, the table turns by the
nudge's tangential component over the handle radius, a hexapod's top plate follows the flange
(the semantics are in each part's :meth:`~BrakedPart.guide_step`); the arm is then re-solved
onto the part's coupling (:mod:`sim.cell.devices.guiding`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from engine.interlocks import Attachment, LimitMargin, Offset, PassivePart
from engine.ports import Component, ComponentKind

if TYPE_CHECKING:
    from ..recording import Telemetry
    from .latch import Latch

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Stop:
    """A limit a part crossed during a physics step: why, which device, event data."""

    reason: str
    device: str
    data: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class GuideStep:
    """What one hand-guiding nudge would do to a released part (computed, not yet applied).

    Attributes
    ----------
    limit : LimitMargin or None
        The worst slack to the part's limits along the nudge (None: the part has no limits
        a nudge can reach, the table).
    apply : callable
        Put the part where the nudge takes it (kinematic; the arm is re-solved after).
    undo : callable
        Put the part back where it was (the arm could not follow).
    """

    limit: LimitMargin | None
    apply: Callable[[], None]
    undo: Callable[[], None]


@dataclass(slots=True)
class StepInfo:
    """What a part's per-step check needs to know of the step (one instance, updated in place
    by the stepper).

    Attributes
    ----------
    time : float
        Cell time after the step [s].
    n_steps : int
        Physics steps taken so far (for decimated telemetry).
    moving : bool
        An arm motion was running during the step.
    telemetry : Telemetry or None
        The recording in progress.
    """

    time: float = 0.0
    n_steps: int = 0
    moving: bool = False
    telemetry: Telemetry | None = None


class Part(ABC):
    """A component the tool changer can latch onto (module docstring).

    Parameters
    ----------
    name : str
        The component's name (its coupling's name in :meth:`engine.ports.Cell.components`).
    """

    #: The component kind reported by :meth:`engine.ports.Cell.components`.
    kind: ClassVar[ComponentKind]

    def __init__(self, name: str) -> None:
        self.name = name

    @property
    def fixed(self) -> bool:
        """True when the part cannot move now (the arm would drag it)."""
        return False

    @property
    def free(self) -> bool:
        """True when the part is passive and free: latched onto, the cell steps dynamics."""
        return False

    @property
    def available(self) -> bool:
        """True when the tool changer can latch onto it now."""
        return True

    @abstractmethod
    def coupling2world(self) -> FloatArray:
        """(4, 4) world pose of the coupling now."""

    @abstractmethod
    def coupling_pose(self) -> FloatArray:
        """World pose (7,) ``[x, y, z, qw, qx, qy, qz]`` of the coupling now."""

    def component(self) -> Component:
        """The part as :meth:`engine.ports.Cell.components` lists it."""
        return Component(self.name, self.kind, self.coupling_pose())

    @abstractmethod
    def attachment(self) -> Attachment:
        """The part as the interlocks see it latched (:mod:`engine.interlocks`)."""

    @abstractmethod
    def attach(self, latch: Latch, target2world: FloatArray) -> None:
        """The latch closed on this part, the tool frame at ``target2world`` (4, 4)."""

    def detach(self, latch: Latch) -> None:
        """The latch opened: the constraint to the tool frame goes."""
        latch.unfix()

    def dock_offset(self, tolerance: tuple[float, float]) -> Offset | None:
        """How far the part is from where it may be unlatched (a tool: its rack slot); None
        when it may be unlatched anywhere its brakes allow."""
        return None


class BrakedPart(Part):
    """A passive part moved by the robot through its coupling, held by brakes or plungers.

    Parameters
    ----------
    name : str
        The coupling's name.
    device : str
        The device owning the brakes (``"rail"``, ``"table"``, the hexapod's name).
    """

    def __init__(self, name: str, device: str) -> None:
        super().__init__(name)
        self.device = device
        #: Brakes (plungers) engaged: the part is held where it is.
        self.engaged = True

    @property
    def fixed(self) -> bool:
        """True while the brakes are engaged."""
        return self.engaged

    @property
    def free(self) -> bool:
        """True while the brakes are released."""
        return not self.engaged

    @abstractmethod
    def passive_part(self) -> PassivePart:
        """The brakes as the interlocks see them (:class:`engine.interlocks.PassivePart`)."""

    def attachment(self) -> Attachment:
        """Latched onto a passive part (with its brakes)."""
        return Attachment.passive(self.passive_part())

    @abstractmethod
    def engage(self) -> None:
        """Engage the brakes (plungers) where the part is."""

    @abstractmethod
    def release(self) -> None:
        """Release the brakes (plungers): the part moves only when the arm moves it."""

    def engage_safe(self) -> None:
        """Safe state after a stop: engage the brakes if they are released and can engage."""
        if not self.engaged:
            self.engage()

    def configure_motor(self) -> None:
        """Set the part's joint motor from the brake state (before dynamic steps)."""

    def measure(self) -> None:
        """Read the part's joint after a physics step (telemetry and the check read it)."""

    @abstractmethod
    def check_after_step(self, step: StepInfo) -> Stop | None:
        """The part's limits after one physics step; a :class:`Stop` when one is crossed."""

    @abstractmethod
    def guide_step(self, twist: FloatArray) -> GuideStep:
        """What the Cartesian nudge ``twist`` (6,) ``[dx, dy, dz, rx, ry, rz]`` (world, m and
        rad) of the latched flange does to the released part (module docstring)."""

    @abstractmethod
    def guided_event(self) -> str | None:
        """The device event message after a guided nudge, or None: at most one event per
        noticeable change (each part's own step), not one per nudge."""
