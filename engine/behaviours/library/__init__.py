"""The state library: every state type a behaviour file may name (issue 6, item 3).

:data:`STATE_TYPES` maps the ``type:`` of a state in a behaviour YAML file to its class. It is
plain data; nothing is looked up by string at run time beyond this table. Each class documents
its lifecycle, arguments (:class:`~engine.behaviours.state.ArgSpec`, with the skill kinds it
accepts) and outcomes (``failed`` always included).

=========================  =====================================  ==========================
type                       class                                  outcomes
=========================  =====================================  ==========================
``move_joint_pose``        :class:`motion.MoveJointPose`          done
``move_cartesian_pose``    :class:`motion.MoveCartesianPose`      done
``ptp_move``               :class:`motion.PtpMove`                done
``play_skill``             :class:`motion.PlaySkill`              done
``gripper_open``           :class:`tools.GripperOpen`             done
``gripper_close``          :class:`tools.GripperClose`            done, empty
``exchange_fingertips``    :class:`tools.ExchangeFingertips`      done
``pick_tool``              :class:`tools.PickTool`                done
``place_tool``             :class:`tools.PlaceTool`               done
``tool_changer``           :class:`tools.ToolChangerCommand`      done, nothing_attached
``screw``                  :class:`tools.RunScrewProgram`         done
``reconfigure_hexapods``   :class:`reconfiguration.               done
                           ReconfigureHexapods`
``move_rail``              :class:`reconfiguration.MoveRail`      done
``turn_table``             :class:`reconfiguration.TurnTable`     done
``taught_program``         :class:`reconfiguration.               done
                           TaughtReconfiguration`
``recover``                :class:`recovery.Recover`              done
``wait``                   :class:`flow.Wait`                     done
``confirm``                :class:`flow.Confirm`                  confirmed, rejected
``set_userdata``           :class:`flow.SetUserdata`              done
``measure``                :class:`flow.Measure`                  ok, nok
=========================  =====================================  ==========================

Every outcome list above also has ``failed``.

Non-blocking by construction: device actions that take time return a
:class:`~engine.ports.Motion` that ``update`` polls (:class:`~._base.MotionState`); the
blocking reconfiguration and tool programs of :mod:`engine.programs` (pick/place tool, rail,
table, hexapods) run as coroutines in a hand-off worker thread (:class:`ProgramRunner`,
:class:`~._base.ProgramState`): each ``update`` lets the program run to its next
``cell.clock.sleep`` and returns, so the program advances one executor tick at a time, the
executor keeps owning the clock, and a preempt stops the program at its next tick.
"""

from __future__ import annotations

from ..state import State
from ._runner import ProgramCancelled, ProgramRunner
from .flow import Confirm, Measure, SetUserdata, Wait
from .motion import MoveCartesianPose, MoveJointPose, PlaySkill, PtpMove
from .reconfiguration import (
    MoveRail,
    ReconfigureHexapods,
    TaughtReconfiguration,
    TurnTable,
    check_plan,
    check_plans,
    read_plans,
)
from .recovery import Recover
from .tools import (
    ExchangeFingertips,
    GripperClose,
    GripperOpen,
    PickTool,
    PlaceTool,
    RunScrewProgram,
    ToolChangerCommand,
)

#: Type name in a behaviour file -> state class.
STATE_TYPES: dict[str, type[State]] = {
    "move_joint_pose": MoveJointPose,
    "move_cartesian_pose": MoveCartesianPose,
    "ptp_move": PtpMove,
    "play_skill": PlaySkill,
    "gripper_open": GripperOpen,
    "gripper_close": GripperClose,
    "exchange_fingertips": ExchangeFingertips,
    "pick_tool": PickTool,
    "place_tool": PlaceTool,
    "tool_changer": ToolChangerCommand,
    "screw": RunScrewProgram,
    "reconfigure_hexapods": ReconfigureHexapods,
    "move_rail": MoveRail,
    "turn_table": TurnTable,
    "taught_program": TaughtReconfiguration,
    "recover": Recover,
    "wait": Wait,
    "confirm": Confirm,
    "set_userdata": SetUserdata,
    "measure": Measure,
}

__all__ = ["STATE_TYPES", "Confirm", "ExchangeFingertips", "GripperClose", "GripperOpen",
           "Measure", "MoveCartesianPose", "MoveJointPose", "MoveRail", "PickTool", "PlaceTool",
           "PlaySkill", "ProgramCancelled", "ProgramRunner", "PtpMove", "ReconfigureHexapods",
           "Recover", "RunScrewProgram", "SetUserdata", "TaughtReconfiguration", "TurnTable",
           "ToolChangerCommand", "Wait",
           "check_plan", "check_plans", "read_plans"]
