"""Shared set-up of the cell-server tests: a served fake cell and a raw client that speaks the
wire by hand (to send what the typed client never would)."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from engine.fake import FakeCell, default_fake_cell
from engine.ports import Cell
from engine.remote import CellServer, RemoteCell
from engine.remote.info import new_authkey
from engine.remote.wire import authenticate


@dataclass
class Served:
    """A server on a real Unix socket, its key and the cell it serves."""

    server: CellServer
    key: bytes
    cell: Cell

    def client(self, **kwargs: Any) -> RemoteCell:
        return RemoteCell(self.server.address, self.key, **kwargs)

    def raw(self) -> RawClient:
        return RawClient(self.server.address, self.key)


def serve(tmp_path: Path, cell: Cell | None = None, **kwargs: Any) -> Served:
    """Start a server of ``cell`` (a fresh fake cell when None) in this process."""
    key = bytes.fromhex(new_authkey())
    served: Cell = cell if cell is not None else default_fake_cell()
    server = CellServer(served, str(tmp_path / "s.sock"), key, **kwargs)
    server.start()
    return Served(server, key, served)


def fake(served: Served) -> FakeCell:
    assert isinstance(served.cell, FakeCell)
    return served.cell


class RawClient:
    """One authenticated connection; :meth:`ask` sends a request tuple and returns the reply."""

    def __init__(self, address: str, key: bytes) -> None:
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        sock.connect(address)
        self.conn = authenticate(sock, key, 5.0, server=False)
        self._ids = 100

    def send(self, message: object) -> None:
        self.conn.send(message)

    def receive(self, timeout: float = 5.0) -> Any:
        assert self.conn.poll(timeout), "the server did not answer"
        return self.conn.recv()

    def ask(self, op: str, *args: Any) -> tuple[int, str, Any]:
        self._ids += 1
        self.send((self._ids, op, args))
        rid, status, value = self.receive()
        assert rid == self._ids
        return rid, status, value

    def call(self, path: str, method: str, *args: Any, **kwargs: Any) -> tuple[str, Any]:
        _, status, value = self.ask("call", path, method, args, kwargs)
        return status, value

    def close(self) -> None:
        self.conn.close()


def until(predicate: Callable[[], bool], timeout: float = 3.0, what: str = "") -> float:
    """Wait (polling the test's own condition) until ``predicate()``; returns the seconds it
    took."""
    t0 = time.monotonic()
    while not predicate():
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(0.005)
    return time.monotonic() - t0
