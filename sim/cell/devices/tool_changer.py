"""The pneumatic tool changer (:class:`engine.ports.ToolChanger`): a view of the latch.

``lock`` couples the part whose coupling is aligned with the tool frame within
``latch.position_tolerance`` and ``latch.angle_tolerance`` (:meth:`sim.cell.parts.
PartRegistry.aligned`); closing the ball clutch pulls the robot into the exact coupling pose
(thesis 3.2: "the tool exchange system is engaged to force the robot into the final desired
pose"), so the arm is set to the IK solution of that pose and the part attaches itself
(:meth:`sim.cell.parts.Part.attach`): a ``JOINT_FIXED`` constraint with ``latch.max_force``
joins the tool frame and a passive part (anchor, table handle, hexapod top plate, trolley); a
tool is mounted kinematically: it follows the tool frame (its mass is not part of the arm's
dynamics; no dynamic step runs while a tool is mounted unless ``physics.kinematic_free_space``
is false).
"""

from __future__ import annotations

from engine.errors import DeviceFault
from engine.interlocks import CHANGER, check_latch_change, check_unlock
from engine.ports import ToolChangerState
from sim.robot.errors import IKError

from ..core import CellCore
from ..poses import alignment_error


class SimToolChanger:
    """See :class:`engine.ports.ToolChanger`; a view of :class:`~sim.cell.parts.Latch`."""

    def __init__(self, core: CellCore) -> None:
        self._c = core
        self._latch = core.latch

    def state(self) -> ToolChangerState:
        """Latch, air and what is attached."""
        return self._latch.state()

    def set_air(self, on: bool) -> None:
        """Switch the compressed air."""
        latch = self._latch
        if bool(on) != latch.air:
            latch.air = bool(on)
            self._c.emit(CHANGER, "air", f"tool changer: air {'on' if on else 'off'}",
                         on=bool(on))

    def lock(self) -> None:
        """Close the latch; couples the aligned part (module docstring)."""
        c, latch = self._c, self._latch
        with c.refusals():
            check_latch_change("lock", latch.state(), c.arm_state())
        if latch.locked:
            return
        if c.faults.take("lock_fails", CHANGER):
            c.emit(CHANGER, "fault", "tool changer: the latch did not close (injected "
                                     "lock_fails)", "error", fault="lock_fails")
            raise DeviceFault("tool changer: the latch did not close; check the air pressure "
                              "and the coupling, then lock again", device=CHANGER)
        part, d, a = c.parts.aligned(c.tool2world())
        pos_tol, ang_tol = latch.tolerance
        if part is not None and latch.within(d, a):
            target = part.coupling2world()
            q_now, _ = c.robot.joint_states()
            try:
                q = c.ik(target, q_now)
            except IKError:
                q = q_now
            c.robot.reset_joints(q)
            latch.couple(part, target)
            d_after, a_after = alignment_error(c.tool2world(), target)
            c.emit(CHANGER, "latched", f"tool changer: latched onto {part.name} (offset "
                                       f"{1000 * d:.2f} mm, {a:.4f} rad before closing)",
                   distance=d, angle=a, residual=d_after, tolerance=[pos_tol, ang_tol])
        else:
            name = "" if part is None else part.name
            c.emit(CHANGER, "locked_empty", "tool changer: latch closed with nothing aligned"
                   + (f" (nearest {name}: {1000 * d:.1f} mm, {a:.3f} rad; tolerance "
                      f"{1000 * pos_tol:.1f} mm, {ang_tol:.3f} rad)" if name else ""),
                   nearest=name, distance=d, angle=a)
        latch.close()

    def unlock(self) -> None:
        """Open the latch (refused for an undocked tool or a free passive part)."""
        c, latch = self._c, self._latch
        part = latch.part if latch.locked else None
        dock = None if part is None else part.dock_offset(latch.tolerance)
        with c.refusals():
            check_unlock(latch.state(), c.arm_state(), latch.attachment(), dock)
        if not latch.locked:
            return
        name = latch.attached
        latch.open()
        c.emit(CHANGER, "unlatched", f"tool changer: opened{f' (released {name})' if name else ''}",
               released=name)
