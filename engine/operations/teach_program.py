"""Teaching a reconfiguration program by guidance, step by step (thesis 3.2).

The thesis programs every reconfiguration movement with the button interface (Fig. 2.12):
guide the robot to the part's holding location, attach the tool changer (switch 2), record the
initial pose (button A), release the brakes, guide the passive part to the desired pose,
engage the brakes, record the final pose. :class:`ProgramTeaching` is that procedure for one
passive part (the rail, the rotary table or a hexapod). The four wrist inputs keep their
meaning (switch 1 hand guiding, switch 2 the tool-changer lock, button B the air); button A
records, and the brakes are released and engaged by the front end's brake key through
:meth:`ProgramTeaching.toggle_brakes`. The program generated from the record
(:class:`engine.programs.taught.TaughtProgram`) is saved as a named, versioned entry of kind
``reconfiguration`` through the teaching pipeline's two phases (:func:`prepare_program`, then
:func:`engine.operations.teach.commit`), so re-teaching overwrites the entry, never a
behaviour that uses it.

The current step is derived from the cell's state and what was recorded
(:meth:`ProgramTeaching.step`), never kept separately: a change made elsewhere (another
console, a safe stop that engaged the brakes, an unlatch) shows as the step it leads to. The
safety rules are the cell's interlocks (brakes release only latched, unlatch only braked, the
plungers engage only at an index, a guided hexapod stays inside its leg limits); this module
adds only the order of the procedure (no release before the initial pose is recorded).

A teaching in progress is kept in the workspace (:class:`KeptTeaching`) so that a console that
is killed gets it back; saving or discarding it forgets it.
"""

from __future__ import annotations

import json
from contextlib import suppress
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import BadInput, NotFound
from ..ports import Cell
from ..programs.moves import pose_distance
from ..programs.taught import TaughtPose, TaughtProgram, coupling_component
from ..provenance import Provenance
from ..store import Skill, SkillStore
from ..store.files import atomic_write
from ..workspace import Workspace
from .captures import CAPTURE_FOLDER
from .teach import Prepared, _prepared

#: How far a part must have moved for the final pose to differ from the initial one: rail [m],
#: table [rad], top plate [m] and [rad].
MOVED = {"rail": 5e-4, "table": 0.01}
MOVED_PLATE = (5e-4, float(np.radians(0.2)))
#: The steps of a teaching, in order (``TeachStep.key``).
STEP_KEYS: tuple[str, ...] = ("latch", "record_initial", "release", "guide_part",
                              "record_final", "finish")
#: The file a teaching in progress is kept in (under the workspace's captures folder; a dot
#: name, which :class:`~engine.operations.captures.KeptCaptures` skips: it is no capture).
KEPT_FILE = ".teaching-program.json"

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TeachStep:
    """Where a teaching stands, for the operator.

    Attributes
    ----------
    key : str
        One of :data:`STEP_KEYS`.
    number : int
        1-based position of ``key`` in :data:`STEP_KEYS`.
    title : str
        A few words.
    instruction : str
        What to do now, with the inputs to use.
    can_save : bool
        Both poses are recorded and the part moved between them.
    """

    key: str
    number: int
    title: str
    instruction: str
    can_save: bool = False


def teachable_parts(cell: Cell) -> list[str]:
    """The parts a program can be taught for: ``rail``, ``table`` and each hexapod's name."""
    return ["rail", "table", *sorted(cell.hexapods)]


def _kind_of(cell: Cell, part: str) -> str:
    if part in ("rail", "table"):
        return part
    if part in cell.hexapods:
        return "hexapod"
    raise NotFound(f"no passive part {part!r}; programs can be taught for "
                   f"{teachable_parts(cell)}")


class ProgramTeaching:
    """The teaching procedure of one passive part on one cell (module docstring).

    Parameters
    ----------
    cell : Cell
    part : str
        One of :func:`teachable_parts`.

    Attributes
    ----------
    part, part_kind, coupling : str
        The part, its kind and the component the tool changer latches onto.
    initial, final : TaughtPose or None
        What button A recorded.
    final_index : int or None
        The table's index when the final pose was recorded.
    """

    def __init__(self, cell: Cell, part: str) -> None:
        self.cell = cell
        self.part = part
        self.part_kind = _kind_of(cell, part)
        self.coupling = coupling_component(cell, self.part_kind, part).name
        self.initial: TaughtPose | None = None
        self.final: TaughtPose | None = None
        self.final_index: int | None = None

    # -- what the cell says --------------------------------------------------------------
    @property
    def holding(self) -> str:
        """What holds the part: "the rail's brakes", "the table's plungers", ..."""
        return {"rail": "the rail's brakes", "table": "the table's plungers",
                "hexapod": f"{self.part}'s brakes"}[self.part_kind]

    def latched(self) -> bool:
        """The tool changer is locked onto this part's coupling."""
        tc = self.cell.tool_changer.state()
        return bool(tc.locked and tc.attached == self.coupling)

    def engaged(self) -> bool:
        """The part's brakes (plungers) are engaged."""
        c = self.cell
        if self.part_kind == "rail":
            return bool(c.rail.state().brakes_engaged)
        if self.part_kind == "table":
            return bool(c.table.state().plungers_engaged)
        return bool(c.hexapods[self.part].state().brakes_engaged)

    def value(self) -> FloatArray:
        """The part's state now: rail position (1,), table angle (1,), top-plate pose (7,)."""
        c = self.cell
        if self.part_kind == "rail":
            return np.array([c.rail.state().position], dtype=np.float64)
        if self.part_kind == "table":
            return np.array([c.table.state().angle], dtype=np.float64)
        return np.asarray(c.hexapods[self.part].state().top_pose, dtype=np.float64).copy()

    def moved(self) -> bool:
        """The part is away from where the initial pose was recorded."""
        return self.initial is not None and self._differ(self.initial.value, self.value())

    def _differ(self, a: FloatArray, b: FloatArray) -> bool:
        if self.part_kind == "hexapod":
            d, ang = pose_distance(a, b)
            return d > MOVED_PLATE[0] or ang > MOVED_PLATE[1]
        return abs(float(a[0] - b[0])) > MOVED[self.part_kind]

    def describe(self, value: FloatArray | None) -> str:
        """A part state in words (``0.4120 m``, ``90.0 deg``, a plate position in mm)."""
        if value is None:
            return "-"
        if self.part_kind == "rail":
            return f"{value[0]:.4f} m"
        if self.part_kind == "table":
            return f"{np.degrees(value[0]):.1f} deg"
        return f"{np.round(value[:3] * 1e3, 1).tolist()} mm"

    # -- the step ------------------------------------------------------------------------
    def step(self) -> TeachStep:
        """Where the teaching stands now (derived from the cell and the record)."""
        tc = self.cell.tool_changer.state()
        latched = self.latched()
        if self.final is not None:
            return self._step("finish", "save the program",
                              "Unlock the tool changer (switch 2) and guide the arm clear; "
                              "save the program (s)" if latched else "Save the program (s)",
                              True)
        if not latched:
            if tc.attached and tc.attached != self.coupling:
                return self._step("latch", "free the tool changer",
                                  f"The tool changer holds {tc.attached}: put it back first, "
                                  f"then guide onto {self.coupling}")
            kept = " (the initial pose is kept)" if self.initial is not None else ""
            return self._step("latch", f"latch onto {self.coupling}",
                              f"Hand guiding on (switch 1), guide the tool changer onto "
                              f"{self.coupling}'s coupling (or n: the arm moves there), air "
                              f"on (B), lock (switch 2){kept}")
        if not self.engaged() and self.initial is None:
            return self._step("record_initial", "record the initial pose",
                              f"{self.holding[0].upper()}{self.holding[1:]} are released: "
                              f"engage them (b), then record the initial pose (A)")
        if not self.engaged():
            at = " to an index" if self.part_kind == "table" else ""
            return self._step("guide_part", f"guide the {self.part}",
                              f"Guide the {self.part}{at} where it must go, then engage "
                              f"{self.holding} (b)")
        if self.initial is None:
            return self._step("record_initial", "record the initial pose",
                              "Record the initial pose: press A")
        if not self.moved():
            return self._step("release", f"release {self.holding}",
                              f"Release {self.holding} (b), then guide the {self.part}")
        return self._step("record_final", "record the final pose",
                          "Record the final pose: press A (or release again to correct it)")

    @staticmethod
    def _step(key: str, title: str, instruction: str, can_save: bool = False) -> TeachStep:
        return TeachStep(key, STEP_KEYS.index(key) + 1, title, instruction, can_save)

    # -- the operator's inputs -------------------------------------------------------------
    def record(self) -> TaughtPose:
        """Button A: record the initial or the final pose, whichever the step asks for.

        Raises
        ------
        BadInput
            Not latched onto the part, its brakes released, the part has not moved since the
            initial pose, or the table is between indices (the message says what to do).
        """
        step = self.step()
        if step.key not in ("record_initial", "record_final"):
            raise BadInput(f"nothing to record now: {step.instruction}")
        if not self.engaged():
            raise BadInput(f"engage {self.holding} (b) before recording: a pose is recorded "
                           "with the part held")
        index = self.cell.table.state().index if self.part_kind == "table" else None
        if step.key == "record_final" and self.part_kind == "table" and index is None:
            raise BadInput("the table is between indices; turn it to an index and engage the "
                           "plungers (b) before recording the final pose")
        pose = TaughtPose(np.asarray(self.cell.arm.state().tool_pose, dtype=np.float64).copy(),
                          self.value(), float(self.cell.clock.now()))
        if step.key == "record_initial":
            self.initial = pose
        else:
            self.final, self.final_index = pose, index
        return pose

    def approach(self) -> str:
        """Carry the flange onto the part's coupling by the arm's own motion (what the
        generated program's first step does: from the ready configuration, point-to-point in
        front of the coupling, then a linear approach with fixed orientation), so that the
        operator only locks the tool changer. For the simulated cell, where nobody guides by
        hand, and for a quick start on a real one. Refused with BadInput when already latched,
        in hand guiding (the arm moves by itself: switch 1 off first) or holding something."""
        from ..programs.moves import approach as approach_coupling
        from ..programs.moves import free_tool_changer, go_ready
        from ..programs.passive import APPROACH

        c = self.cell
        if self.latched():
            raise BadInput(f"the tool changer is already locked onto {self.coupling}")
        if c.arm.state().gravity_compensation:
            raise BadInput("switch hand guiding off first (switch 1): the arm moves by itself "
                           "onto the coupling")
        held = c.tool_changer.state().attached
        if held:
            raise BadInput(f"the tool changer holds {held}: put it back first")
        free_tool_changer(c, "approach")
        go_ready(c)
        comp = coupling_component(c, self.part_kind, self.part)
        approach_coupling(c, comp.coupling, APPROACH, f"approach {self.coupling}")
        return f"the flange is on {self.coupling}'s coupling: lock the tool changer (switch 2)"

    def toggle_brakes(self) -> str:
        """The brake key: release the part's brakes (plungers) once the initial pose is
        recorded, or engage them; returns what was done. The cell's interlocks refuse what is
        unsafe (:class:`~engine.errors.InterlockError`, nothing changed)."""
        c, kind = self.cell, self.part_kind
        if not self.engaged():
            if kind == "rail":
                c.rail.engage_brakes()
            elif kind == "table":
                c.table.engage_plungers()
            else:
                c.hexapods[self.part].engage_brakes()
            return f"{self.holding} engaged"
        if self.initial is None:
            raise BadInput(f"record the initial pose first (A): the program starts from it; "
                           f"then release {self.holding}")
        if kind == "rail":
            c.rail.release_brakes()
        elif kind == "table":
            c.table.retract_plungers()
        else:
            c.hexapods[self.part].release_brakes()
        self.final = None
        return f"{self.holding} released"

    def reset(self) -> None:
        """Forget what was recorded (start again)."""
        self.initial = self.final = None
        self.final_index = None

    def program(self) -> TaughtProgram:
        """The taught program (:class:`~engine.programs.taught.TaughtProgram`).

        Raises
        ------
        BadInput
            A pose is not recorded yet, or the part did not move between them.
        """
        if self.initial is None or self.final is None:
            raise BadInput("record the initial and the final pose first (A before releasing "
                           "the brakes, A after engaging them)")
        if not self._differ(self.initial.value, self.final.value):
            raise BadInput(f"the {self.part} did not move between the initial and the final "
                           "pose; release the brakes and guide it where it must go")
        return TaughtProgram(self.part, self.part_kind, self.coupling,  # type: ignore[arg-type]
                             self.initial, self.final, self.final_index)

    # -- keeping -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON of the teaching in progress."""
        return {"part": self.part, "final_index": self.final_index,
                "initial": None if self.initial is None else self.initial.to_dict(),
                "final": None if self.final is None else self.final.to_dict()}

    @classmethod
    def from_dict(cls, cell: Cell, d: dict[str, Any]) -> ProgramTeaching:
        """The inverse of :meth:`to_dict` on ``cell`` (BadInput/NotFound when it does not fit)."""
        t = cls(cell, str(d.get("part")))
        for key in ("initial", "final"):
            if d.get(key) is not None:
                setattr(t, key, TaughtPose.from_dict(d[key], t.part_kind, key))
        idx = d.get("final_index")
        t.final_index = idx if isinstance(idx, int) and not isinstance(idx, bool) else None
        return t


def prepare_program(store: SkillStore, name: str, teaching: ProgramTeaching, *,
                    robot: str = "", description: str = "") -> Prepared:
    """Prepare the taught program of ``teaching`` as skill ``name`` (kind
    ``reconfiguration``) with its provenance; :func:`engine.operations.teach.commit` stores it
    (``Prepared.existing`` is the entry it would overwrite)."""
    program = teaching.program()
    prov = Provenance.now("teach", robot=robot, cell_state={
        "part": teaching.part, "taught_from": teaching.describe(program.initial.value),
        "taught_to": teaching.describe(program.final.value),
        "procedure": "guidance (thesis 3.2)"})
    skill = Skill(name, "reconfiguration", program.to_payload(), prov, description)
    return _prepared(store, skill, None)


class KeptTeaching:
    """The teaching in progress of one workspace, kept in ``captures/`` (module docstring)."""

    def __init__(self, workspace: Workspace) -> None:
        self.path = workspace.root / CAPTURE_FOLDER / KEPT_FILE

    def keep(self, teaching: ProgramTeaching) -> None:
        """Write it (atomically)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(self.path, json.dumps(teaching.to_dict()).encode(), backup=False)

    def load(self, cell: Cell) -> ProgramTeaching | None:
        """The kept teaching, or None (also when it no longer fits the cell: set aside)."""
        try:
            d = json.loads(self.path.read_bytes())
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            self._set_aside()
            return None
        try:
            return ProgramTeaching.from_dict(cell, d)
        except (BadInput, NotFound, TypeError, ValueError):
            self._set_aside()
            return None

    def drop(self) -> None:
        """Forget it (saved or discarded)."""
        with suppress(FileNotFoundError):
            self.path.unlink()

    def _set_aside(self) -> None:
        with suppress(OSError):
            self.path.replace(self.path.with_name(self.path.name + ".bad"))
