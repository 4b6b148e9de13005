"""A client that keeps sending a refused guiding nudge does not flood the event log (issue 16).

Seen: every refused nudge (rule 10) recorded one "interlock" event, so a console holding a
nudge key against a limit at 50 Hz grew the event log by 50 events a second. Now the first
refusal is an event, the repeats at the same limit within
:data:`engine.interlocks.REFUSAL_WINDOW` are counted into one "... (refused ×N)" event (at most
one per window, and one when the run of refusals ends), and every refusal still raises its
InterlockError with the whole message: the operator sees each one in the reply.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from engine.errors import InterlockError
from engine.events import DeviceEvent
from engine.interlocks import REFUSAL_WINDOW
from engine.ports import Cell

from .conftest import close_cell, make_cell
from .helpers import first_hexapod, latch_onto, unlatch_and_withdraw

LIFT = np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0])


@pytest.fixture(params=["fake", "sim"])
def cell(request: pytest.FixtureRequest) -> Iterator[Any]:
    c = make_cell(request.param)
    yield c
    close_cell(c)


def _at_the_leg_limit(cell: Cell) -> tuple[str, int, str]:
    """Latch onto a hexapod, release it, lift its plate until a nudge is refused; returns the
    hexapod, the nudges accepted and the refusal's message."""
    name = latch_onto(cell, "hexapod", first_hexapod(cell))
    cell.hexapods[name].release_brakes()
    cell.arm.set_gravity_compensation(True)
    for n in range(60):
        try:
            cell.arm.guide_cartesian(LIFT)
        except InterlockError as err:
            return name, n, str(err)
    raise AssertionError("no nudge was refused")


def _interlocks(cell: Cell) -> list[DeviceEvent]:
    return [e for e in cell.drain_events() if e.kind == "interlock"]


def _back_down(cell: Cell, name: str, accepted: int) -> None:
    for _ in range(accepted):
        cell.arm.guide_cartesian(-LIFT)
    cell.arm.set_gravity_compensation(False)
    cell.hexapods[name].engage_brakes()
    unlatch_and_withdraw(cell)


def test_repeated_refusals_are_counted_into_one_event(cell: Cell) -> None:
    name, accepted, message = _at_the_leg_limit(cell)
    first = _interlocks(cell)
    assert [(e.device, e.message) for e in first] == [(name, message)]
    for _ in range(200):                   # a client that keeps pushing, drained every nudge
        with pytest.raises(InterlockError) as info:
            cell.arm.guide_cartesian(LIFT)
        assert str(info.value) == message
        assert _interlocks(cell) == []
    cell.arm.guide_cartesian(-LIFT)        # the run of refusals ends: one event counts it
    counted = _interlocks(cell)
    assert len(counted) == 1 and counted[0].device == name
    assert counted[0].message == f"{message} (refused \u00d7200)"
    assert counted[0].data["count"] == 200 and counted[0].level == "warning"
    _back_down(cell, name, accepted - 1)


def test_a_refusal_run_longer_than_the_window_gives_one_event_per_window(cell: Cell) -> None:
    name, accepted, message = _at_the_leg_limit(cell)
    events = _interlocks(cell)
    for _ in range(3):                           # 60 refusals over 1.8 windows
        for _ in range(20):
            with pytest.raises(InterlockError):
                cell.arm.guide_cartesian(LIFT)
        cell.clock.sleep(REFUSAL_WINDOW * 0.6)
        events += _interlocks(cell)
    with pytest.raises(InterlockError):
        cell.arm.guide_cartesian(LIFT)
    cell.arm.guide_cartesian(-LIFT)
    events += _interlocks(cell)
    # the same limit, counted even where the measured overshoot drifts while time passes
    assert events[0].message == message and len(events) == 3
    assert [e.data["count"] for e in events[1:]] == [41, 20]
    assert all(e.message.startswith(f"{name}: the guiding nudge is refused") and
               e.message.endswith(f"(refused \u00d7{e.data['count']})") for e in events[1:])
    _back_down(cell, name, accepted - 1)


def test_another_interlock_is_recorded_at_once_and_the_count_follows(cell: Cell) -> None:
    name, accepted, message = _at_the_leg_limit(cell)
    _interlocks(cell)
    for _ in range(5):
        with pytest.raises(InterlockError):
            cell.arm.guide_cartesian(LIFT)
    with pytest.raises(InterlockError, match="cannot guide the joints"):
        cell.arm.guide_joint(np.full(7, 0.01))
    assert [e.message[:30] for e in _interlocks(cell)] == ["arm: cannot guide the joints: "]
    cell.arm.guide_cartesian(-LIFT)
    assert [e.message for e in _interlocks(cell)] == [f"{message} (refused \u00d75)"]
    _back_down(cell, name, accepted - 1)
