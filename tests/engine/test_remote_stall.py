"""A stalled cell server (issue 16, part 1): requests carry ids, a client that waited too long
closes its connection and says the server stalled, and after the server resumes every request
gets its own answer, never the late answer to an earlier one.

The server runs in a subprocess that the test pauses with SIGSTOP, for longer than the client's
(shortened) answer timeout, while the client waits on a motion. A server paused for longer than
its own stall limit safe-stops the cell when it resumes; the workspace's server file tells
clients that limit, and a live server that does not answer is reported as stalled, not as
absent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from _remote_harness import until

from engine.ports import ArmState, MotionStatus, wait
from engine.reading import CellReading
from engine.remote import (
    RemoteCell,
    RemoteMotion,
    ServerGone,
    ServerInfo,
    ServerStalled,
    connect,
    write_info,
)
from engine.remote.info import new_authkey
from engine.remote.link import PROBE_EVERY, PROBE_TIMEOUT

SERVER = """
import sys
from engine.fake import default_fake_cell
from engine.remote import CellServer

server = CellServer(default_fake_cell(), sys.argv[1], bytes.fromhex(sys.argv[2]),
                    mode="realtime", rate=1.0, stall_limit=float(sys.argv[3]))
server.start()
print("ready", flush=True)
server.serve_forever()
"""
#: The client's answer timeout in these tests [s]; the pause is longer.
TIMEOUT = 1.0
PAUSE = 2.5
#: The server's own stall limit [s] (the default; longer than PAUSE).
SERVER_LIMIT = 15.0


@dataclass
class Subprocess:
    proc: subprocess.Popen[str]
    address: str
    key: bytes

    def pause(self) -> None:
        """SIGSTOP, and wait until every thread of the server has stopped (a thread the
        signal finds running may otherwise still answer a request sent just after)."""
        os.kill(self.proc.pid, signal.SIGSTOP)
        until(lambda: all(_stopped(t) for t in Path(f"/proc/{self.proc.pid}/task").iterdir()),
              5.0, "every thread of the server stopped")

    def resume(self) -> None:
        os.kill(self.proc.pid, signal.SIGCONT)


def _stopped(task: Path) -> bool:
    try:
        return (task / "stat").read_text().rsplit(")", 1)[-1].split()[0] in ("T", "t")
    except (OSError, IndexError):
        return True     # the thread ended


def _start(tmp_path: Path, stall_limit: float) -> Subprocess:
    address, key = str(tmp_path / "s.sock"), new_authkey()
    proc = subprocess.Popen([sys.executable, "-c", SERVER, address, key, repr(stall_limit)],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
    return Subprocess(proc, address, bytes.fromhex(key))


def _end(served: Subprocess) -> None:
    if served.proc.poll() is None:
        os.kill(served.proc.pid, signal.SIGCONT)
        served.proc.kill()
    served.proc.wait(timeout=10)


@pytest.fixture
def server(tmp_path: Path) -> Iterator[Subprocess]:
    served = _start(tmp_path, SERVER_LIMIT)
    try:
        yield served
    finally:
        _end(served)


@pytest.fixture
def strict_server(tmp_path: Path) -> Iterator[Subprocess]:
    """A server whose stall limit is shorter than the pause."""
    served = _start(tmp_path, TIMEOUT)
    try:
        yield served
    finally:
        _end(served)


def _a_move(remote: RemoteCell, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    q0 = np.asarray(remote.arm.state().q, dtype=float)
    t = np.linspace(0.0, seconds, 11)
    return t, q0 + np.outer(t / seconds, np.r_[0.2, np.zeros(q0.size - 1)])


def test_a_stalled_server_is_reported_and_no_client_reads_a_stale_answer(server: Subprocess
                                                                         ) -> None:
    remote = RemoteCell(server.address, server.key, answer_timeout=TIMEOUT)
    try:
        motion = remote.arm.follow_joint_trajectory(*_a_move(remote, 5.0))
        timer = threading.Timer(0.3, server.pause)
        timer.start()
        t0 = time.monotonic()
        with pytest.raises(ServerStalled) as stalled:
            wait(motion, remote.clock, timeout=30.0)     # the client waits on the motion
        reported = time.monotonic() - t0
        message = str(stalled.value)
        assert "stalled" in message and "\n" not in message
        assert reported < 0.3 + TIMEOUT + 1.5            # said so at its time limit, not later
        time.sleep(max(0.0, 0.3 + PAUSE - reported))
        server.resume()
        # every request gets its own answer (a new connection; the late one was never read)
        for _ in range(20):
            assert isinstance(remote.arm.state(), ArmState)
            assert isinstance(remote.clock.now(), float)
            assert isinstance(motion.status, MotionStatus)
            assert isinstance(remote.read(), CellReading)
            assert remote.tool_changer.state().locked in (True, False)
        # the client gave up on its motion: the server cancels it, the arm holds still
        until(lambda: motion.status is MotionStatus.STOPPED, 5.0, "the motion cancelled")
        assert not remote.arm.state().moving
        link = remote.link_stats()
        assert link["timeouts"] == 1 and link["connections"] == 2
        stats = remote.server_stats()                     # what `cell server status` shows
        assert stats["stalls"] >= 1 and stats["longest_stall"] >= PAUSE - 0.5
        assert stats["last_stall_ago"] < 30.0
        # a motion started now runs to the end
        again = remote.arm.follow_joint_trajectory(*_a_move(remote, 0.5))
        assert wait(again, remote.clock, timeout=10.0) is MotionStatus.SUCCEEDED
    finally:
        remote.close()


def test_another_thread_of_the_client_is_not_held_up_and_its_motion_survives(
        server: Subprocess) -> None:
    remote = RemoteCell(server.address, server.key, answer_timeout=TIMEOUT)
    try:
        motion = remote.arm.follow_joint_trajectory(*_a_move(remote, 3.0))
        errors: list[BaseException] = []

        def watch() -> None:          # its own connection; the main thread keeps its own
            try:
                wait(motion, remote.clock, timeout=30.0)
            except ServerGone as exc:
                errors.append(exc)

        watcher = threading.Thread(target=watch)
        watcher.start()
        time.sleep(0.3)
        server.pause()
        watcher.join(timeout=TIMEOUT + 5.0)
        assert not watcher.is_alive() and isinstance(errors[0], ServerStalled)
        time.sleep(PAUSE - TIMEOUT)
        server.resume()
        # the main thread's connection was not the one that timed out: the session lives on,
        # and so does the motion it started
        assert wait(motion, remote.clock, timeout=30.0) is MotionStatus.SUCCEEDED
        assert remote.link_stats()["timeouts"] == 1
    finally:
        remote.close()


def test_a_request_to_a_paused_server_from_a_new_connection_times_out(server: Subprocess
                                                                      ) -> None:
    server.pause()
    t0 = time.monotonic()
    with pytest.raises(ServerGone, match="cell server"):
        RemoteCell(server.address, server.key, connect_timeout=TIMEOUT, answer_timeout=TIMEOUT)
    assert time.monotonic() - t0 < TIMEOUT + 2.0
    server.resume()
    with RemoteCell(server.address, server.key, answer_timeout=TIMEOUT) as remote:
        assert isinstance(remote.arm.state(), ArmState)


def test_a_server_stalled_past_its_limit_safe_stops_the_cell_when_it_resumes(
        strict_server: Subprocess) -> None:
    # a client that does not wait on anything keeps its session (nothing timed out), so only
    # the server's own rule can stop the motion it started
    remote = RemoteCell(strict_server.address, strict_server.key, answer_timeout=30.0)
    try:
        motion = remote.arm.follow_joint_trajectory(*_a_move(remote, 20.0))
        time.sleep(0.3)
        strict_server.pause()
        time.sleep(PAUSE)
        strict_server.resume()
        until(lambda: motion.status is MotionStatus.STOPPED, 5.0, "the motion stopped")
        assert not remote.arm.state().moving
        stats = remote.server_stats()
        assert stats["stall_safe_stops"] == 1 and stats["last_stall"] >= PAUSE - 0.5
        assert remote.link_stats()["timeouts"] == 0     # the client never gave up
        again = remote.arm.follow_joint_trajectory(*_a_move(remote, 0.5))
        assert wait(again, remote.clock, timeout=10.0) is MotionStatus.SUCCEEDED
    finally:
        remote.close()


def test_a_stall_shorter_than_the_servers_limit_leaves_the_motion_running(
        server: Subprocess) -> None:
    remote = RemoteCell(server.address, server.key, answer_timeout=30.0)
    try:
        motion = remote.arm.follow_joint_trajectory(*_a_move(remote, 2.0))
        time.sleep(0.3)
        server.pause()
        time.sleep(PAUSE)
        server.resume()
        assert wait(motion, remote.clock, timeout=30.0) is MotionStatus.SUCCEEDED
        stats = remote.server_stats()
        assert stats["stalls"] >= 1 and stats["stall_safe_stops"] == 0
    finally:
        remote.close()


def test_while_the_server_is_known_stalled_requests_fail_at_once(server: Subprocess) -> None:
    remote = RemoteCell(server.address, server.key, answer_timeout=TIMEOUT)
    try:
        server.pause()
        with pytest.raises(ServerStalled):
            remote.arm.state()
        t0 = time.monotonic()
        for _ in range(5):              # a run winding down: safe stop, events, time stamps
            with pytest.raises(ServerStalled, match="stalled"):
                remote.clock.now()
        assert time.monotonic() - t0 < 0.5
        time.sleep(PROBE_EVERY)
        t0 = time.monotonic()
        with pytest.raises(ServerStalled):   # a probe waits a short handshake, not the limit
            remote.clock.now()
        assert time.monotonic() - t0 < PROBE_TIMEOUT + 1.0
        server.resume()
        time.sleep(PROBE_EVERY)
        assert isinstance(remote.arm.state(), ArmState)
        assert remote._link.stalled_for is None
    finally:
        remote.close()


def test_a_live_server_that_does_not_answer_is_stalled_not_absent(
        server: Subprocess, tmp_path: Path) -> None:
    ws = tmp_path / "ws"
    ws.mkdir()
    write_info(ws, ServerInfo(server.proc.pid, server.address, server.key.hex(), "realtime",
                              1.0, "fake cell", time.time(), stall_limit=SERVER_LIMIT))
    remote = connect(ws)
    assert remote is not None
    try:                                    # the server file's limit is the client's
        assert remote._link.answer_timeout == SERVER_LIMIT
    finally:
        remote.close()
    server.pause()
    with pytest.raises(ServerStalled) as stalled:
        connect(ws, timeout=TIMEOUT)
    message = str(stalled.value)
    assert f"pid {server.proc.pid}" in message and f"kill -CONT {server.proc.pid}" in message
    assert "`cell server stop`" in message and "\n" not in message
    assert stalled.value.kind == "busy"
    server.resume()
    _end(server)
    assert connect(ws, timeout=TIMEOUT) is None          # a dead server is no server


def test_a_motion_asked_for_before_a_stall_never_starts_after_it(server: Subprocess) -> None:
    remote = RemoteCell(server.address, server.key, answer_timeout=TIMEOUT)
    try:
        first = remote.arm.follow_joint_trajectory(*_a_move(remote, 0.2))
        assert wait(first, remote.clock, timeout=10.0) is MotionStatus.SUCCEEDED
        move = _a_move(remote, 2.0)
        q0 = np.asarray(remote.arm.state().q, dtype=float)
        server.pause()
        with pytest.raises(ServerStalled):      # the request waits in the socket, unread
            remote.arm.follow_joint_trajectory(*move)
        time.sleep(PAUSE - TIMEOUT)
        server.resume()
        time.sleep(PROBE_EVERY)
        # the server read the request after its client had gone, and dropped it
        until(lambda: remote.server_stats()["dropped"] == 1, 5.0, "the request dropped")
        assert not remote.arm.state().moving
        assert np.allclose(remote.arm.state().q, q0)
        after = remote.arm.follow_joint_trajectory(*_a_move(remote, 0.2))
        assert isinstance(after, RemoteMotion) and isinstance(first, RemoteMotion)
        assert after.id == first.id + 1          # no motion was made in between
        assert wait(after, remote.clock, timeout=10.0) is MotionStatus.SUCCEEDED
    finally:
        remote.close()
