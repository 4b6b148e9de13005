"""Hand guiding of a released passive part in the simulated cell (thesis 3.2).

The thesis teaches a reconfiguration by guiding: the robot latches onto the part's coupling
(wrist switch 2), the brakes (plungers) are released, the operator guides the passive part in
gravity compensation to the desired pose and engages the brakes. In the simulated cell such a
nudge is **kinematic**, like free hand guiding: :func:`guide_part` asks the part what the
Cartesian nudge does to it (:meth:`sim.cell.parts.BrakedPart.guide_step`: the rail carriage
slides by the nudge's component along the rail, the table turns by its tangential arc, a
hexapod's top plate follows the flange), checks rule 10 (the part stays within its limits
along the whole nudge, :func:`engine.interlocks.check_guided_nudge`), moves the part and
re-solves the arm by IK so the flange stays on the part's coupling. Refused (rule 10), out of
the arm's reach or past a joint limit, nothing moves; a client that keeps sending a refused
nudge gets each refusal in its reply, while the event log counts them
(:class:`engine.interlocks.RefusalTally`: one "interlock" event, then "refused ×N"). The
part's measured state is the moved state at once; the motors hold the new configuration when
time passes (the cell steps dynamics while latched onto a free part, :mod:`sim.cell.stepper`),
so the latch constraint is satisfied where the nudge left it. A "guided" device event is
recorded at most once per noticeable change (:meth:`~sim.cell.parts.BrakedPart.guided_event`),
not once per nudge.

Joint nudges are refused while latched onto a released part (rule 10,
:func:`engine.interlocks.check_joint_guide`): the part follows the flange, and a joint nudge
would pull the flange off the coupling.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from engine.errors import DeviceError
from engine.interlocks import ARM, check_guided_nudge, tallied_refusals
from sim.robot.errors import IKError

from ..core import CellCore
from ..parts import BrakedPart

FloatArray = NDArray[np.float64]

#: Largest joint change of one guiding nudge latched onto a part [rad]: a larger one means the
#: IK jumped to another branch (the arm would not follow the hand like that).
MAX_JOINT_STEP = 0.3


def guide_part(core: CellCore, part: BrakedPart, twist: FloatArray) -> None:
    """Guide the released ``part`` the flange is latched onto by the nudge ``twist`` (6,)
    ``[dx, dy, dz, rx, ry, rz]`` (world, m and rad); see the module docstring.

    Raises
    ------
    InterlockError
        Rule 10 (recorded as a device event; repeated refusals at one limit are counted into
        few events, :class:`engine.interlocks.RefusalTally`); nothing moved.
    DeviceError
        The arm cannot follow the part's coupling (reach, joint limits); nothing moved.
    """
    step = part.guide_step(twist)
    if step.limit is not None:
        with tallied_refusals(core.nudge_refusals, core.emit, core.time, step.limit.limit):
            check_guided_nudge(part.passive_part(), step.limit)
    else:
        core.nudge_refusals.flush(core.emit)
    q, _ = core.robot.joint_states()
    step.apply()
    try:
        q_new = core.model.inverse_kinematics(
            np.linalg.inv(core.base2world()) @ part.coupling2world(), q)
    except IKError as exc:
        step.undo()
        raise DeviceError(f"arm: cannot follow {part.name} there: the arm cannot reach its "
                          f"coupling ({exc}); nothing moved: guide it back the other way",
                          device=ARM) from None
    jump = float(np.max(np.abs(q_new - q)))
    if jump > MAX_JOINT_STEP:
        step.undo()
        raise DeviceError(f"arm: cannot follow {part.name} there: the arm would have to "
                          f"change its configuration ({jump:.2f} rad in one nudge, at most "
                          f"{MAX_JOINT_STEP} rad); nothing moved: guide it in smaller steps "
                          f"or another way", device=ARM)
    core.reset_arm(q_new)
    if core.stepping_dynamic:
        core.configure_motors()
    message = part.guided_event()
    if message is not None:
        core.emit(part.device, "guided", message)
