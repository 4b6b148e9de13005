"""Run variation over the wire (issue 15): a served simulated cell is reseeded per run and
measures its assembly with its station, exactly as the cell in its own process does; a seed is
refused while another client moves the cell, or while another run holds the run lock."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from _remote_harness import Served, serve

from engine.behaviours import control
from engine.behaviours.examples import install_examples
from engine.capabilities import MeasuringStation, Reseedable, SeatReading
from engine.errors import BadInput, CellBusy
from engine.operations.runs import CellSource, RunRequest, run_here
from engine.ports import MotionStatus
from engine.remote import RemoteCell
from engine.store import SkillStore
from sim.cell import SimCell, make_sim_cell


@pytest.fixture(scope="module")
def served(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Served]:
    s = serve(tmp_path_factory.mktemp("rate"), make_sim_cell(None, 0), mode="lockstep")
    yield s
    s.server.stop()
    assert isinstance(s.cell, SimCell)
    s.cell.close()


@pytest.fixture(scope="module")
def twin() -> Iterator[SimCell]:
    """The same cell in this process (the reference the served cell must match)."""
    with make_sim_cell(None, 0) as cell:
        yield cell


@pytest.fixture
def client(served: Served) -> Iterator[RemoteCell]:
    remote = served.client()
    yield remote
    remote.close()


def _sim(served: Served) -> SimCell:
    assert isinstance(served.cell, SimCell)
    return served.cell


def test_a_served_sim_cell_is_reseedable_and_measures_like_the_local_one(
        served: Served, client: RemoteCell, twin: SimCell) -> None:
    assert isinstance(client, Reseedable) and isinstance(client, MeasuringStation)
    assert {"Reseedable", "MeasuringStation"} <= set(client.capabilities)
    datum = np.asarray(client.arm.state().tool_pose) - np.array([0, 0, 0.011, 0, 0, 0, 0])
    readings = []
    for seed in (7, 8, 7):
        client.reseed(seed)
        twin.reseed(seed)
        assert np.array_equal(_sim(served).variation.housing_delta, twin.variation.housing_delta)
        remote = client.measure_seated("heat_shield", datum)
        local = twin.measure_seated("heat_shield", datum)
        assert isinstance(remote, SeatReading)
        assert remote == local                      # bit for bit: same draw, same station
        assert client.measure_seated("heat_shield", None) == twin.measure_seated(
            "heat_shield", None)
        readings.append(remote.height)
    assert readings[0] == readings[2] != readings[1]
    drawn = [e for e in client.drain_events() if e.kind == "variation"]
    assert [e.message.split("seed ")[1].split(" ")[0] for e in drawn] == ["7", "8", "7"]


def test_a_seed_is_refused_while_another_client_moves_the_cell(served: Served,
                                                               client: RemoteCell) -> None:
    other = served.client()
    try:
        q = np.asarray(other.arm.state().q, dtype=np.float64)
        t = np.linspace(0.0, 2.0, 21)
        path = q + np.outer(np.sin(np.pi * t / 2.0) * 0.05, np.eye(7)[6])
        motion = other.arm.follow_joint_trajectory(t, path)
        before = _sim(served).variation
        with pytest.raises(CellBusy) as refused:
            client.reseed(3)
        message = str(refused.value)
        assert "\n" not in message
        assert message.startswith("cell busy: another client of the cell server is moving "
                                  "the cell (1 motion(s) running)")
        assert "`cell runs ls`" in message
        assert _sim(served).variation is before          # nothing drawn, housing untouched
        other.reseed(4)            # its own motion: as in its own process, nothing refuses
        assert _sim(served).variation is not before
        other.clock.sleep(2.5)
        assert motion.status is MotionStatus.SUCCEEDED
        client.reseed(3)                                   # the cell stands still: drawn
    finally:
        other.close()


def test_a_run_with_a_seed_is_refused_before_the_draw_while_another_run_holds_the_lock(
        served: Served, client: RemoteCell, tmp_path: Path) -> None:
    store = SkillStore(tmp_path / "store")
    install_examples(tmp_path, store, client)
    control.acquire(store.db, client.name, "R-other", "headlight_x82", {}, 60.0)
    drawn = _sim(served).variation
    try:
        with pytest.raises(CellBusy, match=r"^cell busy: run R-other by user .*`cell runs "
                                           r"abort R-other`$"):
            run_here(RunRequest("headlight_x07", autonomy="full", seed=11), store=store,
                     behaviours=tmp_path / "behaviours", cells=CellSource(lambda: client))
        assert _sim(served).variation is drawn       # the other run's housing stayed put
    finally:
        control.release(store.db, client.name, "R-other", {"status": "finished"})


@pytest.mark.parametrize("seed", ["7", -1, 2.5, True, None, 2 ** 63])
def test_a_seed_that_is_not_a_natural_number_is_refused_at_the_server(served: Served,
                                                                      seed: object) -> None:
    raw = served.raw()
    try:
        _, status, session = raw.ask("open", 0)
        assert status == "ok"
        before = _sim(served).variation
        status, error = raw.call("", "reseed", seed)
        assert status == "err" and isinstance(error, BadInput), error
        assert str(error) == ("Expected a seed: an integer in [0, 2**63 - 1] (as `cell run NAME "
                              f"--seed N` takes), got {seed!r}")
        assert _sim(served).variation is before
    finally:
        raw.close()
