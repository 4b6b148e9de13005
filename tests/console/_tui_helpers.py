"""Helpers of the console pilot tests: a fresh workspace, the app on the fake cell, waits."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from console.tui.app import CellConsole, make_app
from engine.fake import default_fake_cell
from engine.workspace import open_workspace


def fake_app(tmp_path: Path, **kwargs: Any) -> CellConsole:
    """The console on a fresh workspace in ``tmp_path`` with the scripted fake cell."""
    ws = open_workspace(tmp_path / "ws")
    kwargs.setdefault("cell_factory", default_fake_cell)
    kwargs.setdefault("user", "tester")
    return make_app(ws, **kwargs)


async def until(pilot: Any, condition: Callable[[], bool], timeout: float = 5.0,
                what: str = "condition") -> None:
    """Let the app run until ``condition()`` holds (fails the test after ``timeout`` s)."""
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        await pilot.pause(0.02)


async def ready(pilot: Any) -> None:
    """Wait for the cell driver's first snapshot and the answer about control."""
    app = pilot.app
    await until(pilot, lambda: app.driver is not None and app.snapshot is not None,
                what="the cell")
    await until(pilot, lambda: app.control_known, what="the control lease")


async def settle(pilot: Any) -> None:
    """Wait for the thread workers (saves, loads) and the messages they post."""
    app = pilot.app
    for _ in range(3):
        await app.workers.wait_for_complete()
        await pilot.pause(0.05)


def run(coro: Any) -> Any:
    """Run a pilot coroutine from a plain (sync) pytest test."""
    return asyncio.run(coro)
