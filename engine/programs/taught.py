"""Reconfiguration programs taught by guidance (thesis 3.2).

The operator teaches a reconfiguration movement with the button interface: guide the robot to
the part's holding location, attach the tool changer (switch 2), record the initial pose
(button A), release the brakes, guide the passive part (rail carriage, table, hexapod top plate)
to the desired pose, engage the brakes and record the final pose. A :class:`TaughtProgram` is
that record; :func:`run_taught` generates the thesis's seven-step program from it and runs it:

1. move the end-effector towards the holding location point-to-point, then a linear approach
   with a fixed orientation;
2. connect the two parts of the tool changer;
3. release the brakes (plungers of the table);
4. move the part along the path from where it is to the taught final pose;
5. engage the brakes;
6. release the tool changer;
7. withdraw the end-effector.

Where the program starts from
    The taught final pose is the goal; the path starts where the part is **now** (measured),
    so a program runs the same after an interruption left the part elsewhere, and does nothing
    but check when the part is already there. The holding location is the taught one: the
    thesis's calibration reads the coupling's pose from the robot latched onto it (3.2). For
    the table and a hexapod the handle and the coupling move with the part, so the taught
    holding pose is carried from the taught initial state to the current one. If that pose is
    more than :data:`CALIBRATION_TOLERANCE` from the component frame the cell knows now, the
    part or its frame moved since teaching: the program refuses before anything moves.

Tolerances of the final pose (the issue's acceptance): rail 1 mm, table at its index (the
plungers engage only at an index, rule 8), hexapod top plate 1 mm and 0.5 deg.

The payload stored for kind ``reconfiguration`` is :meth:`TaughtProgram.to_payload`
(:mod:`engine.store.kinds` checks it). Everything here uses only the ports and the optional
:class:`~engine.capabilities.HexapodPlanner` (the dense leg-limit check of the hexapod path), so
the real cell, the simulation and the fake run the same program.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ..capabilities import HexapodPlanner
from ..errors import BadInput, NotFound
from ..ports import Cell, Component, ComponentKind
from .moves import compose_poses, find_component, invert_pose, pose_distance
from .passive import APPROACH, move_rail, reconfigure_hexapods, rotated_about, turn_table
from .report import ProgramReport, ProgramRun

FloatArray = NDArray[np.float64]
PartKind = Literal["rail", "table", "hexapod"]
#: Part kinds a program can be taught for.
PART_KINDS: tuple[str, ...] = ("rail", "table", "hexapod")
#: How far [m, rad] the taught holding location may be from the component frame the cell knows
#: now (the latch's own capture range is about 5 mm / 0.05 rad).
CALIBRATION_TOLERANCE = (4e-3, 0.04)
#: Accepted final errors of a taught program: rail [m], hexapod position [m] and angle [rad].
RAIL_TOLERANCE = 1e-3
PLATE_TOLERANCE = (1e-3, float(np.radians(0.5)))
#: Default speeds: rail [m/s], table [rad/s].
RAIL_SPEED = 0.1
TABLE_SPEED = 0.5
#: The seven steps of the generated program (thesis 3.2), as the operator reads them.
STEPS: tuple[str, ...] = (
    "approach the holding location (point-to-point, then linear with fixed orientation)",
    "connect the tool changer",
    "release the brakes",
    "move the part along the path to the taught final pose",
    "engage the brakes",
    "release the tool changer",
    "withdraw",
)


def _pose(value: Any, where: str) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (7,) or not np.all(np.isfinite(arr)):
        raise BadInput(f"{where} must be a pose [x, y, z, qw, qx, qy, qz], got {arr.shape}")
    n = float(np.linalg.norm(arr[3:]))
    if abs(n - 1.0) > 1e-6:
        raise BadInput(f"{where} has a quaternion of norm {n:.6f}; expected a unit quaternion")
    return arr


@dataclass(frozen=True, eq=False)
class TaughtPose:
    """One recorded pose of a teaching: where the flange was, latched onto the part, and where
    the part was.

    Attributes
    ----------
    flange : ndarray, shape (7,)
        Tool-frame pose in the world frame ``[x, y, z, qw, qx, qy, qz]`` (the holding location).
    value : ndarray
        The part's state: the rail carriage position (1,) [m], the table angle (1,) [rad], or
        the hexapod's top-plate pose (7,) in the world frame.
    time : float
        Cell time of the recording [s].
    """

    flange: FloatArray
    value: FloatArray
    time: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON."""
        return {"flange": [float(v) for v in self.flange],
                "value": [float(v) for v in self.value], "time": float(self.time)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], kind: str, where: str) -> TaughtPose:
        """The inverse of :meth:`to_dict` for a part of ``kind``; BadInput when malformed."""
        n = 7 if kind == "hexapod" else 1
        value = np.asarray(d.get("value"), dtype=np.float64).reshape(-1)
        if value.shape != (n,) or not np.all(np.isfinite(value)):
            raise BadInput(f"{where}.value of a {kind} program must hold {n} number(s)")
        if n == 7:
            value = _pose(value, f"{where}.value")
        return cls(_pose(d.get("flange"), f"{where}.flange"), value, float(d.get("time", 0.0)))


@dataclass(frozen=True, eq=False)
class TaughtProgram:
    """A reconfiguration program taught by guidance (module docstring).

    Attributes
    ----------
    part : str
        ``"rail"``, ``"table"`` or a hexapod's name.
    part_kind : {"rail", "table", "hexapod"}
    coupling : str
        The component the tool changer latched onto (the rail anchor, the table handle, the
        hexapod).
    initial, final : TaughtPose
        Recorded with button A before releasing and after engaging the brakes.
    final_index : int or None
        The table's index at the final pose (table programs only).
    approach_distance : float
        Distance [m] of the point-to-point target in front of the holding location.
    speed : float
        Peak speed of step 4: [m/s] for the rail, [rad/s] for the table; for a hexapod the
        path's timing comes from its planner (ignored).
    """

    part: str
    part_kind: PartKind
    coupling: str
    initial: TaughtPose
    final: TaughtPose
    final_index: int | None = None
    approach_distance: float = APPROACH
    speed: float = 0.0

    # -- the stored form -------------------------------------------------------------------
    def to_payload(self) -> dict[str, Any]:
        """The store payload of kind ``reconfiguration``."""
        return {"kind": "reconfiguration", "part": self.part, "part_kind": self.part_kind,
                "coupling": self.coupling, "initial": self.initial.to_dict(),
                "final": self.final.to_dict(), "final_index": self.final_index,
                "approach_distance": float(self.approach_distance),
                "speed": float(self.speed), "steps": list(STEPS)}

    @classmethod
    def from_payload(cls, p: Mapping[str, Any]) -> TaughtProgram:
        """The inverse of :meth:`to_payload`; BadInput naming what is wrong."""
        kind = p.get("part_kind")
        if kind not in PART_KINDS:
            raise BadInput(f"part_kind must be one of {list(PART_KINDS)}, got {kind!r}")
        part = p.get("part")
        if not isinstance(part, str) or not part:
            raise BadInput("part must name the rail, the table or a hexapod")
        if kind in ("rail", "table") and part != kind:
            raise BadInput(f"a {kind} program's part is {kind!r}, got {part!r}")
        index = p.get("final_index")
        if kind == "table" and (not isinstance(index, int) or isinstance(index, bool)
                                or index < 0):
            raise BadInput(f"final_index of a table program must be an index >= 0, got {index!r}")
        approach = float(p.get("approach_distance", APPROACH))
        speed = float(p.get("speed", 0.0))
        if not 0.0 < approach <= 0.3:
            raise BadInput(f"approach_distance must be in (0, 0.3] m, got {approach}")
        if not 0.0 <= speed <= 2.0:
            raise BadInput(f"speed must be in [0, 2], got {speed}")
        return cls(part, kind, str(p.get("coupling") or part),
                   TaughtPose.from_dict(p.get("initial") or {}, kind, "initial"),
                   TaughtPose.from_dict(p.get("final") or {}, kind, "final"),
                   index if kind == "table" else None, approach, speed)

    # -- what the operator reads -----------------------------------------------------------
    def target(self) -> str:
        """The taught goal in words, e.g. ``rail to 0.412 m``."""
        if self.part_kind == "rail":
            return f"rail to {self.final.value[0]:.4f} m"
        if self.part_kind == "table":
            return (f"table to index {self.final_index} "
                    f"({np.degrees(self.final.value[0]):.1f} deg)")
        d, a = pose_distance(self.initial.value, self.final.value)
        return (f"{self.part} top plate to {np.round(self.final.value[:3] * 1e3, 1).tolist()} "
                f"mm ({d * 1e3:.1f} mm, {np.degrees(a):.2f} deg from where it was taught)")

    def lines(self) -> list[str]:
        """The generated program, one line per step (thesis 3.2)."""
        first = np.round(self.initial.flange[:3], 4).tolist()
        out = [f"reconfiguration of the {self.part}: {self.target()}",
               f"holding location {first} m (world), approach from "
               f"{self.approach_distance * 1e3:.0f} mm"]
        out += [f"  {k}. {s}" for k, s in enumerate(STEPS, 1)]
        return out

    def holding_now(self, cell: Cell) -> FloatArray:
        """Where the flange latches now: the taught holding location carried from the taught
        initial state of the part to its current one (module docstring)."""
        if self.part_kind == "rail":
            return self.initial.flange
        if self.part_kind == "table":
            st = cell.status().get("table", {})
            centre = np.asarray(st.get("centre", [0.0, 0.0, 0.0]), dtype=np.float64)
            axis = np.asarray(st.get("axis", [0.0, 0.0, 1.0]), dtype=np.float64)
            axis = axis / np.linalg.norm(axis)
            turn = float(cell.table.state().angle) - float(self.initial.value[0])
            return rotated_about(self.initial.flange, centre, axis, np.array([turn]))[0]
        top2flange = compose_poses(invert_pose(self.initial.value), self.initial.flange)
        return compose_poses(self.hexapod(cell).state().top_pose, top2flange)

    def hexapod(self, cell: Cell) -> Any:
        """The cell's hexapod this program is for (NotFound when it has none of that name)."""
        if self.part not in cell.hexapods:
            raise NotFound(f"the program is for hexapod {self.part!r}, which the cell does not "
                           f"have (it has {sorted(cell.hexapods)}); teach it again")
        return cell.hexapods[self.part]


#: The component kind the tool changer latches onto, per part kind.
COUPLING_KINDS: dict[str, ComponentKind] = {"rail": "rail_anchor", "table": "table_handle",
                                            "hexapod": "hexapod"}


def coupling_component(cell: Cell, part_kind: str, part: str) -> Component:
    """The component whose coupling a program for ``part`` (of ``part_kind``) latches onto,
    as the cell knows it now (NotFound when it has none)."""
    return find_component(cell, kind=COUPLING_KINDS[part_kind],
                          name=part if part_kind == "hexapod" else "")


def check_calibration(cell: Cell, program: TaughtProgram, name: str) -> FloatArray:
    """The holding location to latch at now (:meth:`TaughtProgram.holding_now`), refused with
    BadInput when it is farther than :data:`CALIBRATION_TOLERANCE` from the component frame."""
    comp = coupling_component(cell, program.part_kind, program.part)
    holding = program.holding_now(cell)
    d, a = pose_distance(holding, comp.coupling)
    if d > CALIBRATION_TOLERANCE[0] or a > CALIBRATION_TOLERANCE[1]:
        raise BadInput(f"{name}: the taught holding location is {d * 1e3:.1f} mm / "
                       f"{np.degrees(a):.1f} deg from {comp.name}'s coupling as the cell knows "
                       f"it now; the part or its frame moved since teaching: teach {name} again")
    return holding


def run_taught(cell: Cell, program: TaughtProgram, *, name: str = "taught program",
               report: ProgramReport | None = None) -> ProgramReport:
    """Generate the seven-step program of ``program`` (module docstring) and run it.

    Parameters
    ----------
    cell : Cell
        For a hexapod program the cell must also be a
        :class:`~engine.capabilities.HexapodPlanner`: the path from the measured plate to the
        taught pose is checked densely against the leg limits before anything moves.
    program : TaughtProgram
    name : str
        The program's store name, used in the report and in every error.
    report : ProgramReport, optional
        Filled in place (useful after a failure).

    Raises
    ------
    BadInput
        The taught holding location does not match the cell (:func:`check_calibration`), the
        target is out of range, or no path of the hexapod stays inside its limits.
    NotFound
        The cell lacks the part.
    InterlockError, DeviceError
        As the passive programs (:mod:`engine.programs.passive`) raise them.
    """
    label = f"program {name}"
    if program.part_kind == "hexapod":
        program.hexapod(cell)
    holding = check_calibration(cell, program, label)
    if program.part_kind == "rail":
        return move_rail(cell, float(program.final.value[0]),
                         speed=program.speed or RAIL_SPEED, tolerance=RAIL_TOLERANCE,
                         approach_distance=program.approach_distance, report=report,
                         coupling=holding, program=label)
    if program.part_kind == "table":
        assert program.final_index is not None
        return turn_table(cell, program.final_index, speed=program.speed or TABLE_SPEED,
                          approach_distance=program.approach_distance, report=report,
                          coupling=holding, program=label)
    if not isinstance(cell, HexapodPlanner):
        raise BadInput(f"{label}: this cell cannot check a hexapod path against the leg limits "
                       "before moving it, so it does not run hexapod programs")
    routes = cell.plan_plate(program.part, program.final.value)
    if not routes.plan:                       # already there: check only
        run = ProgramRun(cell, label, report)
        d, a = pose_distance(program.hexapod(cell).state().top_pose, program.final.value)
        run.check(f"{program.part}: top position error", d, PLATE_TOLERANCE[0], "m",
                  device=program.part)
        run.check(f"{program.part}: top angle error", a, PLATE_TOLERANCE[1], "rad",
                  device=program.part)
        return run.done()
    return reconfigure_hexapods(cell, routes.plan, position_tolerance=PLATE_TOLERANCE[0],
                                angle_tolerance=PLATE_TOLERANCE[1],
                                approach_distance=program.approach_distance, report=report,
                                couplings={program.part: holding}, program=label)


def program_from_payload(payload: Mapping[str, Any], where: str = "program") -> TaughtProgram:
    """:meth:`TaughtProgram.from_payload` with ``where`` in the message."""
    try:
        return TaughtProgram.from_payload(payload)
    except BadInput as exc:
        raise BadInput(f"{where}: {exc}") from None

