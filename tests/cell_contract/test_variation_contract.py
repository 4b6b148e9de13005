"""Run variation and the measuring station (issue 15; :class:`engine.capabilities.Reseedable`,
:class:`engine.capabilities.MeasuringStation`), on every implementation that offers them.

Neither is part of the ``Cell`` port: the simulated cell offers both, the scripted fake
neither, and a served cell's client exactly what the served cell offers
(:data:`OFFERED`, checked first, so that a capability lost on the way shows as a failure, not
as skipped tests). A test of a capability an implementation does not offer is skipped with a
reason naming the implementation.

What every implementation that offers them must do:

* ``reseed(seed)`` with the same seed, followed by the same motion, gives the same station
  readings, bit for bit, and the same ``variation`` device event; another seed gives others.
* A seed that is not an integer in [0, 2**63 - 1] (negative, a float, a ``bool``, a text,
  2**63 and beyond) is refused with a one-line :class:`~engine.errors.BadInput`
  (:func:`engine.capabilities.check_seed`), nothing is drawn, and the cell goes on with the
  draw it had.
* ``measure_seated(feature, datum)`` has no notion of "nothing inserted" and no list of
  features: the station reads a part let go at the tool frame (the name labels the reason and
  draws the part's height deviation), so with no part inserted, or under a name no behaviour
  uses, it reads a seated part within its tolerance; ``datum`` (7,) moves the zero of the
  height. A malformed ``datum`` is refused with a one-line ``ValueError`` naming the pose.

One cell per implementation serves the whole module (building the sim is the expensive part);
each test starts with the arm in its start configuration and leaves it there.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from engine.capabilities import MeasuringStation, Reseedable, SeatReading
from engine.errors import BadInput
from engine.ports import Cell, MotionStatus, wait

from .conftest import IMPLEMENTATIONS, close_cell, make_cell

#: The capabilities each implementation of the suite offers.
OFFERED: dict[str, set[type]] = {"fake": set(), "remote-fake": set(),
                                 "sim": {Reseedable, MeasuringStation},
                                 "remote-sim": {Reseedable, MeasuringStation}}
#: A part the example behaviours insert (any name reads; see the module docstring).
FEATURE = "heat_shield"
#: Joint offset of the motion between a reseed and the readings [rad].
OFFSET = np.array([0.1, -0.05, 0.05, 0.05, 0.0, 0.1, 0.0])
#: Duration of that motion [s].
DURATION = 0.5
#: Largest |height| [m] of a part read where it was let go: its height deviation (0.08 mm)
#: and the station's noise (0.015 mm), 1-sigma, with a wide margin.
PART_TOLERANCE = 1e-3


@pytest.fixture(scope="module", params=IMPLEMENTATIONS)
def implementation(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(scope="module")
def cell(implementation: str) -> Iterator[Any]:
    c = make_cell(implementation)
    yield c
    close_cell(c)


@pytest.fixture(scope="module")
def rest_q(cell: Cell) -> np.ndarray:
    """The arm's start configuration, where every test begins."""
    return cell.arm.state().q


@pytest.fixture(scope="module")
def goal_q(rest_q: np.ndarray) -> np.ndarray:
    """Where the motion between a reseed and the readings goes."""
    return rest_q + OFFSET[:len(rest_q)]


@pytest.fixture(scope="module")
def datum(cell: Cell) -> np.ndarray:
    """A taught reference pose (7,): the tool frame in the start configuration."""
    return np.asarray(cell.arm.state().tool_pose, dtype=np.float64)


@pytest.fixture(autouse=True)
def _back_to_rest(cell: Cell, rest_q: np.ndarray) -> Iterator[None]:
    yield
    _move(cell, rest_q)
    cell.drain_events()


def _offered(cell: Any, implementation: str, capability: type) -> Any:
    if not isinstance(cell, capability):
        pytest.skip(f"{implementation}: {type(cell).__name__} does not offer "
                    f"{capability.__name__}")
    return cell


@pytest.fixture
def reseedable(cell: Any, implementation: str) -> Any:
    """The cell, when it is :class:`Reseedable` and a :class:`MeasuringStation` (the readings
    are what shows a draw), else the test is skipped."""
    _offered(cell, implementation, Reseedable)
    return _offered(cell, implementation, MeasuringStation)


@pytest.fixture
def station(cell: Any, implementation: str) -> Any:
    """The cell, when it is a :class:`MeasuringStation` and :class:`Reseedable` (the readings
    are made reproducible by a seed), else the test is skipped."""
    _offered(cell, implementation, MeasuringStation)
    return _offered(cell, implementation, Reseedable)


def _move(cell: Cell, q: np.ndarray) -> None:
    """A joint motion from where the arm is to ``q`` (nothing when it is there)."""
    now = cell.arm.state().q
    if np.max(np.abs(q - now)) < 1e-9:
        return
    motion = cell.arm.follow_joint_trajectory([0.0, DURATION], [now, q])
    assert wait(motion, cell.clock, DURATION + 2.0) is MotionStatus.SUCCEEDED, motion.error


def _readings(cell: Any, datum: np.ndarray) -> tuple[SeatReading, SeatReading]:
    """The station's readings above ``datum`` and above the seat."""
    return cell.measure_seated(FEATURE, datum), cell.measure_seated(FEATURE, None)


def _drawn(cell: Cell) -> list[dict[str, Any]]:
    """The data of the ``variation`` events since the last drain."""
    return [e.data for e in cell.drain_events() if e.kind == "variation"]


def _sample(cell: Any, seed: int, goal_q: np.ndarray, datum: np.ndarray
            ) -> tuple[tuple[SeatReading, SeatReading], list[dict[str, Any]]]:
    """Reseed, move to ``goal_q``, read; the readings and the draws journalled."""
    cell.drain_events()
    cell.reseed(seed)
    _move(cell, goal_q)
    return _readings(cell, datum), _drawn(cell)


def test_each_implementation_offers_its_capabilities(cell: Any, implementation: str) -> None:
    offered = {cap for cap in (Reseedable, MeasuringStation) if isinstance(cell, cap)}
    assert offered == OFFERED[implementation]


# --- (a) the same seed, the same assembly -------------------------------------------------

def test_the_same_seed_and_motion_read_the_same_bit_for_bit(
        reseedable: Any, rest_q: np.ndarray, goal_q: np.ndarray, datum: np.ndarray) -> None:
    cell = reseedable
    first, drawn_first = _sample(cell, 7, goal_q, datum)
    _move(cell, rest_q)
    other, drawn_other = _sample(cell, 8, goal_q, datum)
    _move(cell, rest_q)
    again, drawn_again = _sample(cell, 7, goal_q, datum)
    # == on floats is bit for bit here (finite, non-zero values)
    assert again == first
    assert [r.height.hex() for r in again] == [r.height.hex() for r in first]
    assert drawn_again == drawn_first and len(drawn_first) == 1
    assert drawn_first[0]["seed"] == 7 and drawn_other[0]["seed"] == 8
    assert other[0].height != first[0].height and other[1].height != first[1].height
    assert drawn_other[0]["housing_offset_mm"] != drawn_first[0]["housing_offset_mm"]


def test_each_reading_after_a_reseed_is_drawn_anew(reseedable: Any, goal_q: np.ndarray,
                                                   datum: np.ndarray) -> None:
    """Station noise is per reading: two readings of one assembly differ, by much less than
    the part's tolerance; the same seed repeats the sequence."""
    cell = reseedable
    (a, seat), _ = _sample(cell, 11, goal_q, datum)
    b = cell.measure_seated(FEATURE, datum)
    assert a.height != b.height and abs(a.height - b.height) < PART_TOLERANCE
    cell.reseed(11)
    assert _readings(cell, datum) == (a, seat) and cell.measure_seated(FEATURE, datum) == b


# --- (b) a bad seed -----------------------------------------------------------------------

@pytest.mark.parametrize("seed", [-1, np.int64(-3), 2.5, 7.0, True, False, "7", None,
                                  2 ** 63, 2 ** 64], ids=repr)
def test_a_bad_seed_is_refused_in_one_line_and_the_draw_stays(
        reseedable: Any, rest_q: np.ndarray, goal_q: np.ndarray, datum: np.ndarray,
        seed: object) -> None:
    cell = reseedable
    cell.reseed(5)
    cell.drain_events()
    with pytest.raises(BadInput) as err:
        cell.reseed(seed)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith("Expected a seed: an integer in [0, 2**63 - 1]")
    assert message.endswith(f"got {seed!r}")
    assert _drawn(cell) == []
    _move(cell, goal_q)                                # the cell is usable: it moves, reads
    kept = _readings(cell, datum)
    _move(cell, rest_q)
    assert _sample(cell, 5, goal_q, datum)[0] == kept  # ... with the draw of seed 5


def test_the_largest_seed_and_a_numpy_integer_are_taken(reseedable: Any, goal_q: np.ndarray,
                                                        datum: np.ndarray) -> None:
    cell = reseedable
    _, drawn = _sample(cell, 2 ** 63 - 1, goal_q, datum)
    assert drawn[0]["seed"] == 2 ** 63 - 1
    cell.reseed(np.int64(5))
    assert _drawn(cell)[0]["seed"] == 5


# --- (c) the station ----------------------------------------------------------------------

def test_with_no_part_inserted_the_station_reads_a_part_at_the_tool_frame(
        station: Any, datum: np.ndarray) -> None:
    """Nothing was inserted by this cell: the station has no notion of it and reads a part let
    go at the tool frame, seated, within its tolerance of the seat (of the datum when the tool
    is there)."""
    cell = station
    cell.reseed(3)
    for reading in (cell.measure_seated(FEATURE, None), cell.measure_seated(FEATURE, datum)):
        assert isinstance(reading, SeatReading) and isinstance(reading.height, float)
        assert reading.seated and reading.reason == ""
        assert abs(reading.height) < PART_TOLERANCE


def test_a_feature_no_behaviour_uses_is_read_like_any_other(station: Any,
                                                            datum: np.ndarray) -> None:
    cell = station
    cell.reseed(3)
    for feature in ("no_such_part", ""):
        reading = cell.measure_seated(feature, None)
        assert isinstance(reading, SeatReading)
        assert reading.seated and reading.reason == ""
        assert abs(reading.height) < PART_TOLERANCE


def test_the_height_is_measured_above_the_datum(station: Any, datum: np.ndarray) -> None:
    """A datum 5 cm below the tool frame (along world z) reads the part 5 cm high."""
    cell = station
    cell.reseed(3)
    below = datum.copy()
    below[2] -= 0.05
    reading = cell.measure_seated(FEATURE, below)
    assert reading.seated
    assert reading.height == pytest.approx(0.05, abs=PART_TOLERANCE)


@pytest.mark.parametrize("bad", [[0.0, 0.0, 0.3], [np.nan] * 7, [0.0] * 7, "abc",
                                 [[0.0] * 7] * 2], ids=["shape", "nan", "zero-quaternion",
                                                        "text", "two-poses"])
def test_a_malformed_datum_is_refused_in_one_line(station: Any, datum: np.ndarray,
                                                  bad: object) -> None:
    cell = station
    with pytest.raises(ValueError) as err:
        cell.measure_seated(FEATURE, bad)
    message = str(err.value)
    assert "\n" not in message and message.startswith("Expected ")
    assert "pose" in message or "quaternion" in message
    assert cell.measure_seated(FEATURE, datum).seated       # the station still reads


# --- (d) a reseed while a motion runs -----------------------------------------------------

def test_one_client_reseeds_while_its_own_motion_runs(
        reseedable: Any, rest_q: np.ndarray, goal_q: np.ndarray, datum: np.ndarray) -> None:
    """A reseed while the caller's own motion runs is taken, and the motion runs to its end.

    What the contract guarantees is this, for one client. The implementations differ beyond
    it: the simulated cell has no rule at all (the housing is placed anew at once, whoever
    moves), while the cell server refuses a reseed with CellBusy while a motion *another*
    client started is running (it would move the housing under that client's run; see
    :mod:`engine.remote.server` and tests/engine/test_remote_rate.py, which needs two clients of
    one server, something the suite's cells do not have). One client of a served cell is
    therefore served exactly as the cell in its own process.
    """
    cell = reseedable
    cell.drain_events()
    motion = cell.arm.follow_joint_trajectory([0.0, DURATION], [rest_q, goal_q])
    cell.clock.sleep(DURATION / 4)
    assert motion.status is MotionStatus.RUNNING
    cell.reseed(9)
    assert wait(motion, cell.clock, DURATION + 2.0) is MotionStatus.SUCCEEDED, motion.error
    assert np.max(np.abs(cell.arm.state().q - goal_q)) < 1e-3
    during = _readings(cell, datum), _drawn(cell)
    _move(cell, rest_q)
    # the draw depends on the seed alone, not on when it was made
    assert during == _sample(cell, 9, goal_q, datum)
