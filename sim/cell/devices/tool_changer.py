"""The pneumatic tool changer (:class:`engine.ports.ToolChanger`): the latch is a fixed constraint.

``lock`` couples the component whose coupling is aligned with the tool frame within
``latch.position_tolerance`` and ``latch.angle_tolerance``; closing the ball clutch pulls the
robot into the exact coupling pose (thesis 3.2: "the tool exchange system is engaged to force
the robot into the final desired pose"), so the arm is set to the IK solution of that pose and
a ``JOINT_FIXED`` constraint with ``latch.max_force`` joins the tool frame and the passive part
(anchor, table handle, hexapod top plate, trolley). A tool is attached kinematically: it
follows the tool frame (its mass is not part of the arm's dynamics; no dynamic step runs while
a tool is mounted unless ``physics.kinematic_free_space`` is false).
"""

from __future__ import annotations

from engine.errors import DeviceFault
from engine.interlocks import CHANGER, Offset, check_latch_change, check_unlock
from engine.ports import ToolChangerState
from sim.conventions import pose7_from_transform
from sim.robot.errors import IKError

from ..core import CellCore
from ..poses import alignment_error


class SimToolChanger:
    """See :class:`engine.ports.ToolChanger`."""

    def __init__(self, core: CellCore) -> None:
        self._c = core

    def state(self) -> ToolChangerState:
        """Latch, air and what is attached."""
        return self._c.changer_state()

    def set_air(self, on: bool) -> None:
        """Switch the compressed air."""
        c = self._c
        if bool(on) != c.air:
            c.air = bool(on)
            c.emit(CHANGER, "air", f"tool changer: air {'on' if on else 'off'}", on=bool(on))

    def lock(self) -> None:
        """Close the latch; couples the aligned part (module docstring)."""
        c = self._c
        with c.refusals():
            check_latch_change("lock", c.changer_state(), c.arm_state())
        if c.locked:
            return
        if c.faults.take("lock_fails", CHANGER):
            c.emit(CHANGER, "fault", "tool changer: the latch did not close (injected "
                                     "lock_fails)", "error", fault="lock_fails")
            raise DeviceFault("tool changer: the latch did not close; check the air pressure "
                              "and the coupling, then lock again", device=CHANGER)
        name, d, a = c.aligned_part()
        pos_tol, ang_tol = c.latch_tol
        if name and d <= pos_tol and a <= ang_tol:
            target = c.coupling(name)
            q_now, _ = c.robot.joint_states()
            try:
                q = c.ik(target, q_now)
            except IKError:
                q = q_now
            c.robot.reset_joints(q)
            if c.kind_of(name) != "tool":
                tool = c.robot.link_index(c.robot.tool_link)
                c.latch_constraint = c.world.fix((c.robot.body_id, tool), self._child(name),
                                                 target, c.latch_force)
            c.attached = name
            if c.kind_of(name) == "tool":
                c.tool_on_flange = name
                c.follow_attachments()
            d_after, a_after = alignment_error(c.tool2world(), target)
            c.emit(CHANGER, "latched", f"tool changer: latched onto {name} (offset {1000 * d:.2f}"
                                       f" mm, {a:.4f} rad before closing)", distance=d, angle=a,
                   residual=d_after, tolerance=[pos_tol, ang_tol])
        else:
            c.emit(CHANGER, "locked_empty", "tool changer: latch closed with nothing aligned"
                   + (f" (nearest {name}: {1000 * d:.1f} mm, {a:.3f} rad; tolerance "
                      f"{1000 * pos_tol:.1f} mm, {ang_tol:.3f} rad)" if name else ""),
                   nearest=name, distance=d, angle=a)
        c.locked = True

    def _child(self, name: str) -> tuple[int, int] | None:
        c = self._c
        kind = c.kind_of(name)
        if kind == "table_handle":
            return (c.scene.table, c.scene.table_handle_link)
        if kind == "hexapod":
            return (c.hexapods[name].bodies.plate, -1)
        if kind == "tool":
            return (c.scene.tools[name], -1)
        return None  # rail anchor, trolley: fixed in the world

    def unlock(self) -> None:
        """Open the latch (refused for an undocked tool or a free passive part)."""
        c = self._c
        held = c.attachment()
        dock = None
        if held.kind == "tool":
            dock = Offset(f"slot_{held.name}",
                          *alignment_error(c.tool_coupling(held.name), c.slot2world[held.name]),
                          c.latch_tol)
        with c.refusals():
            check_unlock(c.changer_state(), c.arm_state(), held, dock)
        if not c.locked:
            return
        name = c.attached
        kind = c.kind_of(name)
        if c.latch_constraint is not None:
            c.world.remove_constraint(c.latch_constraint)
            c.latch_constraint = None
        if kind == "tool":
            c.world.set_base_pose(c.scene.tools[name], pose7_from_transform(c.slot2world[name]))
            c.tool_on_flange = ""
        c.attached = ""
        c.locked = False
        c.emit(CHANGER, "unlatched", f"tool changer: opened{f' (released {name})' if name else ''}",
               released=name)
