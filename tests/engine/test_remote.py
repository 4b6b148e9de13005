"""The cell server and its typed client over a real Unix socket (the port contract itself runs
over the wire in tests/cell_contract: implementations ``remote-fake`` and ``remote-sim``; the
allow-list, stalls and push have their own files: test_remote_offer, test_remote_stall,
test_remote_push)."""

from __future__ import annotations

import os
import pickle
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from _remote_harness import Served, serve

from engine.capabilities import (
    CellReader,
    Closeable,
    FaultInjector,
    HexapodPlanner,
    Persistable,
    Renderer,
)
from engine.errors import BadInput, DeviceFault, InterlockError
from engine.fake import default_fake_cell
from engine.ports import ArmState, Cell, MotionStatus, wait
from engine.reading import CellReading, read_cell
from engine.remote import CellServer, RemoteCell, ServerGone, ServerInfo, connect, hold_cell
from engine.remote.info import read_info, socket_address, write_info


def _serve(tmp_path: Path, **kwargs: object) -> tuple[CellServer, bytes]:
    s = serve(tmp_path, **kwargs)
    return s.server, s.key


@pytest.fixture
def realtime(tmp_path: Path) -> Iterator[Served]:
    s = serve(tmp_path, mode="realtime", rate=20.0)
    yield s
    s.server.stop()


@pytest.fixture
def served(realtime: Served) -> Iterator[tuple[CellServer, RemoteCell]]:
    remote = realtime.client()
    yield realtime.server, remote
    remote.close()


@pytest.fixture
def fake_served(tmp_path: Path) -> Iterator[Served]:
    s = serve(tmp_path, mode="lockstep")
    yield s
    s.server.stop()


def _a_move(remote: RemoteCell, seconds: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    q0 = np.asarray(remote.arm.state().q, dtype=float)
    t = np.linspace(0.0, seconds, 11)
    q = q0 + np.outer(t / seconds, np.r_[0.2, np.zeros(q0.size - 1)])
    return t, q


def test_realtime_server_lets_cell_time_pass_at_its_rate(served: tuple[CellServer, RemoteCell]
                                                         ) -> None:
    server, remote = served
    t0, w0 = remote.clock.now(), time.monotonic()
    time.sleep(0.3)
    passed, wall = remote.clock.now() - t0, time.monotonic() - w0
    assert passed == pytest.approx(20.0 * wall, rel=0.25)
    assert remote.clock.realtime
    # a client's sleep returns once that much cell time passed there
    t1 = remote.clock.now()
    remote.clock.sleep(2.0)
    assert remote.clock.now() - t1 >= 2.0
    assert server.stats()["rtf"] > 10.0


def test_motion_runs_in_the_server_and_is_seen_by_a_second_client(
        realtime: Served, served: tuple[CellServer, RemoteCell]) -> None:
    _, remote = served
    other = realtime.client()
    try:
        t, q = _a_move(remote)
        motion = remote.arm.follow_joint_trajectory(t, q)
        assert motion.status is MotionStatus.RUNNING
        assert wait(motion, remote.clock, timeout=5.0) is MotionStatus.SUCCEEDED
        # the other process sees where the arm went
        np.testing.assert_allclose(other.arm.state().q, q[-1], atol=1e-6)
        assert read_cell(other).arm.q == pytest.approx(q[-1], abs=1e-6)
    finally:
        other.close()


def test_device_errors_cross_the_wire_with_their_class_and_message(
        served: tuple[CellServer, RemoteCell]) -> None:
    _, remote = served
    with pytest.raises(InterlockError, match="gravity compensation"):
        remote.arm.guide_joint(np.full(7, 0.01))
    with pytest.raises(BadInput):
        remote.clock.sleep(-1.0)
    with pytest.raises(AttributeError):
        remote.arm.no_such_method()  # type: ignore[attr-defined]


def test_every_client_sees_every_device_event(realtime: Served,
                                              served: tuple[CellServer, RemoteCell]) -> None:
    _, remote = served
    other = realtime.client()
    try:
        with pytest.raises(InterlockError):
            remote.rail.release_brakes()      # refused: recorded as an event
        mine, theirs = remote.drain_events(), other.drain_events()
        assert [e.kind for e in mine] == [e.kind for e in theirs]
        assert any(e.level in ("warning", "error") for e in mine)
        assert remote.drain_events() == []    # each client has its own cursor
    finally:
        other.close()


def test_a_client_that_goes_away_has_its_motion_cancelled(tmp_path: Path) -> None:
    server, key = _serve(tmp_path, mode="realtime", rate=1.0)
    try:
        client = RemoteCell(server.address, key)
        t, q = _a_move(client, seconds=30.0)
        client.arm.follow_joint_trajectory(t, q)
        assert client.arm.state().moving
        client.close()                      # the process ended or was killed
        watcher = RemoteCell(server.address, key)
        deadline = time.monotonic() + 3.0
        while watcher.arm.state().moving and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not watcher.arm.state().moving
        watcher.close()
    finally:
        server.stop()


def test_wrong_key_is_refused_and_a_stopped_server_is_reported(tmp_path: Path) -> None:
    server, key = _serve(tmp_path)
    assert oct(os.stat(server.address).st_mode & 0o777) == "0o600"   # the owner's only
    with pytest.raises(ServerGone, match="refused"):
        RemoteCell(server.address, b"not the key")
    remote = RemoteCell(server.address, key)
    server.stop()
    with pytest.raises(DeviceFault, match="cell server"):
        remote.arm.state()
    remote.close()


def test_lockstep_server_is_as_fast_as_the_client(tmp_path: Path) -> None:
    server, key = _serve(tmp_path, mode="lockstep")
    try:
        remote = RemoteCell(server.address, key)
        t0 = remote.clock.now()
        time.sleep(0.1)
        assert remote.clock.now() == t0        # nobody slept: no time passed
        remote.clock.sleep(100.0)
        assert remote.clock.now() == pytest.approx(t0 + 100.0)
        remote.close()
    finally:
        server.stop()


def test_remote_skill_playback_pickles_the_primitive(served: tuple[CellServer, RemoteCell]
                                                     ) -> None:
    from skills import DMP

    _, remote = served
    q0 = np.asarray(remote.arm.state().q, dtype=float)
    t = np.linspace(0.0, 1.0, 50)
    y = q0 + 0.1 * np.outer(np.sin(0.5 * np.pi * t), np.ones(q0.size))
    dmp = DMP.fit(t, y, n_weights=10)
    assert pickle.loads(pickle.dumps(dmp)).to_dict() == dmp.to_dict()
    motion = remote.arm.play(dmp, dt=0.01)
    assert wait(motion, remote.clock, timeout=10.0) is MotionStatus.SUCCEEDED


def test_server_file_round_trip_and_connect(tmp_path: Path) -> None:
    assert connect(tmp_path) is None
    server, key = _serve(tmp_path)
    try:
        info = ServerInfo(os.getpid(), server.address, key.hex(), "realtime", 1.0, "fake", 0.0)
        path = write_info(tmp_path, info)
        assert oct(path.stat().st_mode & 0o777) == "0o600"
        assert read_info(tmp_path) == info
        assert "authkey" not in info.to_dict()
        remote = connect(tmp_path)
        assert remote is not None and remote.name == default_fake_cell().name
        remote.close()
    finally:
        server.stop()
    assert connect(tmp_path) is None        # a stale file: nobody answers


def test_socket_address_is_short_whatever_the_workspace_path(tmp_path: Path) -> None:
    deep = tmp_path / ("x" * 200)
    assert len(socket_address(deep)) < 100
    assert socket_address(deep) != socket_address(tmp_path)


def test_one_owner_per_workspace_cell(tmp_path: Path) -> None:
    import subprocess
    import sys

    probe = ("import sys; from pathlib import Path; from engine.remote import hold_cell\n"
             "from engine.errors import CellBusy\n"
             "try:\n    hold_cell(Path(sys.argv[1]), 'probe')\n"
             "except CellBusy as e:\n    print(e); sys.exit(5)\n")
    lock = hold_cell(tmp_path, "cell server")
    try:
        done = subprocess.run([sys.executable, "-c", probe, str(tmp_path)], capture_output=True,
                              text=True, timeout=60)
        assert done.returncode == 5, done.stderr
        assert f"cell server (pid {os.getpid()})" in done.stdout
    finally:
        lock.release()
    done = subprocess.run([sys.executable, "-c", probe, str(tmp_path)], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr


def test_an_idle_server_stops_by_itself(tmp_path: Path) -> None:
    import threading

    server, key = _serve(tmp_path, idle_exit=0.3)
    done = threading.Event()
    t = threading.Thread(target=lambda: (server.serve_forever(), done.set()), daemon=True)
    t.start()
    remote = RemoteCell(server.address, key)
    time.sleep(0.6)
    assert not done.is_set()              # a client is connected
    remote.close()
    assert done.wait(3.0)                 # no client for 0.3 s: it stopped
    assert not server.running


# -- typed proxies and capabilities -------------------------------------------------------------
def test_the_client_is_a_typed_cell_with_the_served_cells_constants(fake_served: Served
                                                                     ) -> None:
    remote = fake_served.client()
    try:
        cell: Cell = remote        # mypy checks this for real (engine.remote.client)
        assert cell.name == fake_served.cell.name
        assert remote.arm.joint_names == fake_served.cell.arm.joint_names   # sent at hello
        assert sorted(remote.hexapods) == sorted(fake_served.cell.hexapods)
        assert {n: h.name for n, h in remote.hexapods.items()} == {n: n for n in
                                                                   remote.hexapods}
        assert isinstance(remote.arm.state(), ArmState)
        assert isinstance(remote.read(), CellReading)
        assert remote.frames.names() == fake_served.cell.frames.names()
        np.testing.assert_array_equal(remote.frames.get("rail_anchor"),
                                      fake_served.cell.frames.get("rail_anchor"))
    finally:
        remote.close()


def test_the_client_offers_exactly_the_served_cells_capabilities(fake_served: Served) -> None:
    remote = fake_served.client()
    try:
        assert remote.capabilities == ("FaultInjector", "HexapodPlanner")
        assert isinstance(remote, FaultInjector)           # the fake takes faults ...
        assert isinstance(remote, HexapodPlanner)          # ... and plans its hexapods
        assert not isinstance(remote, Renderer)            # ... but cannot draw itself
        assert not isinstance(remote, Persistable)
        assert isinstance(remote, CellReader) and isinstance(remote, Closeable)
        assert not hasattr(remote, "snapshot") and not hasattr(remote, "press")
        remote.inject_fault("lock_fails")
        assert any(e.kind == "fault_injected" for e in remote.drain_events())
        with pytest.raises(BadInput, match="Unknown fault"):
            remote.inject_fault("meteor")  # type: ignore[arg-type]
    finally:
        remote.close()


def test_read_cell_uses_a_cell_reader_and_reads_any_other_cell_device_by_device(
        fake_served: Served) -> None:
    local = default_fake_cell()
    assert not isinstance(local, CellReader)
    mine = read_cell(local)
    remote = fake_served.client()
    try:
        before = remote.link_stats()["requests"]
        theirs = read_cell(remote)             # one request: the server read its cell
        assert remote.link_stats()["requests"] == before + 1
        assert isinstance(theirs, CellReading)
        assert theirs.arm.q == pytest.approx(fake_served.cell.arm.state().q)
        assert theirs.arm.q == pytest.approx(mine.arm.q)
        assert theirs.leds == mine.leds and theirs.hexapods.keys() == mine.hexapods.keys()
    finally:
        remote.close()


def test_a_served_simulation_renders_and_saves_its_state_through_the_wire(tmp_path: Path
                                                                          ) -> None:
    sim_cell = pytest.importorskip("sim.cell")
    cell = sim_cell.make_sim_cell(config=None, seed=0)
    s = serve(tmp_path, cell, mode="lockstep")
    remote = s.client()
    try:
        assert set(remote.capabilities) == {"FaultInjector", "Renderer", "Persistable",
                                            "HexapodPlanner", "Reseedable", "MeasuringStation"}
        assert isinstance(remote, Renderer) and isinstance(remote, Persistable)
        timing = remote.snapshot(tmp_path / "cell.png", 64, 48)
        assert (tmp_path / "cell.png").stat().st_size == timing["bytes"] > 100
        state = remote.sim_state()
        assert state == cell.sim_state()
    finally:
        remote.close()
        s.server.stop()
        cell.close()
