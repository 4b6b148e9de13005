"""Hand guiding of a released passive part (thesis 3.2; rule 10 of :mod:`engine.interlocks`).

Latched onto a part's coupling with its brakes (plungers) released, in gravity compensation, a
Cartesian nudge guides the part: the rail carriage slides by the nudge's component along the
rail axis, the table turns by the tangential arc over the handle radius, a hexapod's top plate
follows the flange; the flange stays on the coupling. A nudge that takes the part beyond its
limits anywhere along it is refused (nothing moves), and joint nudges are refused while latched
onto a released part. One cell per implementation serves the whole module (building the sim is
the expensive part); each test leaves it unlatched, braked and out of gravity compensation.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from engine.errors import DeviceError, InterlockError
from engine.ports import Cell, wait
from engine.programs.moves import pose_distance
from skills.rotations import matrix_from_quaternion

from .conftest import IMPLEMENTATIONS, close_cell, make_cell
from .helpers import component, first_hexapod, latch_onto, unlatch_and_withdraw

#: Largest nudge the tests send [m]: the console sends ~1 mm at 20-100 Hz; the fake accepts
#: at most 5 cm.
STEP = 0.01


@pytest.fixture(scope="module", params=IMPLEMENTATIONS)
def cell(request: pytest.FixtureRequest) -> Iterator[Any]:
    c = make_cell(request.param)
    yield c
    close_cell(c)


@pytest.fixture(scope="module")
def rest_q(cell: Cell) -> np.ndarray:
    """The arm's start configuration, where every test begins (the approaches to the couplings
    are straight lines that the arm can follow from there)."""
    return cell.arm.state().q


@pytest.fixture(autouse=True)
def _back_to_rest(cell: Cell, rest_q: np.ndarray) -> Iterator[None]:
    """After each test: gravity compensation off, brakes engaged, unlatched, the arm back in
    its start configuration."""
    yield
    cell.arm.set_gravity_compensation(False)
    if cell.tool_changer.state().locked:
        cell.rail.engage_brakes()
        table = cell.table.state()
        if table.index is not None:
            cell.table.engage_plungers()
        for h in cell.hexapods.values():
            h.engage_brakes()
        unlatch_and_withdraw(cell)
    q = cell.arm.state().q
    duration = max(float(np.max(np.abs(rest_q - q))) / 0.4, 0.5)
    wait(cell.arm.follow_joint_trajectory([0.0, duration], [q, rest_q]), cell.clock,
         duration + 2.0)
    cell.drain_events()


def _guiding(cell: Cell, kind: Any, name: str = "") -> str:
    """Latch onto a part, release its brakes (plungers), gravity compensation on."""
    name = latch_onto(cell, kind, name)
    if kind == "rail_anchor":
        cell.rail.release_brakes()
    elif kind == "table_handle":
        cell.table.retract_plungers()
    else:
        cell.hexapods[name].release_brakes()
    cell.arm.set_gravity_compensation(True)
    return name


def _guide_rail_by(cell: Cell, distance: float, sideways: float = 0.0) -> None:
    axis = np.asarray(cell.status()["rail"]["axis"], dtype=float)
    side = np.cross(axis, [0.0, 0.0, 1.0])
    n = max(int(np.ceil(abs(distance) / STEP)), 1)
    for _ in range(n):
        cell.arm.guide_cartesian(np.concatenate([axis * distance / n + side * sideways,
                                                 [0.0, 0.0, 0.02]]))


# --- the rail --------------------------------------------------------------------------------

def test_guiding_the_rail_slides_the_carriage_along_the_nudge(cell: Cell) -> None:
    _guiding(cell, "rail_anchor")
    x0 = cell.rail.state().position
    anchor = component(cell, "rail_anchor").coupling
    lo, hi = cell.status()["rail"]["range"]
    d = 0.1 if x0 + 0.1 <= hi else -0.1
    cell.drain_events()
    _guide_rail_by(cell, d, sideways=0.004)      # across the rail and turning: ignored
    assert cell.rail.state().position == pytest.approx(x0 + d, abs=1e-3)
    assert cell.status()["rail"]["position"] == pytest.approx(x0 + d, abs=1e-3)
    assert pose_distance(cell.arm.state().tool_pose, anchor)[0] < 1e-3, "left the anchor"
    guided = [e for e in cell.drain_events() if e.kind == "guided"]
    assert guided and len(guided) <= 3, [e.message for e in guided]
    assert all(e.device == "rail" for e in guided)
    _guide_rail_by(cell, -d)
    cell.rail.engage_brakes()
    assert cell.rail.state().position == pytest.approx(x0, abs=1e-3)


def test_the_rail_end_stop_refuses_the_nudge_and_nothing_moves(cell: Cell) -> None:
    _guiding(cell, "rail_anchor")
    x0 = cell.rail.state().position
    lo, hi = cell.status()["rail"]["range"]
    with pytest.raises(InterlockError, match="rail: .*limits along the whole nudge") as info:
        _guide_rail_by(cell, hi - x0 + 0.03)
    assert info.value.device == "rail" and "\n" not in str(info.value)
    x1, q1 = cell.rail.state().position, cell.arm.state().q
    assert x1 <= hi + 1e-9
    with pytest.raises(InterlockError, match="travel"):
        cell.arm.guide_cartesian([STEP, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert cell.rail.state().position == x1
    assert np.allclose(cell.arm.state().q, q1)
    assert not cell.rail.state().brakes_engaged
    _guide_rail_by(cell, x0 - x1)
    assert cell.rail.state().position == pytest.approx(x0, abs=1e-3)


# --- the table -------------------------------------------------------------------------------

def test_guiding_the_table_turns_it_to_the_next_index(cell: Cell) -> None:
    _guiding(cell, "table_handle")
    st = cell.status()["table"]
    angles = st["index_angles"]
    k0 = cell.table.state().index
    assert k0 is not None
    k1 = k0 + 1 if k0 + 1 < len(angles) else k0 - 1
    sign = 1.0 if angles[k1] > angles[k0] else -1.0
    centre, axis = np.asarray(st["centre"]), np.asarray(st["axis"])

    def turn_towards(k: int) -> None:
        for _ in range(600):
            if cell.table.state().index == k:
                return
            r = cell.arm.state().tool_pose[:3] - centre
            tangent = np.cross(axis, r - (r @ axis) * axis)
            remaining = angles[k] - cell.table.state().angle
            arc = np.clip(remaining * np.linalg.norm(tangent), -STEP, STEP)
            cell.arm.guide_cartesian(np.concatenate(
                [arc * tangent / np.linalg.norm(tangent) + [0.0, 0.0, 0.003], [0.0, 0.0, 0.0]]))
        raise AssertionError(f"the table never reached index {k}")

    turn_towards(k1)
    assert sign * (cell.table.state().angle - angles[k0]) > 0
    assert cell.status()["table"]["index"] == k1
    handle = component(cell, "table_handle").coupling
    assert pose_distance(cell.arm.state().tool_pose, handle)[0] < 1e-3
    cell.table.engage_plungers()
    assert cell.table.state().index == k1 and cell.table.state().plungers_engaged
    assert cell.table.state().angle == pytest.approx(angles[k1], abs=0.01)
    cell.table.retract_plungers()
    turn_towards(k0)
    cell.table.engage_plungers()
    assert cell.table.state().index == k0


# --- the hexapods ----------------------------------------------------------------------------

def test_guiding_a_hexapod_plate_follows_the_flange(cell: Cell) -> None:
    name = _guiding(cell, "hexapod", first_hexapod(cell))
    s0 = cell.hexapods[name].state()
    z = matrix_from_quaternion(component(cell, "hexapod", name).coupling[3:])[:, 2]
    move, turn = np.array([0.003, -0.004, 0.0]), np.radians(2.0) * z
    for _ in range(5):
        cell.arm.guide_cartesian(np.concatenate([move / 5, turn / 5]))
    s1 = cell.hexapods[name].state()
    d, a = pose_distance(s0.top_pose, s1.top_pose)
    assert d == pytest.approx(0.005, abs=1e-3) and a == pytest.approx(np.radians(2.0),
                                                                      abs=np.radians(0.5))
    assert np.allclose(s1.top_pose[:3] - s0.top_pose[:3], move, atol=1e-3)
    shown = np.asarray(cell.status()["hexapods"][name]["top_pose"])
    assert pose_distance(shown, s1.top_pose)[0] < 1e-4
    assert not np.allclose(s1.leg_lengths, s0.leg_lengths)
    coupling = component(cell, "hexapod", name).coupling
    assert pose_distance(cell.arm.state().tool_pose, coupling)[0] < 1e-3
    for _ in range(5):
        cell.arm.guide_cartesian(np.concatenate([-move / 5, -turn / 5]))
    assert pose_distance(s0.top_pose, cell.hexapods[name].state().top_pose)[0] < 1e-3


def test_a_hexapod_nudge_beyond_the_leg_limits_is_refused(cell: Cell) -> None:
    name = _guiding(cell, "hexapod", first_hexapod(cell))
    s0 = cell.hexapods[name].state()
    lift = np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0])
    n = 0
    with pytest.raises(InterlockError, match=f"{name}: .*leg") as info:
        for n in range(1, 30):                  # noqa: B007 (n counts the accepted nudges)
            before = cell.hexapods[name].state()
            q_before = cell.arm.state().q
            cell.arm.guide_cartesian(lift)
    assert info.value.device == name
    assert "would reach" in str(info.value) and "nothing moved" in str(info.value)
    after = cell.hexapods[name].state()
    assert np.array_equal(after.top_pose, before.top_pose)
    assert np.allclose(after.leg_lengths, before.leg_lengths)
    assert np.allclose(cell.arm.state().q, q_before)
    assert after.min_margin >= 0.0 and not after.brakes_engaged
    refused = [e for e in cell.drain_events() if e.kind == "interlock"]
    assert refused and refused[-1].device == name
    for _ in range(n - 1):
        cell.arm.guide_cartesian(-lift)
    assert pose_distance(s0.top_pose, cell.hexapods[name].state().top_pose)[0] < 1e-3


# --- the interlocks hold while guiding -------------------------------------------------------

def test_a_braked_part_still_refuses_guiding(cell: Cell) -> None:
    """Rule 6 unchanged: latched onto the braked rail, a nudge would drag it."""
    latch_onto(cell, "rail_anchor")
    cell.arm.set_gravity_compensation(True)
    x0, q0 = cell.rail.state().position, cell.arm.state().q
    with pytest.raises(InterlockError, match="carriage brakes are engaged"):
        cell.arm.guide_cartesian([STEP, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert cell.rail.state().position == x0 and np.allclose(cell.arm.state().q, q0)


def test_guiding_does_not_bypass_release_and_unlatch_rules(cell: Cell) -> None:
    """Rules 1 and 2 hold while a released part is guided."""
    _guiding(cell, "rail_anchor")
    _guide_rail_by(cell, -0.02)
    hexapod = first_hexapod(cell)
    with pytest.raises(InterlockError, match="latched onto"):
        cell.hexapods[hexapod].release_brakes()              # rule 1: not latched onto it
    with pytest.raises(InterlockError, match="latched onto table_handle"):
        cell.table.retract_plungers()
    assert cell.hexapods[hexapod].state().brakes_engaged and cell.table.state().plungers_engaged
    with pytest.raises(InterlockError, match="unlatched only while its carriage brakes"):
        cell.tool_changer.unlock()                           # rule 2: released
    assert cell.tool_changer.state().locked
    _guide_rail_by(cell, 0.02)
    cell.rail.engage_brakes()
    with pytest.raises(InterlockError, match="brakes are engaged"):
        cell.arm.guide_cartesian([STEP, 0.0, 0.0, 0.0, 0.0, 0.0])


def test_joint_nudges_are_refused_while_latched_onto_a_released_part(cell: Cell) -> None:
    """Rule 10: the part follows the flange, so it is guided by Cartesian nudges only."""
    _guiding(cell, "rail_anchor")
    x0, q0 = cell.rail.state().position, cell.arm.state().q
    with pytest.raises(InterlockError, match="Cartesian nudges only") as info:
        cell.arm.guide_joint(np.full(7, 0.01))
    assert info.value.device == "arm" and "\n" not in str(info.value)
    assert cell.rail.state().position == x0 and np.allclose(cell.arm.state().q, q0)


def test_guiding_needs_gravity_compensation_while_latched(cell: Cell) -> None:
    """Rule 5 holds for a released part too."""
    latch_onto(cell, "rail_anchor")
    cell.rail.release_brakes()
    x0 = cell.rail.state().position
    with pytest.raises(InterlockError, match="gravity compensation"):
        cell.arm.guide_cartesian([STEP, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert cell.rail.state().position == x0


def test_a_malformed_nudge_is_refused_before_the_part_moves(cell: Cell) -> None:
    _guiding(cell, "rail_anchor")
    x0 = cell.rail.state().position
    with pytest.raises(DeviceError, match="shape"):
        cell.arm.guide_cartesian([STEP, 0.0, 0.0])
    assert cell.rail.state().position == x0
