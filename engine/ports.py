"""Device interfaces (ports) of the cell: the only way the engine talks to hardware.

A real-robot adapter and the simulation (:mod:`sim`) implement the same protocols, and so does
the scripted fake cell the engine ships for tests (:mod:`engine.fake`). One test suite runs
against every implementation.

Conventions
-----------
* Poses are 7-vectors ``[x, y, z, qw, qx, qy, qz]`` in the cell's world frame [m], unless a
  name says otherwise; joint values in rad, rad/s, N m.
* **Time comes from the cell's** :class:`Clock`. Device actions that take time return a
  :class:`Motion` at once and progress while time passes: on hardware the wall clock runs by
  itself; in the simulation ``clock.sleep(dt)`` advances the physics by ``dt``. Code that waits
  must therefore wait through the clock (see :func:`wait`), never with ``time.sleep``.
* **Refusals are exceptions** from :mod:`engine.errors`: :class:`~engine.errors.InterlockError`
  when a safety rule forbids the action (nothing happened), :class:`~engine.errors.DeviceFault`
  when a device failed, :class:`~engine.errors.ProtectiveStop` when a limit was reached during a
  motion. A refused or failed action leaves the cell safe: brakes and plungers engaged, the arm
  holding still.

Interlocks every implementation enforces
----------------------------------------
Written once, as pure checks over the port states, in :mod:`engine.interlocks`; every
implementation calls them before an action (and records a refusal as a device event):

1. Brakes (hexapods, rail) and plungers (table) release only while the tool changer is locked
   onto that part's coupling, the arm holds still and no protective stop is active.
2. A passive part is unlatched (tool changer unlocked) only while its brakes or plungers are
   engaged.
3. A tool is unlocked only while it is docked in its rack slot.
4. The tool changer changes state (lock/unlock) only with air on and the arm still.
5. Guiding is accepted only in gravity compensation.
6. No motion may drag a braked part: while latched onto a braked, plunged or fixed part the
   arm refuses to move or be guided (it may only unlatch).
7. Torque, velocity or hexapod leg/joint limits reached during a motion -> protective stop.
8. Plungers engage only at an index angle.
9. Tools act only while mounted on the tool changer.
10. Latched onto a part with its brakes (plungers) released, a hand-guiding (Cartesian) nudge
    moves the part, and is refused before anything moves when the part would leave a limit
    anywhere along it (rail travel, hexapod legs, joints and top rotation); joint nudges are
    refused then (thesis 3.2, teaching reconfiguration by guidance).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any, Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import BadInput, DeviceError
from .events import DeviceEvent, WristEvent, WristInput

if TYPE_CHECKING:       # annotations only: the ports need no scipy to be imported
    from skills import DMP, CartesianDMP

FloatArray = NDArray[np.float64]


class MotionStatus(StrEnum):
    """State of a device action that takes time."""

    RUNNING = "running"
    SUCCEEDED = "succeeded"
    STOPPED = "stopped"      # cancelled or preempted; the device holds still
    FAILED = "failed"        # see Motion.error


@runtime_checkable
class Motion(Protocol):
    """Handle of an action in progress (an arm motion, a gripper close, a screw program)."""

    @property
    def status(self) -> MotionStatus:
        """Current state; RUNNING until it ends."""
        ...

    @property
    def error(self) -> DeviceError | None:
        """Why it FAILED (None otherwise)."""
        ...

    @property
    def progress(self) -> float:
        """Fraction done in [0, 1]."""
        ...

    def cancel(self) -> None:
        """Stop the action as soon as safely possible; status becomes STOPPED."""
        ...


class Clock(Protocol):
    """The cell's time. Simulated clocks advance the physics when slept on."""

    def now(self) -> float:
        """Current time [s]."""
        ...

    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` of cell time pass."""
        ...


def wait(motion: Motion, clock: Clock, timeout: float, tick: float = 0.01,
         on_tick: Callable[[], None] | None = None) -> MotionStatus:
    """Let time pass until ``motion`` ends or ``timeout`` [s] of cell time elapsed.

    ``on_tick`` (if given) is called after every tick, e.g. to record a margin while a part is
    carried. Returns the final status; a motion still running at the timeout is cancelled and
    reported as STOPPED. Raises nothing: inspect ``motion.error`` for FAILED.
    """
    end = clock.now() + timeout
    while motion.status is MotionStatus.RUNNING:
        if clock.now() >= end:
            motion.cancel()
            break
        clock.sleep(tick)
        if on_tick is not None:
            on_tick()
    return motion.status


# --- Arm ------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ArmState:
    """Snapshot of the arm.

    Attributes
    ----------
    q, qd, tau : ndarray, shape (n_joints,)
        Joint positions [rad], velocities [rad/s], measured torques [N m].
    tool_pose : ndarray, shape (7,)
        Pose of the tool-changer flange in the world frame.
    gravity_compensation : bool
        True while the arm is in hand-guiding (gravity compensation) mode.
    moving : bool
        True while a motion runs.
    protective_stop : str
        Reason of an active protective stop, "" when none.
    """

    q: FloatArray
    qd: FloatArray
    tau: FloatArray
    tool_pose: FloatArray
    gravity_compensation: bool = False
    moving: bool = False
    protective_stop: str = ""


class Arm(Protocol):
    """The manipulator (a 7-DoF Franka Panda in the thesis cell)."""

    joint_names: tuple[str, ...]

    def state(self) -> ArmState:
        """Current joint state and flange pose."""
        ...

    def follow_joint_trajectory(self, t: ArrayLike, q: ArrayLike) -> Motion:
        """Track joint positions ``q`` (K, n_joints) at times ``t`` (K,) [s] from now.

        ``q[0]`` must match the current configuration (within 1e-3 rad) and every sample must be
        within the joint position and velocity limits; otherwise a
        :class:`~engine.errors.DeviceError` is raised before anything moves.
        """
        ...

    def follow_cartesian_trajectory(self, t: ArrayLike, poses: ArrayLike) -> Motion:
        """Track flange poses (K, 7) at times ``t`` (K,); the first must match the current pose.

        The poses are read relative to the robot base *as it stands when the motion starts*
        (in world coordinates while the base does not move). Latched to the fixed rail anchor
        with the rail brakes released, commanding the flange by ``-d`` along the rail therefore
        slides the base by ``+d`` while the flange stays on the anchor (thesis 3.2, step 4).
        """
        ...

    def play(self, primitive: DMP | CartesianDMP, dt: float = 0.001) -> Motion:
        """Execute a joint-space DMP or a Cartesian DMP in closed loop from the current state."""
        ...

    def set_gravity_compensation(self, on: bool) -> None:
        """Enter or leave hand-guiding mode (wrist switch 1). Refused while moving."""
        ...

    def guide_joint(self, dq: ArrayLike) -> None:
        """Nudge the joints by ``dq`` (n_joints,) [rad] as the operator's hand would.

        Accepted only in gravity compensation (:class:`~engine.errors.InterlockError`
        otherwise); the nudge must respect joint limits.
        """
        ...

    def guide_cartesian(self, twist: ArrayLike) -> None:
        """Nudge the flange by ``[dx, dy, dz, rx, ry, rz]`` (world frame, m and rad).

        Accepted only in gravity compensation.
        """
        ...

    def stop(self) -> None:
        """Stop any motion now and hold position."""
        ...

    def reset_protective_stop(self) -> None:
        """Clear a protective stop after the cause was removed."""
        ...


# --- Tool changer and tools -----------------------------------------------------------------

@dataclass(frozen=True)
class ToolChangerState:
    """Tool changer on the flange.

    Attributes
    ----------
    locked : bool
        Latch closed.
    air : bool
        Compressed air on (needed to change the latch state).
    attached : str
        Name of the coupled tool or passive part ("" when nothing).
    """

    locked: bool
    air: bool
    attached: str = ""


class ToolChanger(Protocol):
    """Pneumatic tool changer: couples tools and passive parts to the flange."""

    def state(self) -> ToolChangerState:
        """Latch, air and what is attached."""
        ...

    def set_air(self, on: bool) -> None:
        """Switch the compressed air (wrist button B)."""
        ...

    def lock(self) -> None:
        """Close the latch; couples the part whose coupling is aligned within tolerance.

        Refused without air. Locking with nothing aligned closes the latch with nothing
        attached. Raises :class:`~engine.errors.DeviceFault` if the latch fails.
        """
        ...

    def unlock(self) -> None:
        """Open the latch. Refused without air, for a tool that is not docked in its rack slot,
        and for a passive part whose brakes or plungers are released."""
        ...


@dataclass(frozen=True)
class GripperState:
    """Parallel gripper.

    Attributes
    ----------
    width : float
        Finger opening [m].
    holding : str
        Name of the held part ("" when empty).
    fingertips : str
        Mounted fingertip set.
    """

    width: float
    holding: str = ""
    fingertips: str = ""


class Gripper(Protocol):
    """A gripper with exchangeable fingertips; usable only while mounted on the tool changer."""

    def state(self) -> GripperState:
        """Opening, held part and fingertips."""
        ...

    def open(self, width: float | None = None) -> Motion:
        """Open to ``width`` [m] (fully when None); releases a held part."""
        ...

    def close(self, force: float = 20.0) -> Motion:
        """Close with ``force`` [N]; FAILED with a fault when the part slips or nothing is held
        where a part was expected."""
        ...

    def exchange_fingertips(self, fingertips: str) -> Motion:
        """Swap the fingertip set at the fingertip station (the gripper must be at the station)."""
        ...


ScrewMode = Literal["torque", "angle"]


@dataclass(frozen=True)
class ScrewProgram:
    """A screwdriver program: fasten to a torque or to an angle.

    Attributes
    ----------
    mode : {"torque", "angle"}
    target : float
        Target torque [N m] or angle [rad].
    limit : float
        Angle limit [rad] for torque mode, torque limit [N m] for angle mode.
    speed : float
        Spindle speed [rad/s].
    """

    mode: ScrewMode
    target: float
    limit: float
    speed: float = 20.0


@dataclass(frozen=True)
class ScrewResult:
    """Outcome of one screw program: reached the target or not, with the final values."""

    ok: bool
    torque: float
    angle: float
    reason: str = ""


@dataclass(frozen=True)
class ScrewdriverState:
    """Screwdriver readings."""

    running: bool
    torque: float
    angle: float
    last_result: ScrewResult | None = None


class Screwdriver(Protocol):
    """An electric screwdriver tool; usable only while mounted on the tool changer."""

    def state(self) -> ScrewdriverState:
        """Running flag, torque [N m] and angle [rad]."""
        ...

    def run(self, program: ScrewProgram) -> Motion:
        """Run ``program``; the motion FAILS with a fault when the target is not reached."""
        ...


# --- Passive hardware -----------------------------------------------------------------------

@dataclass(frozen=True)
class HexapodState:
    """A passive hexapod fixture.

    Attributes
    ----------
    name : str
    brakes_engaged : bool
    top_pose : ndarray, shape (7,)
        Top-plate pose in the world frame.
    leg_lengths : ndarray, shape (6,)
        Current leg lengths [m].
    min_margin : float
        Smallest slack over all leg, joint-cone and rotation limits (>= 0 inside limits).
    """

    name: str
    brakes_engaged: bool
    top_pose: FloatArray
    leg_lengths: FloatArray
    min_margin: float


class Hexapod(Protocol):
    """Stewart platform with braked legs and no actuators; the robot moves its top plate."""

    name: str

    def state(self) -> HexapodState:
        """Brakes, top-plate pose and leg lengths."""
        ...

    def release_brakes(self) -> None:
        """Release the leg brakes; only while the tool changer is locked onto the top plate."""
        ...

    def engage_brakes(self) -> None:
        """Engage the leg brakes (raises DeviceFault if a brake does not engage)."""
        ...


@dataclass(frozen=True)
class RailState:
    """The passive linear rail carrying the robot's base.

    Attributes
    ----------
    position : float
        Carriage position along the rail [m].
    brakes_engaged : bool
    """

    position: float
    brakes_engaged: bool


class Rail(Protocol):
    """A linear rail the robot pushes its own base along while latched to a fixed anchor."""

    def state(self) -> RailState:
        """Position and brakes."""
        ...

    def release_brakes(self) -> None:
        """Release; only while the tool changer is locked onto the rail anchor."""
        ...

    def engage_brakes(self) -> None:
        """Engage the carriage brakes."""
        ...


@dataclass(frozen=True)
class TableState:
    """The passive rotary table.

    Attributes
    ----------
    angle : float
        Table angle [rad].
    index : int or None
        Index the table sits at (None between indices).
    plungers_engaged : bool
    """

    angle: float
    index: int | None
    plungers_engaged: bool


class RotaryTable(Protocol):
    """A rotary table with index plungers, turned by the robot through its handle."""

    def state(self) -> TableState:
        """Angle, index and plungers."""
        ...

    def retract_plungers(self) -> None:
        """Retract; only while the tool changer is locked onto the table handle."""
        ...

    def engage_plungers(self) -> None:
        """Engage; only at an index angle (InterlockError otherwise)."""
        ...


# --- Operator inputs and frames --------------------------------------------------------------

class WristInputs(Protocol):
    """Two switches and two buttons with LEDs on the robot's wrist (thesis 2.3.1)."""

    def poll(self) -> list[WristEvent]:
        """Events since the last poll, oldest first."""
        ...

    def leds(self) -> dict[WristInput, bool]:
        """LED state per input."""
        ...

    def set_led(self, which: WristInput, on: bool) -> None:
        """Switch one LED."""
        ...


class ComponentFrames(Protocol):
    """Calibrated frames of the cell's components (couplings, fixtures, rack slots)."""

    def names(self) -> list[str]:
        """Known component names."""
        ...

    def get(self, name: str) -> FloatArray:
        """Pose (7,) of the component's coupling in the world frame (NotFound if unknown)."""
        ...

    def set(self, name: str, pose: ArrayLike) -> None:
        """Store a calibrated pose (7,)."""
        ...


def check_frame_pose(pose: ArrayLike, name: str) -> FloatArray:
    """A pose (7,) that :meth:`ComponentFrames.set` accepts, its quaternion normalised.

    Every implementation of the port and every caller that stores a frame checks with this;
    :class:`~engine.errors.BadInput` names what came.

    Parameters
    ----------
    pose : array-like, shape (7,)
        ``[x, y, z, qw, qx, qy, qz]`` [m], quaternion norm within 1e-3 of 1.
    name : str
        Component, for the message.
    """
    try:
        p = np.array(pose, dtype=np.float64)
    except (TypeError, ValueError):
        raise BadInput(f"frame {name!r}: expected a pose [x, y, z, qw, qx, qy, qz], got "
                       f"{pose!r}") from None
    if p.shape != (7,) or not np.all(np.isfinite(p)):
        raise BadInput(f"frame {name!r}: expected a pose [x, y, z, qw, qx, qy, qz] (7 finite "
                       f"numbers), got shape {p.shape}")
    n = float(np.linalg.norm(p[3:]))
    if abs(n - 1.0) > 1e-3:
        raise BadInput(f"frame {name!r}: expected a unit quaternion, got norm {n:.4f}")
    p[3:] /= n
    return p


ComponentKind = Literal["tool", "rack_slot", "rail_anchor", "table_handle", "hexapod",
                        "fingertip_station", "fixture", "trolley"]


@dataclass(frozen=True)
class Component:
    """A part of the cell with a coupling the robot can reach.

    Attributes
    ----------
    name : str
    kind : str
        One of :data:`ComponentKind`.
    coupling : ndarray, shape (7,)
        Pose of its coupling (where the flange must be to latch) in the world frame.
    """

    name: str
    kind: ComponentKind
    coupling: FloatArray = field(default_factory=lambda: np.zeros(7))


#: Faults a :class:`~engine.capabilities.FaultInjector` takes (never a real cell).
FaultKind = Literal["lock_fails", "brake_fails", "gripper_slips", "screw_short", "collision"]
FAULT_KINDS: tuple[FaultKind, ...] = ("lock_fails", "brake_fails", "gripper_slips",
                                      "screw_short", "collision")


class Cell(Protocol):
    """The whole cell as the engine sees it: what a real cell offers.

    A simulation or a test double may offer more (take injected faults, draw itself, save its
    state): each such extra is a capability Protocol of :mod:`engine.capabilities`, found with
    ``isinstance``.
    """

    # Read-only members, so an implementation may declare them with its own subtypes.
    @property
    def name(self) -> str: ...
    @property
    def clock(self) -> Clock: ...
    @property
    def arm(self) -> Arm: ...
    @property
    def tool_changer(self) -> ToolChanger: ...
    @property
    def gripper(self) -> Gripper: ...
    @property
    def screwdriver(self) -> Screwdriver: ...
    @property
    def hexapods(self) -> Mapping[str, Hexapod]: ...
    @property
    def rail(self) -> Rail: ...
    @property
    def table(self) -> RotaryTable: ...
    @property
    def wrist(self) -> WristInputs: ...
    @property
    def frames(self) -> ComponentFrames: ...

    def components(self) -> list[Component]:
        """Everything the robot can couple to, with its current coupling pose."""
        ...

    def drain_events(self) -> list[DeviceEvent]:
        """Device events since the last call, oldest first."""
        ...

    def safe_stop(self) -> None:
        """Stop the arm, engage every brake and plunger that can be engaged; never raises."""
        ...

    def status(self) -> dict[str, Any]:
        """JSON-serialisable snapshot of every device."""
        ...
