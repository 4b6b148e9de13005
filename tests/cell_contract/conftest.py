"""The ``cell`` fixture: one fresh cell per test, over every implementation of the ports.

"fake" is :func:`engine.fake.default_fake_cell`; "sim" is ``sim.cell.make_sim_cell(config=None,
seed=0)`` and is skipped (with the reason) while that factory does not exist. "remote-fake" and
"remote-sim" are the same cells served by an :class:`engine.remote.CellServer` (lockstep, a real
Unix socket) and used through a :class:`engine.remote.RemoteCell`: every rule holds over the
wire too, and the client offers the capabilities (``FaultInjector``) the served cell has.
"""

from __future__ import annotations

import importlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from typing import Any

import pytest

from engine.capabilities import Closeable
from engine.fake import default_fake_cell

IMPLEMENTATIONS = ("fake", "sim", "remote-fake", "remote-sim")


class ServedCell:
    """A served cell's client that stops its server on close."""

    def __init__(self, inner: Any) -> None:
        from engine.remote import CellServer, RemoteCell
        from engine.remote.info import new_authkey

        self.folder = tempfile.mkdtemp(prefix="acell-")
        key = bytes.fromhex(new_authkey())
        self.inner = inner
        self.server = CellServer(inner, os.path.join(self.folder, "s.sock"), key,
                                 mode="lockstep")
        self.server.start()
        self.remote = RemoteCell(self.server.address, key)

    def close(self) -> None:
        self.remote.close()
        self.server.stop()
        if isinstance(self.inner, Closeable):
            self.inner.close()
        shutil.rmtree(self.folder, ignore_errors=True)


_SERVED: dict[int, ServedCell] = {}


def make_cell(implementation: str) -> Any:
    """A fresh default cell of ``implementation`` (skips when the sim is not there yet)."""
    if implementation.startswith("remote-"):
        served = ServedCell(make_cell(implementation.removeprefix("remote-")))
        _SERVED[id(served.remote)] = served
        return served.remote
    if implementation == "fake":
        return default_fake_cell()
    try:
        module = importlib.import_module("sim.cell")
    except ModuleNotFoundError as err:
        if err.name not in ("sim.cell", "sim"):
            raise
        pytest.skip(f"sim.cell does not exist yet ({err})")
    factory = getattr(module, "make_sim_cell", None)
    if factory is None:
        pytest.skip("sim.cell has no make_sim_cell(config=None, seed=0) yet")
    return factory(config=None, seed=0)


def close_cell(c: Any) -> None:
    """Close a cell made by :func:`make_cell` (a served one: its server too)."""
    served = _SERVED.pop(id(c), None)
    if served is not None:
        served.close()
    elif isinstance(c, Closeable):
        c.close()


@pytest.fixture(params=IMPLEMENTATIONS)
def cell(request: pytest.FixtureRequest) -> Iterator[Any]:
    c = make_cell(request.param)
    yield c
    close_cell(c)
