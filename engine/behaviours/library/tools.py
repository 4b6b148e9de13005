"""Tool states: gripper, fingertip exchange, tool pick and place, tool changer, screwdriver.

Device actions that take time (gripper, fingertips, screw program) are
:class:`~engine.behaviours.library._base.MotionState`\\ s: started in ``on_enter``, polled in
``update``, cancelled by ``preempt``/``on_exit``. Tool pick and place run the programs of
:mod:`engine.programs` step-wise (:class:`~engine.behaviours.library._base.ProgramState`).
Tool-changer commands are instantaneous port calls made in ``update``. A refusal (interlock) or
fault of the device becomes ``failed`` with the device's reason.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

from ... import programs
from ...ports import Cell, Motion, ScrewProgram
from ..state import ArgSpec, Context
from ._base import LibraryState, MotionState, ProgramState


class GripperOpen(MotionState):
    """Open the gripper to ``width`` [m] (fully when not given); releases a held part.

    Outcomes: ``done``, ``failed``.
    """

    DEVICE = "gripper"
    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "width": ArgSpec("number", required=False, doc="opening [m]; fully open when omitted"),
    }

    def start_motion(self, ctx: Context) -> Motion | None:
        width = self.args.get("width")
        return ctx.cell.gripper.open(None if width is None else float(width))


class GripperClose(MotionState):
    """Close the gripper with ``force`` [N]. The gripper's motion fails (state ``failed``) when
    the part slips or nothing is held. With ``expect`` given, the held part must be that one
    (else outcome ``empty``).

    Outcomes: ``done``, ``empty``, ``failed``.
    """

    DEVICE = "gripper"
    OUTCOMES = ("done", "empty")
    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "force": ArgSpec("number", required=False, default=20.0, doc="grip force [N]"),
        "expect": ArgSpec("text", required=False, doc="name of the part that must be held"),
    }

    def start_motion(self, ctx: Context) -> Motion | None:
        return ctx.cell.gripper.close(float(self.arg("force")))

    def succeeded(self, ctx: Context) -> str:
        expect = self.args.get("expect")
        if expect and ctx.cell.gripper.state().holding != expect:
            return "empty"
        return "done"


class ExchangeFingertips(MotionState):
    """Swap the gripper's fingertip set at the fingertip station (the gripper must already be
    at the station; move there with a motion state first).

    Outcomes: ``done``, ``failed``.
    """

    DEVICE = "gripper"
    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "fingertips": ArgSpec("text", doc="fingertip set to mount"),
    }

    def start_motion(self, ctx: Context) -> Motion | None:
        if ctx.cell.gripper.state().fingertips == self.args["fingertips"]:
            return None
        return ctx.cell.gripper.exchange_fingertips(str(self.args["fingertips"]))


class PickTool(ProgramState):
    """Take ``tool`` from its rack slot: approach, latch (air on, lock), lift out
    (:func:`engine.programs.pick_tool`, run step-wise).

    Outcomes: ``done``, ``failed``.
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "tool": ArgSpec("component", doc="tool to pick (a component of kind tool)"),
    }

    def program(self, ctx: Context) -> Callable[[Cell], Any]:
        tool = str(self.args["tool"])
        return lambda cell: programs.pick_tool(cell, tool)


class PlaceTool(ProgramState):
    """Put the mounted ``tool`` back into its rack slot and unlatch it
    (:func:`engine.programs.place_tool`, run step-wise).

    Outcomes: ``done``, ``failed``.
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "tool": ArgSpec("component", doc="tool to place (a component of kind tool)"),
    }

    def program(self, ctx: Context) -> Callable[[Cell], Any]:
        tool = str(self.args["tool"])
        return lambda cell: programs.place_tool(cell, tool)


class ToolChangerCommand(LibraryState):
    """Lock or unlock the tool changer, or switch its air (wrist switch 2 and button B).

    ``action``: ``lock``, ``unlock``, ``air_on``, ``air_off``. The interlocks of
    :mod:`engine.ports` apply (no latch change without air; no unlock of an undocked tool or of
    a released part): a refusal becomes ``failed`` with the reason. With ``expect`` given for
    ``lock``, the part latched must be that one (else outcome ``nothing_attached``).

    Outcomes: ``done``, ``nothing_attached``, ``failed``.
    """

    OUTCOMES = ("done", "nothing_attached")
    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "action": ArgSpec("enum", choices=("lock", "unlock", "air_on", "air_off"),
                          doc="what to do"),
        "expect": ArgSpec("component", required=False,
                          doc="part that must be attached after lock"),
    }

    def update(self, ctx: Context) -> str | None:
        tc = ctx.cell.tool_changer
        action = self.args["action"]
        if action == "air_on":
            tc.set_air(True)
        elif action == "air_off":
            tc.set_air(False)
        elif action == "lock":
            tc.lock()
            expect = self.args.get("expect")
            if expect and tc.state().attached != expect:
                return "nothing_attached"
        else:
            tc.unlock()
        return "done"


class RunScrewProgram(MotionState):
    """Run a screwdriver program: fasten to a ``torque`` [N m] (with an angle ``limit`` [rad])
    or to an ``angle`` [rad] (with a torque ``limit`` [N m]), at ``speed`` [rad/s].

    The screwdriver's motion fails when the target is not reached (state ``failed`` with the
    reason). The final torque and angle are written to userdata under ``result_key`` (default
    ``screw_result``: ``{"ok", "torque", "angle"}``) for a following measure state.

    Outcomes: ``done``, ``failed``.
    """

    DEVICE = "screwdriver"
    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "mode": ArgSpec("enum", required=False, default="torque", choices=("torque", "angle"),
                        doc="fasten to a torque or to an angle"),
        "target": ArgSpec("number", doc="target torque [N m] or angle [rad]"),
        "limit": ArgSpec("number", doc="angle limit [rad] (torque mode) or torque limit "
                         "[N m] (angle mode)"),
        "speed": ArgSpec("number", required=False, default=20.0, doc="spindle speed [rad/s]"),
        "result_key": ArgSpec("text", required=False, default="screw_result",
                              doc="userdata key for the result"),
    }

    def start_motion(self, ctx: Context) -> Motion | None:
        program = ScrewProgram(mode=self.arg("mode"), target=float(self.args["target"]),
                               limit=float(self.args["limit"]), speed=float(self.arg("speed")))
        return ctx.cell.screwdriver.run(program)

    def succeeded(self, ctx: Context) -> str:
        s = ctx.cell.screwdriver.state()
        result = s.last_result
        ctx.userdata[str(self.arg("result_key"))] = {
            "ok": True if result is None else bool(result.ok),
            "torque": float(s.torque if result is None else result.torque),
            "angle": float(s.angle if result is None else result.angle),
        }
        return "done"
