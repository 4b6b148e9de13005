"""The cell server and its client over a real Unix socket (the port contract itself runs over
the wire in tests/cell_contract: implementations ``remote-fake`` and ``remote-sim``)."""

from __future__ import annotations

import os
import pickle
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from engine.errors import BadInput, DeviceFault, InterlockError
from engine.fake import default_fake_cell
from engine.ports import MotionStatus, wait
from engine.remote import CellServer, RemoteCell, ServerInfo, connect, hold_cell, read_cell
from engine.remote.client import ServerGone
from engine.remote.info import new_authkey, read_info, socket_address, write_info


def _serve(tmp_path: Path, **kwargs: object) -> tuple[CellServer, bytes]:
    key = bytes.fromhex(new_authkey())
    server = CellServer(default_fake_cell(), str(tmp_path / "s.sock"), key, **kwargs)  # type: ignore[arg-type]
    server.start()
    return server, key


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[CellServer, RemoteCell]]:
    server, key = _serve(tmp_path, mode="realtime", rate=20.0)
    remote = RemoteCell(server.address, key)
    yield server, remote
    remote.close()
    server.stop()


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
        served: tuple[CellServer, RemoteCell]) -> None:
    server, remote = served
    other = RemoteCell(server.address, remote._authkey)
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
        remote.arm.no_such_method()
    assert getattr(remote, "snapshot", None) is None   # the fake cell cannot draw itself


def test_every_client_sees_every_device_event(served: tuple[CellServer, RemoteCell]) -> None:
    server, remote = served
    other = RemoteCell(server.address, remote._authkey)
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
