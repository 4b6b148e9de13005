"""The interlock policy (engine.interlocks) over random device states.

Each property states when an action is allowed as one boolean formula over the states, written
independently of the checks, and checks that the policy refuses exactly the other states, with
an InterlockError naming the refusing device in a one-line operator message.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from engine.errors import InterlockError
from engine.interlocks import (
    ARM,
    CHANGER,
    TABLE,
    Attachment,
    LimitMargin,
    Offset,
    PassivePart,
    check_engage_plungers,
    check_fingertip_exchange,
    check_gravity_compensation_switch,
    check_guide,
    check_guided_nudge,
    check_joint_guide,
    check_latch_change,
    check_motion,
    check_release,
    check_tool_usable,
    check_unlock,
    hexapod_part,
    index_at,
    nearest_index,
    rail_part,
    table_part,
)
from engine.ports import ArmState, GripperState, TableState, ToolChangerState

NAMES = ("", "rail_anchor", "table_handle", "H1", "H2", "gripper", "screwdriver", "trolley")

arm_states = st.builds(
    lambda gc, moving, stop: ArmState(q=np.zeros(7), qd=np.zeros(7), tau=np.zeros(7),
                                      tool_pose=np.array([0.0, 0, 0, 1, 0, 0, 0]),
                                      gravity_compensation=gc, moving=moving,
                                      protective_stop=stop),
    st.booleans(), st.booleans(), st.sampled_from(["", "collision", "H1: leg 3 too long"]))
changers = st.builds(ToolChangerState, locked=st.booleans(), air=st.booleans(),
                     attached=st.sampled_from(NAMES))
parts = st.one_of(st.builds(rail_part, st.booleans()), st.builds(table_part, st.booleans()),
                  st.builds(hexapod_part, st.sampled_from(["H1", "H2"]), st.booleans()))
attachments = st.one_of(st.just(Attachment()), st.builds(Attachment.passive, parts),
                        st.builds(Attachment.tool, st.sampled_from(["gripper", "screwdriver"])),
                        st.builds(Attachment.fixed, st.sampled_from(["trolley", "fixture"])))
offsets = st.builds(Offset, st.sampled_from(["slot_gripper", "fingertip_station"]),
                    st.floats(0.0, 0.1), st.floats(0.0, 0.5),
                    st.tuples(st.floats(1e-4, 0.01), st.floats(1e-3, 0.1)))
angles = st.floats(-10.0, 10.0)
index_sets = st.lists(st.floats(-np.pi, np.pi), min_size=1, max_size=5)


def refusal(check: Callable[[], None]) -> InterlockError | None:
    """The InterlockError ``check`` raises, None when it returns."""
    try:
        check()
    except InterlockError as err:
        return err
    return None


def assert_operator_message(err: InterlockError, device: str) -> None:
    """One line, prefixed by the refusing device, saying what to do."""
    message = str(err)
    assert err.device == device
    assert message.startswith(f"{device}: ") and "\n" not in message
    assert message.endswith(" first"), message


@given(parts, changers, arm_states)
def test_release_is_allowed_iff_latched_onto_that_part_with_the_arm_still(
        part: PassivePart, changer: ToolChangerState, arm: ArmState) -> None:
    allowed = (changer.locked and changer.attached == part.coupling and not arm.moving
               and not arm.protective_stop)
    err = refusal(lambda: check_release(part, changer, arm))
    assert (err is None) == allowed
    if err is not None:
        assert_operator_message(err, part.device)
        assert part.holding in str(err)


@given(changers, arm_states, attachments, offsets)
def test_unlock_is_allowed_iff_air_still_docked_and_braked(
        changer: ToolChangerState, arm: ArmState, held: Attachment, dock: Offset) -> None:
    docked = dock.distance <= dock.tolerance[0] and dock.angle <= dock.tolerance[1]
    allowed = (changer.air and not arm.moving and (held.kind != "tool" or docked)
               and (held.part is None or held.part.engaged))
    err = refusal(lambda: check_unlock(changer, arm, held, dock))
    assert (err is None) == allowed
    if err is not None:
        assert_operator_message(err, CHANGER)


@given(st.sampled_from(["lock", "unlock"]), changers, arm_states)
def test_the_latch_changes_only_with_air_and_the_arm_still(
        action: str, changer: ToolChangerState, arm: ArmState) -> None:
    err = refusal(lambda: check_latch_change(action, changer, arm))  # type: ignore[arg-type]
    assert (err is None) == (changer.air and not arm.moving)
    if err is not None:
        assert_operator_message(err, CHANGER)
        assert f"cannot {action}" in str(err)


def test_a_mounted_tool_needs_its_dock_offset() -> None:
    with pytest.raises(ValueError, match="dock offset of gripper"):
        check_unlock(ToolChangerState(True, True, "gripper"),
                     ArmState(np.zeros(7), np.zeros(7), np.zeros(7), np.zeros(7)),
                     Attachment.tool("gripper"))


@given(arm_states, attachments)
def test_motion_is_allowed_iff_no_stop_not_moving_not_guided_and_nothing_held_still(
        arm: ArmState, held: Attachment) -> None:
    cannot_move = held.kind == "fixed" or (held.kind == "passive" and held.part is not None
                                           and held.part.engaged)
    allowed = not (arm.protective_stop or arm.moving or arm.gravity_compensation
                   or cannot_move)
    err = refusal(lambda: check_motion("follow a joint trajectory", arm, held))
    assert (err is None) == allowed
    if err is not None:
        assert_operator_message(err, ARM)
        assert str(err).startswith("arm: cannot follow a joint trajectory")
        if cannot_move and not (arm.protective_stop or arm.moving or arm.gravity_compensation):
            assert "drag" in str(err) and held.name in str(err)


@given(arm_states, attachments)
def test_guiding_is_allowed_iff_gravity_compensation_no_stop_and_nothing_held_still(
        arm: ArmState, held: Attachment) -> None:
    allowed = arm.gravity_compensation and not arm.protective_stop and not held.holds_still
    err = refusal(lambda: check_guide(arm, held))
    assert (err is None) == allowed
    if err is not None:
        assert_operator_message(err, ARM)


@given(arm_states)
def test_gravity_compensation_switches_only_while_still(arm: ArmState) -> None:
    err = refusal(lambda: check_gravity_compensation_switch(arm))
    assert (err is None) == (not arm.moving)


@given(st.sampled_from(["gripper", "screwdriver"]), changers, st.booleans())
def test_a_tool_acts_iff_mounted_and_idle(tool: str, changer: ToolChangerState,
                                           busy: bool) -> None:
    allowed = changer.locked and changer.attached == tool and not busy
    err = refusal(lambda: check_tool_usable(tool, "close", changer, busy))
    assert (err is None) == allowed
    if err is not None:
        assert_operator_message(err, tool)


@given(offsets, st.sampled_from(["", "X07"]))
def test_fingertips_are_exchanged_iff_at_the_station_and_empty(station: Offset,
                                                                held: str) -> None:
    err = refusal(lambda: check_fingertip_exchange("gripper", GripperState(0.08, held),
                                                   station))
    assert (err is None) == (station.within and not held)
    if err is not None:
        assert_operator_message(err, "gripper")


@given(angles, index_sets, st.floats(0.0, 0.1), st.booleans())
def test_plungers_engage_iff_the_table_is_at_an_index(angle: float, indices: list[float],
                                                       tolerance: float,
                                                       plungers: bool) -> None:
    table = TableState(angle, index_at(angle, indices, tolerance), plungers)
    distances = [min(abs(angle - a - 2 * np.pi * n) for n in range(-3, 4)) for a in indices]
    assume(all(abs(d - tolerance) > 1e-9 for d in distances))      # rounding at the edge
    at_one = min(distances) <= tolerance
    err = refusal(lambda: check_engage_plungers(table, indices))
    assert (err is None) == at_one
    if err is not None:
        assert_operator_message(err, TABLE)


@given(angles, index_sets)
def test_nearest_index_matches_a_brute_force_search(angle: float, indices: list[float]) -> None:
    k, d = nearest_index(angle, indices)
    brute = [min(abs(angle - a - 2 * np.pi * n) for n in range(-3, 4)) for a in indices]
    assert d == pytest.approx(min(brute), abs=1e-9)
    assert brute[k] == pytest.approx(min(brute), abs=1e-9)
    assert 0.0 <= d <= np.pi + 1e-12


def test_each_rule_has_one_message_naming_what_was_expected_and_what_is_the_case() -> None:
    arm = ArmState(np.zeros(7), np.zeros(7), np.zeros(7), np.zeros(7))
    err = refusal(lambda: check_release(rail_part(True), ToolChangerState(True, True, "H1"),
                                        arm))
    assert str(err) == ("rail: the carriage brakes stay engaged: they release only while the "
                        "tool changer is latched onto rail_anchor, and it is latched onto H1; "
                        "latch onto rail_anchor first")
    err = refusal(lambda: check_unlock(ToolChangerState(True, True, "table_handle"), arm,
                                       Attachment.passive(table_part(False))))
    assert str(err) == ("tool_changer: stays latched onto table_handle: a passive part is "
                        "unlatched only while its index plungers are engaged, and they are "
                        "released (it would move freely); engage them first")
    err = refusal(lambda: check_engage_plungers(TableState(0.2, None, False),
                                                [0.0, np.pi / 2]))
    assert str(err) == ("table: the index plungers stay retracted: they engage only at an "
                        "index (0.0, 90.0 deg), and the table is at 11.5 deg, between "
                        "indices; turn it onto an index first")


def test_attachments_are_consistent() -> None:
    with pytest.raises(ValueError, match="PassivePart"):
        Attachment("rail_anchor", "passive")
    with pytest.raises(ValueError, match="name"):
        Attachment("", "tool")
    held = Attachment.passive(hexapod_part("H2", False))
    assert held.name == "H2" and held.free_passive and not held.holds_still
    assert Attachment.fixed("trolley").holds_still and not Attachment().holds_still


limit_margins = st.builds(
    LimitMargin, st.sampled_from(["H1 leg 3 leg_max", "the rail carriage", "H2 top plate"]),
    st.floats(-0.1, 0.1), st.sampled_from(["m", "rad"]),
    st.one_of(st.none(), st.floats(0.0, 1.0)), st.one_of(st.none(), st.floats(0.0, 1.0)))


@given(parts, limit_margins)
def test_a_guided_nudge_is_allowed_iff_the_part_stays_within_its_limits(
        part: PassivePart, worst: LimitMargin) -> None:
    """Rule 10."""
    err = refusal(lambda: check_guided_nudge(part, worst))
    assert (err is None) == (worst.margin >= 0.0)
    if err is not None:
        assert_operator_message(err, part.device)
        assert worst.limit in str(err) and "nothing moved" in str(err)


@given(attachments)
def test_joint_guiding_is_refused_iff_latched_onto_a_released_part(held: Attachment) -> None:
    """Rule 10: a released part is guided by Cartesian nudges only."""
    err = refusal(lambda: check_joint_guide(held))
    assert (err is None) == (not held.free_passive)
    if err is not None:
        assert_operator_message(err, ARM)
        assert held.name in str(err)


def test_rule_10_messages_name_the_limit_what_it_reached_and_what_to_do() -> None:
    worst = LimitMargin("H1 leg 3 leg_max", -0.0112, "m", 0.3312, 0.32)
    err = refusal(lambda: check_guided_nudge(hexapod_part("H1", False), worst))
    assert str(err) == ("H1: the guiding nudge is refused: a guided part stays within its "
                        "limits along the whole nudge, and H1 leg 3 leg_max would reach "
                        "0.3312 m, beyond 0.3200 m by 11.2 mm; nothing moved: guide it back "
                        "from that limit first")
    assert LimitMargin("H1 top plate top_rotation", -np.radians(1.5), "rad", np.radians(31.5),
                       np.radians(30.0)).describe() == (
        "H1 top plate top_rotation would reach 31.50 deg, beyond 30.00 deg by 1.50 deg")
    assert LimitMargin("H1 leg lengths", 0.004, "m").describe() == "H1 leg lengths keeps 4.0 mm"
    assert LimitMargin("H1 joint angles", -0.001, "rad").describe() == (
        "H1 joint angles would be passed by 0.06 deg")
    err = refusal(lambda: check_joint_guide(Attachment.passive(rail_part(False))))
    assert str(err) == ("arm: cannot guide the joints: latched onto rail_anchor with its "
                        "carriage brakes released, the part is guided by Cartesian nudges "
                        "only, and a joint nudge came; switch guiding to Cartesian nudges "
                        "(Teach screen: key g) first")
