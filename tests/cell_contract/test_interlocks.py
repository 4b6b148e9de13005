"""The interlocks of engine/interlocks.py: each refused with a clear error, nothing changed.

``test_every_implementation_refuses_alike`` runs one table of refused actions (:data:`CASES`,
every rule) on each implementation and on the scripted fake as the reference: the same action
is refused with the same exception class, the same device and the same message (the measured
numbers and the protective-stop reason a message quotes aside), it is recorded as an interlock
event, nothing moved or changed, and the cell is left safe.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from engine.errors import DeviceError, InterlockError, ProtectiveStop
from engine.fake import default_fake_cell
from engine.ports import Cell, MotionStatus, ScrewProgram
from engine.programs import pick_tool
from engine.programs.passive import rotated_about

from .helpers import (
    assert_safe,
    first_hexapod,
    hold_pose_path,
    latch_onto,
    run,
    unlatch_and_withdraw,
)

# --- one table of refused actions, compared across implementations ---------------------------


@dataclass(frozen=True)
class Case:
    """An action every implementation must refuse, after ``setup``, by the rule whose message
    contains ``says``.

    ``released`` names the parts the setup leaves released on purpose (held by the latch);
    ``moving`` says the setup leaves a motion running (it is stopped after the check).
    """

    name: str
    says: str
    setup: Callable[[Cell], Any]
    action: Callable[[Cell], Any]
    released: tuple[str, ...] = ()
    moving: bool = False


def _nothing(cell: Cell) -> None:
    return None


def _start_motion(cell: Cell) -> None:
    """A slow free-space joint motion, left running (no time passes before the action)."""
    q0 = cell.arm.state().q
    cell.arm.follow_joint_trajectory([0.0, 2.0], [q0, q0 + np.array([0, 0, 0, 0, 0, 0, 0.05])])
    assert cell.arm.state().moving


def _latched(kind: str, *, release: bool = False) -> Callable[[Cell], None]:
    def setup(cell: Cell) -> None:
        name = latch_onto(cell, kind, first_hexapod(cell) if kind == "hexapod" else "")
        if release:
            if kind == "rail_anchor":
                cell.rail.release_brakes()
            elif kind == "table_handle":
                cell.table.retract_plungers()
            else:
                cell.hexapods[name].release_brakes()
    return setup


def _pushing_the_rail(cell: Cell) -> None:
    """Latched onto the rail anchor, brakes released, a push just started."""
    _latched("rail_anchor", release=True)(cell)
    p0 = cell.arm.state().tool_pose
    goal = p0.copy()
    goal[0] -= 0.05
    cell.arm.follow_cartesian_trajectory(*hold_pose_path(p0, goal, 2.0))
    assert cell.arm.state().moving


def _stopped_on_hexapod(cell: Cell) -> None:
    """Latched onto a hexapod whose leg limit stopped the arm (brakes engaged again)."""
    name = first_hexapod(cell)
    latch_onto(cell, "hexapod", name)
    cell.hexapods[name].release_brakes()
    p0 = cell.arm.state().tool_pose
    goal = p0.copy()
    goal[2] += 0.2
    assert run(cell, *hold_pose_path(p0, goal, 3.0)).status is MotionStatus.FAILED
    assert cell.arm.state().protective_stop


def _table_between_indices(cell: Cell) -> None:
    latch_onto(cell, "table_handle")
    cell.table.retract_plungers()
    st = cell.status()["table"]
    t = np.linspace(0.0, 1.0, 51)
    s = 10 * t**3 - 15 * t**4 + 6 * t**5
    poses = rotated_about(cell.arm.state().tool_pose, np.asarray(st["centre"], dtype=float),
                          np.asarray(st.get("axis", [0, 0, 1]), dtype=float), 0.2 * s)
    assert run(cell, t, poses).status is MotionStatus.SUCCEEDED
    assert cell.table.state().index is None


def _air_off_latched(cell: Cell) -> None:
    latch_onto(cell, "rail_anchor")
    cell.tool_changer.set_air(False)


def _gravity_compensation(cell: Cell) -> None:
    cell.arm.set_gravity_compensation(True)


def _gravity_compensation_on_rail(cell: Cell) -> None:
    latch_onto(cell, "rail_anchor")
    cell.arm.set_gravity_compensation(True)


def _gripper_closing(cell: Cell) -> None:
    pick_tool(cell, "gripper")
    cell.gripper.close()


def _line_up(cell: Cell) -> Any:
    p0 = cell.arm.state().tool_pose
    goal = p0.copy()
    goal[2] += 0.02
    return cell.arm.follow_cartesian_trajectory(*hold_pose_path(p0, goal, 1.0))


def _joint_nudge(cell: Cell) -> Any:
    q0 = cell.arm.state().q
    return cell.arm.follow_joint_trajectory([0.0, 1.0], [q0, q0 + 0.01])


def _release_rail(cell: Cell) -> None:
    cell.rail.release_brakes()


def _release_hexapod(cell: Cell) -> None:
    cell.hexapods[first_hexapod(cell)].release_brakes()


def _unlock(cell: Cell) -> None:
    cell.tool_changer.unlock()


def _lock(cell: Cell) -> None:
    cell.tool_changer.lock()


def _nudge_flange(cell: Cell) -> None:
    cell.arm.guide_cartesian([0.01, 0, 0, 0, 0, 0])


CASES = (
    # 1: brakes and plungers release only while latched onto that part, arm still, no stop
    Case("rail brakes, nothing latched", "latched onto rail_anchor, and it is open",
         _nothing, _release_rail),
    Case("table plungers, latched onto the rail",
         "latched onto table_handle, and it is latched onto rail_anchor",
         _latched("rail_anchor"), lambda c: c.table.retract_plungers()),
    Case("hexapod brakes, nothing latched", "latched onto H1, and it is open",
         _nothing, _release_hexapod),
    Case("rail brakes while the arm moves", "without a protective stop, and the arm moves",
         _pushing_the_rail, _release_rail, released=("rail",), moving=True),
    Case("hexapod brakes after a protective stop", "and a protective stop is active",
         _stopped_on_hexapod, _release_hexapod),
    # 2: a passive part is unlatched only while braked
    Case("unlatch the released rail", "carriage brakes are engaged, and they are released",
         _latched("rail_anchor", release=True), _unlock, released=("rail",)),
    Case("unlatch the retracted table", "index plungers are engaged, and they are released",
         _latched("table_handle", release=True), _unlock, released=("table",)),
    Case("unlatch the released hexapod", "leg brakes are engaged, and they are released",
         _latched("hexapod", release=True), _unlock, released=("H1",)),
    # 3: a tool is unlocked only in its rack slot
    Case("unlock an undocked tool", "only while docked in its rack slot",
         lambda c: pick_tool(c, "gripper"), _unlock),
    # 4: the latch changes only with air and the arm still
    Case("lock without air", "cannot lock: the latch changes only with compressed air",
         lambda c: c.tool_changer.set_air(False), _lock),
    Case("unlock without air", "cannot unlock: the latch changes only with compressed air",
         _air_off_latched, _unlock),
    Case("lock while the arm moves", "cannot lock: the latch changes only while the arm holds",
         _start_motion, _lock, moving=True),
    # 5: guiding only in gravity compensation
    Case("guide joints without gravity compensation", "accepted only in gravity compensation",
         _nothing, lambda c: c.arm.guide_joint(np.full(7, 0.01))),
    Case("guide the flange without gravity compensation",
         "accepted only in gravity compensation", _nothing, _nudge_flange),
    # 6: nothing drags a part that cannot move; a motion needs the arm free
    Case("move latched onto the braked rail", "carriage brakes are engaged, and the motion "
         "would drag it", _latched("rail_anchor"), _line_up),
    Case("guide latched onto the braked rail", "and guiding would drag it",
         _gravity_compensation_on_rail, _nudge_flange),
    Case("move latched onto the plunged table", "index plungers are engaged, and the motion "
         "would drag it", _latched("table_handle"), _joint_nudge),
    Case("move in gravity compensation", "joint trajectory in gravity compensation",
         _gravity_compensation, _joint_nudge),
    Case("move while a motion runs", "a motion is already running", _start_motion, _line_up,
         moving=True),
    Case("move after a protective stop", "trajectory: a protective stop is active",
         _stopped_on_hexapod, _line_up),
    Case("switch gravity compensation while moving", "cannot switch gravity compensation",
         _start_motion, lambda c: c.arm.set_gravity_compensation(True), moving=True),
    # 8: plungers engage only at an index
    Case("plungers between indices", "engage only at an index", _table_between_indices,
         lambda c: c.table.engage_plungers(), released=("table",)),
    # 9: tools act only while mounted and idle; fingertips only at the station
    Case("gripper not mounted", "only while mounted on the tool changer, and the tool changer "
         "is open", _nothing, lambda c: c.gripper.close()),
    Case("screwdriver not mounted", "and the tool changer is latched onto gripper",
         lambda c: pick_tool(c, "gripper"),
         lambda c: c.screwdriver.run(ScrewProgram("torque", target=2.0, limit=30.0))),
    Case("gripper busy", "still busy with its last action", _gripper_closing,
         lambda c: c.gripper.open(), moving=True),
    Case("fingertips away from the station", "must be at the fingertip station",
         lambda c: pick_tool(c, "gripper"), lambda c: c.gripper.exchange_fingertips("standard")),
)

_NUMBER = re.compile(r"-?\d+(?:\.\d+)?")


def _readings(cell: Cell) -> dict[str, Any]:
    """Everything an interlock refusal must leave as it was."""
    arm = cell.arm.state()
    rail, table = cell.rail.state(), cell.table.state()
    return {
        "arm": (arm.q.round(9).tolist(), arm.tool_pose.round(9).tolist(),
                arm.gravity_compensation, arm.moving, arm.protective_stop),
        "tool_changer": cell.tool_changer.state(),
        "rail": (round(rail.position, 9), rail.brakes_engaged),
        "table": (round(table.angle, 9), table.index, table.plungers_engaged),
        "hexapods": {n: (h.state().brakes_engaged, h.state().top_pose.round(9).tolist())
                     for n, h in cell.hexapods.items()},
        "tools": (cell.gripper.state().holding, cell.gripper.state().width,
                  cell.screwdriver.state().running),
    }


def refusal(cell: Cell, case: Case) -> tuple[type[BaseException], str, str]:
    """Run ``case`` on ``cell`` and check the refusal changed nothing and left the cell safe.

    Returns the exception class, the device and the message with its measured numbers
    (``#``) and the protective-stop reason it quotes (``<stop>``) taken out.
    """
    case.setup(cell)
    before = _readings(cell)
    cell.drain_events()
    with pytest.raises(InterlockError) as info:
        case.action(cell)
    err = info.value
    message = str(err)
    assert case.says in message, f"refused by another rule: {message}"
    assert "\n" not in message, "an operator message is one line"
    assert message.startswith(f"{err.device}: "), message
    assert _readings(cell) == before, "a refused action changed the cell"
    refused = [e for e in cell.drain_events() if e.kind == "interlock"]
    assert [(e.device, e.message, e.level) for e in refused] == [(err.device, message,
                                                                   "warning")]
    if case.moving:        # the setup's motion is untouched: stop it, let the tools finish
        cell.arm.stop()
        cell.clock.sleep(0.5)
    assert_safe(cell, except_stuck=case.released)
    stop = cell.arm.state().protective_stop
    if stop:
        message = message.replace(stop, "<stop>")
    return type(err), err.device, _NUMBER.sub("#", message)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_every_implementation_refuses_alike(cell: Cell, case: Case) -> None:
    expected = refusal(default_fake_cell(), case)
    assert refusal(cell, case) == expected


# --- one rule at a time, with what follows the refusal ----------------------------------------


def test_brakes_release_only_while_latched_onto_that_part(cell: Cell) -> None:
    with pytest.raises(InterlockError, match="latched"):
        cell.rail.release_brakes()
    with pytest.raises(InterlockError):
        cell.table.retract_plungers()
    for h in cell.hexapods.values():
        with pytest.raises(InterlockError):
            h.release_brakes()
    assert_safe(cell)
    latch_onto(cell, "rail_anchor")                 # latched, but onto another part
    with pytest.raises(InterlockError):
        cell.table.retract_plungers()
    with pytest.raises(InterlockError):
        cell.hexapods[first_hexapod(cell)].release_brakes()
    assert_safe(cell)


def test_rail_unlatch_only_with_brakes_engaged(cell: Cell) -> None:
    latch_onto(cell, "rail_anchor")
    cell.rail.release_brakes()
    assert not cell.rail.state().brakes_engaged
    with pytest.raises(InterlockError, match="brake"):
        cell.tool_changer.unlock()
    s = cell.tool_changer.state()
    assert s.locked and s.attached
    cell.rail.engage_brakes()
    unlatch_and_withdraw(cell)
    assert cell.tool_changer.state().attached == ""


def test_table_unlatch_only_with_plungers_engaged(cell: Cell) -> None:
    latch_onto(cell, "table_handle")
    cell.table.retract_plungers()
    with pytest.raises(InterlockError, match="plunger"):
        cell.tool_changer.unlock()
    assert cell.tool_changer.state().locked
    cell.table.engage_plungers()
    unlatch_and_withdraw(cell)


def test_hexapod_unlatch_only_with_brakes_engaged(cell: Cell) -> None:
    name = first_hexapod(cell)
    latch_onto(cell, "hexapod", name)
    cell.hexapods[name].release_brakes()
    with pytest.raises(InterlockError):
        cell.tool_changer.unlock()
    assert cell.tool_changer.state().attached == name
    cell.hexapods[name].engage_brakes()
    unlatch_and_withdraw(cell)


def test_plungers_engage_only_at_an_index(cell: Cell) -> None:
    latch_onto(cell, "table_handle")
    cell.table.retract_plungers()
    st = cell.status()["table"]
    centre = np.asarray(st["centre"], dtype=float)
    axis = np.asarray(st.get("axis", [0, 0, 1]), dtype=float)
    t = np.linspace(0.0, 1.0, 51)
    s = 10 * t**3 - 15 * t**4 + 6 * t**5
    poses = rotated_about(cell.arm.state().tool_pose, centre, axis, 0.2 * s)
    assert run(cell, t, poses).status is MotionStatus.SUCCEEDED
    assert cell.table.state().index is None
    with pytest.raises(InterlockError, match="index"):
        cell.table.engage_plungers()
    assert not cell.table.state().plungers_engaged
    assert run(cell, t, rotated_about(cell.arm.state().tool_pose, centre, axis,
                                       -0.2 * s)).status is MotionStatus.SUCCEEDED
    cell.table.engage_plungers()
    assert cell.table.state().plungers_engaged


def test_tool_unlocked_only_when_docked(cell: Cell) -> None:
    pick_tool(cell, "gripper")
    with pytest.raises(InterlockError, match="dock"):
        cell.tool_changer.unlock()
    assert cell.tool_changer.state().attached == "gripper"


def test_tool_changer_changes_state_only_with_air(cell: Cell) -> None:
    cell.tool_changer.set_air(False)
    with pytest.raises(InterlockError, match="air"):
        cell.tool_changer.lock()
    assert not cell.tool_changer.state().locked
    latch_onto(cell, "rail_anchor")
    cell.tool_changer.set_air(False)
    with pytest.raises(InterlockError, match="air"):
        cell.tool_changer.unlock()
    assert cell.tool_changer.state().locked
    cell.tool_changer.set_air(True)
    unlatch_and_withdraw(cell)


def test_guiding_only_in_gravity_compensation(cell: Cell) -> None:
    q0 = cell.arm.state().q
    with pytest.raises(InterlockError, match="gravity compensation"):
        cell.arm.guide_joint(np.full(7, 0.01))
    with pytest.raises(InterlockError, match="gravity compensation"):
        cell.arm.guide_cartesian([0.01, 0, 0, 0, 0, 0])
    assert np.allclose(cell.arm.state().q, q0)
    cell.arm.set_gravity_compensation(True)
    p0 = cell.arm.state().tool_pose
    cell.arm.guide_cartesian([0.01, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert np.linalg.norm(cell.arm.state().tool_pose[:3] - p0[:3] - [0.01, 0, 0]) < 2e-3
    q1 = cell.arm.state().q
    cell.arm.guide_joint([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.02])
    assert cell.arm.state().q[6] == pytest.approx(q1[6] + 0.02, abs=2e-3)
    cell.arm.set_gravity_compensation(False)


def test_no_motion_drags_a_braked_part(cell: Cell) -> None:
    latch_onto(cell, "rail_anchor")
    p0 = cell.arm.state().tool_pose
    goal = p0.copy()
    goal[0] -= 0.05
    t, poses = hold_pose_path(p0, goal, 1.0)
    with pytest.raises(InterlockError, match="drag|brak"):
        cell.arm.follow_cartesian_trajectory(t, poses)
    cell.arm.set_gravity_compensation(True)
    with pytest.raises(InterlockError):
        cell.arm.guide_cartesian([0.01, 0, 0, 0, 0, 0])
    cell.arm.set_gravity_compensation(False)
    assert np.allclose(cell.arm.state().tool_pose[:3], p0[:3], atol=1e-4)
    assert cell.rail.state().brakes_engaged
    unlatch_and_withdraw(cell)


def test_hexapod_leg_limit_is_a_protective_stop(cell: Cell) -> None:
    name = first_hexapod(cell)
    latch_onto(cell, "hexapod", name)
    cell.hexapods[name].release_brakes()
    p0 = cell.arm.state().tool_pose
    goal = p0.copy()
    goal[2] += 0.2
    motion = run(cell, *hold_pose_path(p0, goal, 3.0))
    assert motion.status is MotionStatus.FAILED
    assert isinstance(motion.error, ProtectiveStop)
    assert cell.arm.state().protective_stop
    assert cell.hexapods[name].state().min_margin > -5e-3      # stopped at the limit
    assert_safe(cell)
    with pytest.raises(DeviceError):                 # no motion until reset
        run(cell, *hold_pose_path(cell.arm.state().tool_pose, p0, 1.0))
    cell.arm.reset_protective_stop()
    assert cell.arm.state().protective_stop == ""
    unlatch_and_withdraw(cell)


def test_velocity_limit_refused_before_moving(cell: Cell) -> None:
    q0 = cell.arm.state().q
    q = np.stack([q0, q0 + np.array([0.5, 0, 0, 0, 0, 0, 0])])
    with pytest.raises(DeviceError):
        cell.arm.follow_joint_trajectory([0.0, 0.01], q)
    assert np.allclose(cell.arm.state().q, q0)
    assert not cell.arm.state().moving


def test_trajectory_must_start_at_the_current_state(cell: Cell) -> None:
    q0 = cell.arm.state().q
    q = np.stack([q0 + 0.1, q0 + 0.1])
    with pytest.raises(DeviceError):
        cell.arm.follow_joint_trajectory([0.0, 1.0], q)
    withdraw_goal = cell.arm.state().tool_pose.copy()
    withdraw_goal[2] += 0.1
    with pytest.raises(DeviceError):
        cell.arm.follow_cartesian_trajectory([0.0, 1.0], [withdraw_goal, withdraw_goal])
    assert not cell.arm.state().moving
