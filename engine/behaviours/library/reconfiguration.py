"""Reconfiguration states: hexapods to a workpiece's layout, rail move, table turn.

The passive hardware has no actuators: the robot latches onto it, releases its brakes or
plungers, moves it and engages them again (thesis 3.2). Each state runs the corresponding
program of :mod:`engine.programs` step-wise (:class:`~engine.behaviours.library._base.
ProgramState`), so ``update`` advances it by one clock tick and a preempt stops it at its next
tick, through the program's own clean-up (brakes engaged).

A cell that plans its hexapods (the simulated cell) computes the hexapod path when the state
starts, from the measured top plates (3.23). For a cell that cannot, the plan is data: the
``to_dict()`` of :class:`sim.layout.paths.ReconfigurationPlan` (``cell layout plan --json``),
``{"from", "to", "status", "hexapods": [{"hexapod", "valid", "times", "poses_world", ...}]}``,
given either as a file (``plan_file``) or as a value in userdata (``plan``), read and checked
in ``setup``, before anything moves.
"""

from __future__ import annotations

import contextlib
import functools
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from skills.quaternions import quaternion_distance

from ... import programs
from ...capabilities import HexapodPlanner
from ...errors import BadInput, NotFound
from ...ports import Cell
from ..state import ArgSpec, Context
from ._base import ProgramState, load_skill


def read_plans(path: str | Path, base: str | Path | None = None) -> list[dict[str, Any]]:
    """The reconfiguration plans in JSON file ``path`` (relative paths from ``base``): one plan,
    or ``{"plans": [plan, ...]}``.

    Raises
    ------
    NotFound
        No such file.
    BadInput
        Not JSON, or not plans (see :func:`check_plans`).
    """
    p = Path(path)
    if not p.is_absolute() and base is not None:
        p = Path(base) / p
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise NotFound(f"hexapod plan file {p} does not exist; write it with `cell layout "
                       "plan ... --json > FILE` (or `cell init` for the examples)") from None
    except OSError as exc:
        raise BadInput(f"cannot read hexapod plan file {p}: {exc.strerror}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise BadInput(f"hexapod plan file {p} is not JSON ({exc.msg} at line {exc.lineno}); "
                       "expected the output of `cell layout plan PROBLEM SOLUTION --json`"
                       ) from None
    return check_plans(doc, str(p))


def check_plans(doc: Any, where: str = "plan") -> list[dict[str, Any]]:
    """A list of checked plans from one plan or ``{"plans": [...]}`` (:func:`check_plan`)."""
    if isinstance(doc, dict) and isinstance(doc.get("plans"), list):
        return [check_plan(p, f"{where}, plans[{i}]") for i, p in enumerate(doc["plans"])]
    return [check_plan(doc, where)]


def check_plan(plan: Any, where: str = "plan") -> dict[str, Any]:
    """Check one plan: status ok, every hexapod valid with ``times`` (K,) and
    ``poses_world`` (K, 7)."""
    if not isinstance(plan, dict) or not isinstance(plan.get("hexapods"), list):
        raise BadInput(f"{where} is not a hexapod reconfiguration plan (expected an object with "
                       "'hexapods': [...], the output of `cell layout plan PROBLEM SOLUTION "
                       "--json`)")
    if plan.get("status", "ok") != "ok":
        raise BadInput(f"{where} was refused by the planner: {plan.get('reason', '')}; choose "
                       "another layout or route")
    for i, hp in enumerate(plan["hexapods"]):
        if not isinstance(hp, dict) or "hexapod" not in hp:
            raise BadInput(f"{where}: hexapods[{i}] lacks 'hexapod'")
        if not hp.get("valid", True) or "poses_world" not in hp or "times" not in hp:
            raise BadInput(f"{where}: hexapod {hp['hexapod']!r} has no valid trajectory "
                           "(times, poses_world)")
        poses = np.asarray(hp["poses_world"], dtype=np.float64)
        if poses.ndim != 2 or poses.shape[1] != 7 or poses.shape[0] != len(hp["times"]):
            raise BadInput(f"{where}: hexapod {hp['hexapod']!r} needs poses_world (K, 7) with one "
                           f"row per time, got {poses.shape} for {len(hp['times'])} times")
    return plan


def trajectories_from_plan(plan: dict[str, Any]) -> dict[str, tuple[Any, Any]]:
    """Hexapod name -> ``(times (K,), top-plate poses (K, 7))``, the form
    :func:`engine.programs.passive.reconfigure_hexapods` takes, in the plan's order."""
    return {hp["hexapod"]: (hp["times"], hp["poses_world"]) for hp in plan["hexapods"]}


def _at(cell: Cell, plan: dict[str, Any], row: int) -> bool:
    """Whether every hexapod of ``plan`` sits at pose ``row`` (0 start, -1 end) of its path."""
    for hp in plan["hexapods"]:
        top = np.asarray(cell.hexapods[hp["hexapod"]].state().top_pose, dtype=np.float64)
        pose = np.asarray(hp["poses_world"][row], dtype=np.float64)
        if float(np.linalg.norm(top[:3] - pose[:3])) > LAYOUT_TOLERANCE[0]:
            return False
        if float(quaternion_distance(top[3:], pose[3:])) > LAYOUT_TOLERANCE[1]:
            return False
    return True


def _plan_and_carry(cell: Cell, *, planner: HexapodPlanner, to: str
                    ) -> programs.ProgramReport | None:
    """Plan from the measured top plates to ``to``'s layout (``planner``, the run's cell, see
    :meth:`~engine.capabilities.HexapodPlanner.plan_hexapods`) and carry the plates there with
    ``cell`` (the program runner's view of it); ``None`` when they are there already."""
    try:
        plan = planner.plan_hexapods(to).plan
    except BadInput as exc:
        raise BadInput(f"cannot plan the hexapods to {to!r} from where their top plates are: "
                       f"{exc}; bring the cell to a safe state with `cell recover`") from None
    return programs.reconfigure_hexapods(cell, plan) if plan else None


#: Position [m] and angle [rad] within which the hexapods count as being in a plan's layout.
LAYOUT_TOLERANCE = (2e-3, 0.02)


class ReconfigureHexapods(ProgramState):
    """Bring the hexapods into a workpiece's layout: for each hexapod, latch onto its top plate,
    release the brakes, carry the plate along its path (measured pose -> T0 -> B, (3.23)),
    engage the brakes, unlatch (:func:`engine.programs.reconfigure_hexapods`, run step-wise).

    Args: ``to`` (workpiece name) and, for a cell that cannot plan, ``plan_file`` (JSON file
    with one plan or ``{"plans": [...]}``; a relative path is taken from the run parameter
    ``workspace``) or ``plan`` (the same as a value, e.g. from userdata).

    A plan given as data (file or value) is used when one of them leads to ``to`` and starts
    where the hexapods are (or they are there already). Otherwise a cell that plans its
    hexapods (:class:`~engine.capabilities.HexapodPlanner`: the simulated and the fake cell,
    also through the cell server) is asked for the path when the program starts, from where
    the plates **are** (wherever an interrupted run left them) to ``to``'s layout; plates
    already there do not move. Without ``to`` the (single) plan is run as is. On success
    userdata ``layout`` is the workpiece name.

    Outcomes: ``done``, ``failed`` (device failure, or no path from where the plates are).
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "plan_file": ArgSpec("text", required=False,
                             doc="reconfiguration plan JSON file (a cell that cannot plan)"),
        "plan": ArgSpec("any", required=False, doc="reconfiguration plan(s) (userdata)"),
        "to": ArgSpec("text", required=False, doc="workpiece whose layout to reach"),
    }

    def __init__(self, name: str, args: Any) -> None:
        super().__init__(name, args)
        self._plans: list[dict[str, Any]] | None = None
        self._chosen: dict[str, tuple[Any, Any]] | None = None
        self._to = ""

    def _explicit(self) -> bool:
        return self.args.get("plan") is not None or bool(self.args.get("plan_file"))

    def _can_plan(self, ctx: Context) -> bool:
        return bool(self.args.get("to")) and isinstance(ctx.cell, HexapodPlanner)

    def _load(self, ctx: Context) -> list[dict[str, Any]]:
        if self.args.get("plan") is not None:
            plans = check_plans(self.args["plan"], f"state {self.name!r}: plan")
        else:
            path = self.args.get("plan_file")
            if not path:
                raise BadInput(f"state {self.name!r} needs plan_file or plan, or `to` (a "
                               "workpiece) on a cell that plans its hexapods")
            plans = read_plans(str(path), ctx.params.get("workspace"))
        to = self.args.get("to")
        if to:
            plans = [p for p in plans if p.get("to") == to]
            if not plans:
                raise NotFound(f"state {self.name!r}: no plan leads to workpiece {to!r}; add "
                               "one to the plan file (`cell layout plan PROBLEM SOLUTION --from "
                               f"A --to {to} --json`)")
        elif len(plans) != 1:
            raise BadInput(f"state {self.name!r}: the file holds {len(plans)} plans; say which "
                           "workpiece to reach with 'to'")
        for plan in plans:
            unknown = [hp["hexapod"] for hp in plan["hexapods"]
                       if hp["hexapod"] not in ctx.cell.hexapods]
            if unknown:
                raise NotFound(f"state {self.name!r}: the plan moves hexapods {unknown}, which "
                               f"the cell does not have (it has {sorted(ctx.cell.hexapods)})")
        return plans

    def setup(self, ctx: Context) -> None:
        super().setup(ctx)
        self._plans = self._load(ctx) if self._explicit() or not self._can_plan(ctx) else None

    def _plan_from_file(self, ctx: Context) -> dict[str, tuple[Any, Any]] | None:
        if not self._explicit() and self._can_plan(ctx):
            return None
        plans = self._plans if self._plans is not None else self._load(ctx)
        to = self.args.get("to")
        if to and any(_at(ctx.cell, p, -1) for p in plans):
            return {}                                          # already there
        starting = [p for p in plans if _at(ctx.cell, p, 0)] if to else plans
        if not starting:
            return None
        self._to = str(starting[0].get("to") or "")
        return trajectories_from_plan(starting[0])

    def on_enter(self, ctx: Context) -> None:
        self._to = str(self.args.get("to") or "")
        self._chosen = self._plan_from_file(ctx)
        super().on_enter(ctx)
        if self._chosen is None and not self._can_plan(ctx):
            self._fail_later(f"the hexapods are not where any plan to {self.args.get('to')!r} "
                             "starts (nor in that layout already); a plan file must start at "
                             "the plates' poses: bring them to a layout pose with `cell "
                             "recover`, or run the behaviour on a cell that plans its hexapods")

    def program(self, ctx: Context) -> Callable[[Cell], Any]:
        if self._chosen is None and isinstance(ctx.cell, HexapodPlanner) and self._to:
            return functools.partial(_plan_and_carry, planner=ctx.cell, to=self._to)
        trajectories = self._chosen
        if not trajectories:
            return lambda cell: None
        return lambda cell: programs.reconfigure_hexapods(cell, trajectories)

    def finished(self, ctx: Context, result: Any) -> str:
        if self._to:
            ctx.userdata["layout"] = self._to
            if isinstance(ctx.cell, HexapodPlanner):
                with contextlib.suppress(BadInput):     # a plan's name the layout lacks
                    ctx.cell.set_workpiece(self._to)
        return "done"


class MoveRail(ProgramState):
    """Reposition the robot on its passive rail to ``position`` [m]: latch onto the fixed
    anchor, release the carriage brakes, push the base, engage, unlatch
    (:func:`engine.programs.move_rail`). With ``relative`` the position is a displacement
    from where the carriage is when the state starts. On success userdata ``rail_position``
    is the new position.

    Outcomes: ``done``, ``failed`` (device failure, or a target outside the rail's range).
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "position": ArgSpec("number", doc="carriage position along the rail [m]"),
        "relative": ArgSpec("bool", required=False, default=False,
                            doc="position is a displacement from the current one"),
        "speed": ArgSpec("number", required=False, default=0.1, doc="peak speed [m/s]"),
    }

    def program(self, ctx: Context) -> Callable[[Cell], Any]:
        position = float(self.args["position"])
        if self.arg("relative"):
            position += float(ctx.cell.rail.state().position)
        speed = float(self.arg("speed"))
        return lambda cell: programs.move_rail(cell, position, speed=speed)

    def finished(self, ctx: Context, result: Any) -> str:
        ctx.userdata["rail_position"] = float(ctx.cell.rail.state().position)
        return "done"


class TurnTable(ProgramState):
    """Turn the passive rotary table to index ``index``: latch onto the handle, retract the
    plungers, turn, engage at the index, unlatch (:func:`engine.programs.turn_table`).

    Outcomes: ``done``, ``failed``.
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "index": ArgSpec("integer", doc="table index to turn to"),
    }

    def program(self, ctx: Context) -> Callable[[Cell], Any]:
        index = int(self.args["index"])
        return lambda cell: programs.turn_table(cell, index)


class TaughtReconfiguration(ProgramState):
    """Run a reconfiguration program taught by guidance (thesis 3.2), named by its store entry
    (kind ``reconfiguration``): approach the taught holding location, connect, release the
    brakes, move the part from where it is to the taught final pose, engage, disconnect,
    withdraw (:func:`engine.programs.taught.run_taught`). Re-teaching the entry changes what
    this state does; the behaviour stays as it is. On success userdata ``rail_position``,
    ``table_index`` or ``<hexapod>_top_pose`` is the part's new state.

    Outcomes: ``done``, ``failed`` (device failure, a taught pose the cell cannot reach now, or
    a hexapod path that would leave the leg limits: refused before anything moves).
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "program": ArgSpec("skill", kinds=("reconfiguration",),
                           doc="taught reconfiguration program (cell skills ls)"),
    }

    def __init__(self, name: str, args: Any) -> None:
        super().__init__(name, args)
        self._taught: Any = None

    def program(self, ctx: Context) -> Callable[[Cell], Any]:
        from ...programs.taught import TaughtProgram, run_taught

        name = str(self.args["program"])
        _, version, taught = load_skill(ctx, name)
        if not isinstance(taught, TaughtProgram):
            raise BadInput(f"skill {name!r} is not a taught reconfiguration program")
        self._taught = taught
        return lambda cell: run_taught(cell, taught, name=f"{name} v{version}")

    def finished(self, ctx: Context, result: Any) -> str:
        taught = self._taught
        if taught.part_kind == "rail":
            ctx.userdata["rail_position"] = float(ctx.cell.rail.state().position)
        elif taught.part_kind == "table":
            ctx.userdata["table_index"] = ctx.cell.table.state().index
        else:
            top = ctx.cell.hexapods[taught.part].state().top_pose
            ctx.userdata[f"{taught.part}_top_pose"] = [float(v) for v in top]
        return "done"
