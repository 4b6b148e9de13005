"""The interlocks every cell implementation enforces, written once (thesis 2.1.4, 3.2).

The scripted fake cell (:mod:`engine.fake`), the simulated cell (:mod:`sim.cell`) and a
hardware adapter call these checks before an action and go ahead only when the check returns.
A check that refuses raises :class:`~engine.errors.InterlockError` with one operator message
per rule (what was expected, what is the case, what to do) and the refusing device; nothing
has happened then, so the cell is as safe as it was. The adapter records the refusal as a
device event and re-raises it; the checks themselves record nothing and change nothing.

The checks are pure functions of the port state dataclasses (:class:`~engine.ports.ArmState`,
:class:`~engine.ports.ToolChangerState`, :class:`~engine.ports.TableState`,
:class:`~engine.ports.GripperState`) and of the few facts an adapter measures that the ports
do not carry: what the tool changer is latched onto (:class:`Attachment`, with the brakes of a
passive part as a :class:`PassivePart`) and how far a frame is from where an action needs it
(:class:`Offset`: a tool from its rack slot, the gripper from the fingertip station). They run
once per action, never per physics step.

Rules (numbered as in :mod:`engine.ports`)
------------------------------------------
1. Brakes (hexapods, rail) and plungers (table) release only while the tool changer is latched
   onto that part's coupling, the arm holds still and no protective stop is active
   (:func:`check_release`).
2. A passive part is unlatched only while its brakes or plungers are engaged
   (:func:`check_unlock`).
3. A tool is unlocked only while it is docked in its rack slot (:func:`check_unlock`).
4. The latch changes (lock, unlock) only with air on and while the arm holds still
   (:func:`check_latch_change`, :func:`check_unlock`).
5. Guiding is accepted only in gravity compensation and without a protective stop
   (:func:`check_guide`).
6. No motion drags a part that cannot move: latched onto a braked, plunged or fixed part, the
   arm refuses every motion and every guiding nudge (:func:`check_motion`,
   :func:`check_guide`); a motion also needs no protective stop, no other motion running and
   gravity compensation off, and gravity compensation switches only while the arm holds still
   (:func:`check_gravity_compensation_switch`).
7. Limits reached *during* a motion (torque, velocity, hexapod legs and joints, rail end
   stops, a braked part dragged) are protective stops, detected by the adapter's mechanics
   while time passes; no pre-check can express them.
8. Plungers engage only at an index angle (:func:`check_engage_plungers`;
   :func:`index_at` says which index an angle is at).
9. Tools (gripper, screwdriver) act only while mounted on the tool changer and not busy with
   another action (:func:`check_tool_usable`); fingertips are exchanged only at the fingertip
   station with an empty gripper (:func:`check_fingertip_exchange`).
10. A guided passive part stays within its limits along the whole nudge: latched onto a part
    with its brakes (plungers) released, a hand-guiding nudge moves the part (the rail
    carriage, the table top, a hexapod's top plate) and is refused, before anything moves,
    when the part's path leaves a limit anywhere along it (rail travel, hexapod leg lengths,
    joint angles, top rotation; :func:`check_guided_nudge`, with the worst
    :class:`LimitMargin` the adapter measured along the nudge). Such a part is guided by
    Cartesian nudges only: a joint nudge is refused (:func:`check_joint_guide`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Literal

import numpy as np

from .errors import InterlockError
from .events import Level
from .ports import ArmState, GripperState, TableState, ToolChangerState

#: Device names the messages and events use (the ports' own device names).
ARM, CHANGER, RAIL, TABLE = "arm", "tool_changer", "rail", "table"
#: Couplings of the rail and the table (a hexapod's coupling is named after the hexapod).
RAIL_ANCHOR, TABLE_HANDLE = "rail_anchor", "table_handle"

AttachmentKind = Literal["nothing", "tool", "passive", "fixed"]
LatchAction = Literal["lock", "unlock"]


@dataclass(frozen=True)
class PassivePart:
    """A passive part the robot moves through its coupling, and whether it is held.

    Attributes
    ----------
    device : str
        Device owning the brakes: ``"rail"``, ``"table"`` or a hexapod's name.
    coupling : str
        Component the tool changer latches onto to move the part.
    engaged : bool
        Brakes (plungers) engaged: the part cannot move.
    holding : str
        What holds it, plural, for the messages: ``"carriage brakes"``, ``"index plungers"``
        or ``"leg brakes"``.
    """

    device: str
    coupling: str
    engaged: bool
    holding: str


def rail_part(engaged: bool) -> PassivePart:
    """The rail carriage, moved through the fixed rail anchor."""
    return PassivePart(RAIL, RAIL_ANCHOR, bool(engaged), "carriage brakes")


def table_part(engaged: bool) -> PassivePart:
    """The rotary table, turned through its handle."""
    return PassivePart(TABLE, TABLE_HANDLE, bool(engaged), "index plungers")


def hexapod_part(name: str, engaged: bool) -> PassivePart:
    """Hexapod ``name``'s top plate (its coupling carries the hexapod's name)."""
    return PassivePart(name, name, bool(engaged), "leg brakes")


@dataclass(frozen=True)
class Attachment:
    """What the tool changer is latched onto, as the adapter knows it.

    Attributes
    ----------
    name : str
        Attached component ("" when the latch is open or closed on nothing).
    kind : {"nothing", "tool", "passive", "fixed"}
        A tool (moves with the flange), a passive part (moves only with its brakes
        released), or a part fixed in the cell (a trolley, a fixture: never moves).
    part : PassivePart or None
        The passive part's brakes (kind ``"passive"`` only).
    """

    name: str = ""
    kind: AttachmentKind = "nothing"
    part: PassivePart | None = None

    def __post_init__(self) -> None:
        if (self.kind == "passive") != (self.part is not None):
            raise ValueError(f"Expected a PassivePart exactly for kind 'passive', got kind "
                             f"{self.kind!r} with part {self.part!r}")
        if (self.kind == "nothing") != (self.name == ""):
            raise ValueError(f"Expected a name exactly when something is attached, got kind "
                             f"{self.kind!r} with name {self.name!r}")

    @classmethod
    def passive(cls, part: PassivePart) -> Attachment:
        """Latched onto a passive part's coupling."""
        return cls(part.coupling, "passive", part)

    @classmethod
    def tool(cls, name: str) -> Attachment:
        """A tool mounted on the tool changer."""
        return cls(name, "tool")

    @classmethod
    def fixed(cls, name: str) -> Attachment:
        """Latched onto a part fixed in the cell."""
        return cls(name, "fixed")

    @property
    def holds_still(self) -> bool:
        """True when the attached part cannot move (braked, plunged or fixed)."""
        return self.kind == "fixed" or (self.part is not None and self.part.engaged)

    @property
    def free_passive(self) -> bool:
        """True when latched onto a passive part whose brakes are released."""
        return self.part is not None and not self.part.engaged


@dataclass(frozen=True)
class Offset:
    """How far a frame is from where an action needs it.

    Attributes
    ----------
    target : str
        Name of the place (a rack slot, ``"fingertip_station"``).
    distance : float
        Position error [m].
    angle : float
        Orientation error [rad].
    tolerance : (float, float)
        Largest accepted distance [m] and angle [rad].
    """

    target: str
    distance: float
    angle: float
    tolerance: tuple[float, float]

    @property
    def within(self) -> bool:
        """True when both errors are within the tolerance."""
        return self.distance <= self.tolerance[0] and self.angle <= self.tolerance[1]

    def describe(self) -> str:
        """``"12.0 mm, 1.5 deg from T (tolerance 5.0 mm, 2.9 deg)"``."""
        return (f"{self.distance * 1e3:.1f} mm, {np.degrees(self.angle):.1f} deg from "
                f"{self.target} (tolerance {self.tolerance[0] * 1e3:.1f} mm, "
                f"{np.degrees(self.tolerance[1]):.1f} deg)")


# --- helpers ---------------------------------------------------------------------------------

def _changer_case(changer: ToolChangerState, subject: str = "it") -> str:
    """What the tool changer holds, as a clause: ``"it is open"``."""
    if not changer.locked:
        return f"{subject} is open"
    if not changer.attached:
        return f"{subject} is closed with nothing attached"
    return f"{subject} is latched onto {changer.attached}"


def _still_case(arm: ArmState) -> str:
    """"" when the arm holds still without a protective stop, else why not (a clause)."""
    if arm.moving:
        return "the arm moves; wait for the motion to end or stop the arm first"
    if arm.protective_stop:
        return (f"a protective stop is active ({arm.protective_stop}); remove its cause and "
                f"reset the protective stop first")
    return ""


def _drag(attachment: Attachment, doing: str) -> str:
    """The rule-6 clause: the attached part cannot move and ``doing`` would drag it."""
    if attachment.part is not None:
        return (f"the tool changer is latched onto {attachment.name}, whose "
                f"{attachment.part.holding} are engaged, and {doing} would drag it; release "
                f"the {attachment.part.holding} or unlatch first")
    return (f"the tool changer is latched onto {attachment.name}, which is fixed in the cell, "
            f"and {doing} would drag it; unlatch first")


def nearest_index(angle: float, index_angles: Sequence[float]) -> tuple[int, float]:
    """Index nearest to a table angle and the wrapped distance to it.

    Parameters
    ----------
    angle : float
        Table angle [rad].
    index_angles : sequence of float, length n_indices >= 1
        Index angles [rad].

    Returns
    -------
    k : int
        Nearest index.
    distance : float
        ``|wrap(angle - index_angles[k])|`` [rad], in [0, pi].
    """
    d = np.abs(np.angle(np.exp(1j * (float(angle) - np.asarray(index_angles, dtype=float)))))
    k = int(np.argmin(d))
    return k, float(d[k])


def index_at(angle: float, index_angles: Sequence[float], tolerance: float) -> int | None:
    """The index a table angle [rad] is at (within ``tolerance`` [rad]), None between."""
    k, d = nearest_index(angle, index_angles)
    return k if d <= tolerance else None


# --- the checks ------------------------------------------------------------------------------

def check_release(part: PassivePart, changer: ToolChangerState, arm: ArmState) -> None:
    """Rule 1: release brakes or retract plungers only while latched onto that part's
    coupling, with the arm still and no protective stop.

    Raises
    ------
    InterlockError
        ``device`` is ``part.device``.
    """
    refused = f"{part.device}: the {part.holding} stay engaged"
    if not (changer.locked and changer.attached == part.coupling):
        raise InterlockError(f"{refused}: they release only while the tool changer is latched "
                             f"onto {part.coupling}, and {_changer_case(changer)}; latch onto "
                             f"{part.coupling} first", device=part.device)
    case = _still_case(arm)
    if case:
        raise InterlockError(f"{refused}: they release only while the arm holds still "
                             f"without a protective stop, and {case}", device=part.device)


def check_engage_plungers(table: TableState, index_angles: Sequence[float]) -> None:
    """Rule 8: the plungers engage only at an index (``table.index`` not None).

    Parameters
    ----------
    table : TableState
    index_angles : sequence of float
        The table's index angles [rad] (for the message).
    """
    if table.index is None:
        listed = ", ".join(f"{np.degrees(a):.1f}" for a in index_angles)
        raise InterlockError(f"{TABLE}: the index plungers stay retracted: they engage only at "
                             f"an index ({listed} deg), and the table is at "
                             f"{np.degrees(table.angle):.1f} deg, between indices; turn it "
                             f"onto an index first", device=TABLE)


def check_latch_change(action: LatchAction, changer: ToolChangerState, arm: ArmState) -> None:
    """Rule 4: the latch closes or opens only with air on and while the arm holds still."""
    if not changer.air:
        raise InterlockError(f"{CHANGER}: cannot {action}: the latch changes only with "
                             f"compressed air, and the air is off; switch the air on (wrist "
                             f"button B) first", device=CHANGER)
    if arm.moving:
        raise InterlockError(f"{CHANGER}: cannot {action}: the latch changes only while the "
                             f"arm holds still, and it moves; wait for the motion to end or "
                             f"stop the arm first", device=CHANGER)


def check_unlock(changer: ToolChangerState, arm: ArmState, attachment: Attachment,
                 dock: Offset | None = None) -> None:
    """Rules 4, 3 and 2: open the latch only with air and the arm still, a tool only while
    docked in its rack slot, a passive part only while its brakes or plungers are engaged.

    Parameters
    ----------
    changer : ToolChangerState
    arm : ArmState
    attachment : Attachment
        What the latch holds.
    dock : Offset, optional
        The mounted tool's offset from its rack slot; required when ``attachment`` is a tool.

    Raises
    ------
    InterlockError
        When a rule refuses (``device`` ``"tool_changer"``).
    ValueError
        For a tool attachment without ``dock`` (an adapter defect).
    """
    check_latch_change("unlock", changer, arm)
    if attachment.kind == "tool":
        if dock is None:
            raise ValueError(f"check_unlock: expected the dock offset of {attachment.name}, "
                             f"got None")
        if not dock.within:
            raise InterlockError(f"{CHANGER}: stays latched onto {attachment.name}: a tool is "
                                 f"unlocked only while docked in its rack slot, and it is "
                                 f"{dock.describe()}; place it in {dock.target} first",
                                 device=CHANGER)
    part = attachment.part
    if part is not None and not part.engaged:
        raise InterlockError(f"{CHANGER}: stays latched onto {attachment.name}: a passive part "
                             f"is unlatched only while its {part.holding} are engaged, and "
                             f"they are released (it would move freely); engage them first",
                             device=CHANGER)


def check_motion(action: str, arm: ArmState, attachment: Attachment) -> None:
    """Rule 6 and the arm's own conditions: a motion starts only without a protective stop,
    with no other motion running, out of gravity compensation, and not latched onto a part
    that cannot move.

    Parameters
    ----------
    action : str
        What is refused, e.g. ``"follow a joint trajectory"``.
    arm : ArmState
    attachment : Attachment
    """
    refused = f"{ARM}: cannot {action}"
    if arm.protective_stop:
        raise InterlockError(f"{refused}: a protective stop is active ({arm.protective_stop});"
                             f" remove its cause and reset the protective stop first",
                             device=ARM)
    if arm.moving:
        raise InterlockError(f"{refused}: a motion is already running; wait for it to end or "
                             f"stop it first", device=ARM)
    if arm.gravity_compensation:
        raise InterlockError(f"{refused} in gravity compensation (hand guiding); switch it "
                             f"off (wrist switch 1) first", device=ARM)
    if attachment.holds_still:
        raise InterlockError(f"{refused}: {_drag(attachment, 'the motion')}", device=ARM)


def check_gravity_compensation_switch(arm: ArmState) -> None:
    """Gravity compensation switches (either way) only while the arm holds still."""
    if arm.moving:
        raise InterlockError(f"{ARM}: cannot switch gravity compensation: the mode changes "
                             f"only while the arm holds still, and it moves; wait for the "
                             f"motion to end or stop the arm first", device=ARM)


def check_guide(arm: ArmState, attachment: Attachment) -> None:
    """Rules 5 and 6: guiding only in gravity compensation, without a protective stop, and
    not latched onto a part that cannot move."""
    refused = f"{ARM}: cannot guide"
    if not arm.gravity_compensation:
        raise InterlockError(f"{refused}: guiding is accepted only in gravity compensation, "
                             f"and it is off; switch hand guiding on (wrist switch 1) first",
                             device=ARM)
    if arm.protective_stop:
        raise InterlockError(f"{refused}: a protective stop is active ({arm.protective_stop});"
                             f" remove its cause and reset the protective stop first",
                             device=ARM)
    if attachment.holds_still:
        raise InterlockError(f"{refused}: {_drag(attachment, 'guiding')}", device=ARM)


def check_tool_usable(tool: str, action: str, changer: ToolChangerState, busy: bool) -> None:
    """Rule 9: a tool acts only while mounted on the tool changer and not busy.

    Parameters
    ----------
    tool : str
        The tool's name (its device name), e.g. ``"gripper"``.
    action : str
        What is refused, e.g. ``"close"``.
    changer : ToolChangerState
    busy : bool
        The tool still runs an earlier action.
    """
    if not (changer.locked and changer.attached == tool):
        raise InterlockError(f"{tool}: cannot {action}: it works only while mounted on the "
                             f"tool changer, and {_changer_case(changer, 'the tool changer')}; "
                             f"pick it from its rack slot first", device=tool)
    if busy:
        raise InterlockError(f"{tool}: cannot {action}: it is still busy with its last "
                             f"action; wait for it to end first", device=tool)


def check_fingertip_exchange(gripper: str, state: GripperState, station: Offset) -> None:
    """Rule 9: fingertips are exchanged only at the fingertip station, with nothing held.

    Parameters
    ----------
    gripper : str
        The gripper's name (its device name).
    state : GripperState
    station : Offset
        The gripper's offset from the fingertip station.
    """
    refused = f"{gripper}: cannot exchange fingertips"
    if not station.within:
        raise InterlockError(f"{refused}: the gripper must be at the fingertip station, and "
                             f"it is {station.describe()}; move it there first",
                             device=gripper)
    if state.holding:
        raise InterlockError(f"{refused}: the gripper must be empty, and it holds "
                             f"{state.holding}; put it down first", device=gripper)


@contextmanager
def recorded_refusals(emit: Callable[[str, str, str, Level], None]) -> Iterator[None]:
    """Record an interlock refusal raised inside the block as a device event, then re-raise.

    Every adapter records its refusals the same way, so an operator sees them in the device
    journal whichever cell refused: ``emit(device, "interlock", message, "warning")``.

    >>> with recorded_refusals(world.emit):                    # doctest: +SKIP
    ...     check_release(...)
    """
    try:
        yield
    except InterlockError as err:
        emit(err.device, "interlock", str(err), "warning")
        raise


#: Identical refusals closer together than this [s of cell time] are counted, not recorded
#: one by one (:class:`RefusalTally`).
REFUSAL_WINDOW = 2.0


#: ``emit(device, kind, message, level, **data)``: records one device event (the adapters'
#: ``emit``; its parameters are positional in one and keywords in the other).
EventSink = Callable[..., None]


@dataclass
class RefusalTally:
    """Repeated identical refusals as few device events (a client that keeps sending a refused
    guiding nudge must not flood the event log).

    The first refusal of a run is recorded as :func:`recorded_refusals` records it. Refusals
    with the same device and key (the limit named, e.g. ``"H1 leg 3 leg_max"``) that follow
    within :attr:`window` of the previous one are counted; at most once per window (and when
    a run ends: another refusal, a nudge that passes, :meth:`flush`) the count becomes one
    event ``"<message> (refused ×N)"`` with ``data["count"] = N``. Every refusal still raises
    its :class:`~engine.errors.InterlockError`: the operator sees each one in the reply.

    The adapter keeps one tally per cell and passes its clock's time.
    """

    window: float = REFUSAL_WINDOW
    key: tuple[str, str] | None = None
    message: str = ""
    last: float = float("-inf")
    reported: float = float("-inf")
    count: int = 0

    def refused(self, emit: EventSink, now: float, err: InterlockError, key: str) -> None:
        """Record (or count) the refusal ``err`` at cell time ``now`` [s]."""
        same = (err.device, key) == self.key and now - self.last < self.window
        if not same:
            self.flush(emit)
            self.key, self.reported = (err.device, key), now
            emit(err.device, "interlock", str(err), "warning")
        else:
            self.count += 1
            self.message = str(err)
            if now - self.reported >= self.window:
                self.flush(emit)
                self.reported = now
        self.last = now

    def flush(self, emit: EventSink) -> None:
        """Record the refusals counted since the last event as one event (nothing when none
        was counted)."""
        if self.count and self.key is not None:
            emit(self.key[0], "interlock", f"{self.message} (refused \u00d7{self.count})",
                 "warning", count=self.count)
        self.count = 0


@contextmanager
def tallied_refusals(tally: RefusalTally, emit: EventSink, now: float, key: str
                     ) -> Iterator[None]:
    """Like :func:`recorded_refusals`, but a refusal goes through ``tally``
    (:meth:`RefusalTally.refused`); the block passing ends a run of refusals
    (:meth:`RefusalTally.flush`)."""
    try:
        yield
    except InterlockError as err:
        tally.refused(emit, now, err, key)
        raise
    tally.flush(emit)


# --- rule 10: guiding a released passive part ---------------------------------------------

@dataclass(frozen=True)
class LimitMargin:
    """The worst slack of a guided passive part to its limits along a nudge (rule 10).

    Measured by the adapter, densely along the part's path from its pose now to the pose the
    nudge would give it (the smallest slack over every sample and every limit), or bounded
    from below when the nudge cannot come near any limit.

    Attributes
    ----------
    limit : str
        The limit with the smallest slack, as the operator reads it: ``"H1 leg 3 leg_max"``,
        ``"H1 top plate top_rotation"``, ``"the rail carriage (travel [0.010, 0.990] m)"``.
    margin : float
        Slack, >= 0 inside the limit, negative beyond it [m or rad].
    unit : {"m", "rad"}
        Unit of ``margin``, ``value`` and ``bound`` (rad are printed in deg).
    value : float or None
        Where the part reaches at the worst sample (a leg length, an angle, a carriage
        position); None when the adapter only bounded the slack (far from every limit).
    bound : float or None
        The limit's bound there; None with ``value``.
    """

    limit: str
    margin: float
    unit: Literal["m", "rad"]
    value: float | None = None
    bound: float | None = None

    @property
    def within(self) -> bool:
        """True when the slack is not negative."""
        return self.margin >= 0.0

    def describe(self) -> str:
        """``"H1 leg 3 leg_max would reach 0.3312 m, beyond 0.3200 m by 11.2 mm"`` (beyond),
        ``"H1 leg 3 leg_max keeps 4.0 mm"`` (within)."""
        if self.unit == "rad":
            def amount(x: float) -> str:
                return f"{np.degrees(x):.2f} deg"

            def at(x: float) -> str:
                return amount(x)
        else:
            def amount(x: float) -> str:
                return f"{x * 1e3:.1f} mm"

            def at(x: float) -> str:
                return f"{x:.4f} m"
        if self.within:
            return f"{self.limit} keeps {amount(self.margin)}"
        if self.value is None or self.bound is None:
            return f"{self.limit} would be passed by {amount(-self.margin)}"
        return (f"{self.limit} would reach {at(self.value)}, beyond {at(self.bound)} by "
                f"{amount(-self.margin)}")


def check_guided_nudge(part: PassivePart, worst: LimitMargin) -> None:
    """Rule 10: a guiding nudge that moves a released passive part is accepted only when the
    part stays within its limits along the whole nudge.

    Parameters
    ----------
    part : PassivePart
        The part latched onto (its brakes released).
    worst : LimitMargin
        The smallest slack the adapter measured along the nudge.

    Raises
    ------
    InterlockError
        ``device`` is ``part.device``; nothing moved.
    """
    if not worst.within:
        raise InterlockError(f"{part.device}: the guiding nudge is refused: a guided part "
                             f"stays within its limits along the whole nudge, and "
                             f"{worst.describe()}; nothing moved: guide it back from that limit "
                             f"first",
                             device=part.device)


def check_joint_guide(attachment: Attachment) -> None:
    """Rule 10: latched onto a passive part with its brakes released, the part is guided by
    Cartesian nudges only (the part follows the flange; a joint nudge would pull the flange
    off the coupling)."""
    part = attachment.part
    if part is not None and not part.engaged:
        raise InterlockError(f"{ARM}: cannot guide the joints: latched onto {attachment.name} "
                             f"with its {part.holding} released, the part is guided by "
                             f"Cartesian nudges only, and a joint nudge came; switch guiding to "
                             f"Cartesian nudges (Teach screen: key g) first", device=ARM)
