"""Test states (scripted, deterministic) and helpers for the behaviour tests.

These are test doubles of *states* written against the real ports; the cell is the real fake
cell (:mod:`engine.fake`) and the store a real store in ``tmp_path``.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from engine.behaviours import control
from engine.behaviours.format import load_tree
from engine.behaviours.schema import Behaviour
from engine.behaviours.state import ArgSpec, Context, State
from engine.errors import DeviceFault
from engine.ports import Motion, MotionStatus
from engine.store import Database


class Step(State):
    """``done`` after ``ticks`` ticks (default 1)."""

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "ticks": ArgSpec("integer", required=False, default=1)}

    def on_enter(self, ctx: Context) -> None:
        self.n = 0

    def update(self, ctx: Context) -> str | None:
        self.n += 1
        return "done" if self.n >= int(self.args.get("ticks") or 1) else None


class Choose(State):
    """Reports its ``pick`` argument at once."""

    OUTCOMES = ("yes", "no")
    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "pick": ArgSpec("enum", choices=("yes", "no", "failed"), required=False,
                        default="yes")}

    def update(self, ctx: Context) -> str | None:
        return str(self.args.get("pick") or "yes")


class Poll(State):
    """Loop-safe: ``again`` until userdata ``n`` reaches ``times``, then ``done``."""

    LOOP_SAFE = True
    OUTCOMES = ("again", "done")
    ARGS: ClassVar[dict[str, ArgSpec]] = {"times": ArgSpec("integer")}

    def update(self, ctx: Context) -> str | None:
        ctx.userdata["n"] = ctx.userdata.get("n", 0) + 1
        return "done" if ctx.userdata["n"] >= int(self.args["times"]) else "again"


class Fault(State):
    """A device fault on entry (becomes ``failed``)."""

    def on_enter(self, ctx: Context) -> None:
        raise DeviceFault("gripper slipped", device="gripper")


class Boom(State):
    """A bug: raises a plain exception."""

    def update(self, ctx: Context) -> str | None:
        raise RuntimeError("boom")


class Ask(State):
    """Asks the operator (like the library's confirm)."""

    OUTCOMES = ("confirmed", "rejected")
    ARGS: ClassVar[dict[str, ArgSpec]] = {"message": ArgSpec("text")}

    def on_enter(self, ctx: Context) -> None:
        self.rid = ctx.operator.request_confirmation(str(self.args["message"]))

    def update(self, ctx: Context) -> str | None:
        a = ctx.operator.answer(self.rid)
        return None if a is None else "confirmed" if a else "rejected"


class MoveToSkill(State):
    """Moves the arm to the joint_pose skill ``skill`` in 1 s (reads the store by name)."""

    ARGS: ClassVar[dict[str, ArgSpec]] = {"skill": ArgSpec("skill", kinds=("joint_pose",))}

    def on_enter(self, ctx: Context) -> None:
        _, _, q = ctx.skills.load(str(self.args["skill"]))
        q0 = ctx.cell.arm.state().q
        t = np.linspace(0.0, 1.0, 21)
        path = q0 + (np.asarray(q, dtype=float) - q0) * (t / 1.0)[:, None]
        self.motion: Motion = ctx.cell.arm.follow_joint_trajectory(t, path)

    def update(self, ctx: Context) -> str | None:
        st = self.motion.status
        if st is MotionStatus.RUNNING:
            return None
        if st is MotionStatus.FAILED and self.motion.error is not None:
            raise self.motion.error
        return "done"

    def preempt(self, ctx: Context) -> None:
        self.motion.cancel()


class Reconfigure(State):
    """Latches onto hexapod H1, releases its brakes and pushes it for 10 s, then brakes.

    ``careless: true`` leaves the brakes released on preempt (the executor must fix it).
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "careless": ArgSpec("bool", required=False, default=False)}

    def on_enter(self, ctx: Context) -> None:
        c = ctx.cell
        self.phase = "approach"
        target = {x.name: x for x in c.components()}["H1"].coupling
        self.motion = self._line(ctx, target, 1.0)

    def _line(self, ctx: Context, goal: np.ndarray, seconds: float) -> Motion:
        p0 = ctx.cell.arm.state().tool_pose
        t = np.linspace(0.0, seconds, 41)
        poses = np.array([p0 + (goal - p0) * s for s in t / seconds])
        return ctx.cell.arm.follow_cartesian_trajectory(t, poses)

    def update(self, ctx: Context) -> str | None:
        c = ctx.cell
        if self.motion.status is MotionStatus.RUNNING:
            return None
        if self.phase == "approach":
            c.tool_changer.set_air(True)
            c.tool_changer.lock()
            c.hexapods["H1"].release_brakes()
            goal = c.arm.state().tool_pose.copy()
            goal[2] += 0.03
            self.phase = "push"
            self.motion = self._line(ctx, goal, 10.0)
            return None
        c.hexapods["H1"].engage_brakes()
        return "done"

    def progress(self) -> float | None:
        return float(self.motion.progress)

    def preempt(self, ctx: Context) -> None:
        self.motion.cancel()
        if not self.args.get("careless"):
            ctx.cell.hexapods["H1"].engage_brakes()


def sender(db: Database) -> type[State]:
    """A state class that sends a supervision command to its own run on entry, then reports
    ``done`` after ``ticks`` ticks (never, when ``ticks`` is 0)."""

    class Sender(State):
        ARGS: ClassVar[dict[str, ArgSpec]] = {
            "command": ArgSpec("text"), "arg": ArgSpec("text", required=False, default=""),
            "ticks": ArgSpec("integer", required=False, default=0)}

        def on_enter(self, ctx: Context) -> None:
            self.n = 0
            control.send_command(db, ctx.cell.name, "", str(self.args["command"]),
                                 str(self.args.get("arg") or ""), user="tester")

        def update(self, ctx: Context) -> str | None:
            self.n += 1
            ticks = int(self.args.get("ticks") or 0)
            return "done" if ticks and self.n >= ticks else None

    return Sender


def registry(db: Database | None = None) -> dict[str, type[State]]:
    """The test states by type name."""
    reg: dict[str, type[State]] = {"step": Step, "choose": Choose, "poll": Poll,
                                   "fault": Fault, "boom": Boom, "ask": Ask,
                                   "move_to_skill": MoveToSkill, "reconfigure": Reconfigure}
    if db is not None:
        reg["send"] = sender(db)
    return reg


def write(folder: Path, name: str, text: str) -> Path:
    """Write ``text`` (dedented) as ``folder/name.yaml``."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.yaml"
    path.write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")
    return path


def tree(folder: Path, name: str, text: str, **subs: str) -> Behaviour:
    """Write a behaviour (and sub-behaviours) and load it."""
    for sub, body in subs.items():
        write(folder, sub, body)
    return load_tree(write(folder, name, text))


def kinds(entries: list[dict[str, Any]]) -> list[str]:
    """The ``kind`` of each journal entry."""
    return [str(e["kind"]) for e in entries]
