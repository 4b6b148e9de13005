"""The console shows what is true within 200 ms, whoever changed it (issue 13): the wrist LEDs
and the Robot panel after another client drove the cell or a fault stopped the arm; the Skills
screen and its history dialog after the CLI deleted or restored a skill in another process;
with a cell server (its pushed store changes) and without one (the console's own watch on the
store's change stamp). Each test makes the change elsewhere and measures how long the screen
takes to show it."""

from __future__ import annotations

import asyncio
import contextlib
import os
import re
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _screen_text import screen_text
from _tui_helpers import fake_app, ready, run, settle, until

from console.tui.app import CellConsole, make_app
from console.tui.screens.history_dialog import HistoryDialog
from console.tui.screens.skills import SkillsScreen
from console.tui.widgets.skill_table import SkillTable
from engine.capabilities import FaultInjector
from engine.fake import default_fake_cell
from engine.remote import CellServer, RemoteCell
from engine.remote.info import new_authkey
from engine.store import Database, Skill, SkillStore
from engine.workspace import Workspace, open_workspace

#: What "at once" means for the operator [s].
BUDGET = 0.2
#: A test shares the two cores with the processes it starts (a `cell` command, a run, a
#: server) and the suite's own work: a change may take this many budgets before the test
#: fails. The figures measured are typically 20-150 ms (README); a late one is printed.
SLACK = 2.5


def check_latencies(latencies: list[float]) -> None:
    """Every change showed within :data:`BUDGET` x :data:`SLACK` (and, on a machine whose load
    average exceeds its number of cores, within that many times more: a starved process is
    late however it is written)."""
    n_cpus = os.cpu_count() or 1
    overload = max(1.0, os.getloadavg()[0] / n_cpus)
    late = [round(t, 3) for t in latencies if t >= BUDGET]
    if late:
        print(f"changes shown later than {BUDGET * 1000:.0f} ms: {late} s")
    assert max(latencies) < BUDGET * SLACK * overload, (latencies, f"load x{overload:.1f}")


CELL = [sys.executable, "-c", "from console.cli import main; main()"]


class Served:
    """A cell server of a fake cell on the workspace (in this process, a real socket), with
    the store's change stamp pushed as ``cell server start`` does."""

    def __init__(self, tmp_path: Path, ws: Workspace) -> None:
        self.key = bytes.fromhex(new_authkey())
        self.server = CellServer(default_fake_cell(), str(tmp_path / "s.sock"), self.key,
                                 store_stamp=Database(ws.store_dir).change_stamp,
                                 store_every=0.05)
        self.server.start()

    def client(self) -> RemoteCell:
        return RemoteCell(self.server.address, self.key)


@pytest.fixture
def workspace(tmp_path: Path) -> Workspace:
    return open_workspace(tmp_path / "ws")


@pytest.fixture
def served(tmp_path: Path, workspace: Workspace) -> Iterator[Served]:
    s = Served(tmp_path, workspace)
    yield s
    s.server.stop()


def served_app(served: Served, ws: Workspace) -> CellConsole:
    return make_app(ws, served.client, user="tester")


async def shown_within(pilot: Any, condition: Callable[[], bool], since: float,
                       what: str, timeout: float = 5.0) -> float:
    """Seconds from ``since`` until ``condition()`` holds on the screen (fails after
    ``timeout``)."""
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for the screen to show {what}:\n"
                                 f"{screen_text(pilot.app)}")
        await pilot.pause(0.01)
    return time.monotonic() - since


def _line(app: CellConsole, label: str) -> str:
    """The screen's row that holds ``label``."""
    return next((line for line in screen_text(app).splitlines() if label in line), "")


def _lit(app: CellConsole, label: str) -> bool:
    """The wrist panel's LED in front of ``label`` is lit (●)."""
    line = _line(app, label)
    return "●" in line.split(label)[0][-4:]


def _unlit(app: CellConsole, label: str) -> bool:
    line = _line(app, label)
    return "○" in line.split(label)[0][-4:]


# -- the cell ---------------------------------------------------------------------------------
def test_wrist_leds_and_robot_panel_follow_another_client_within_200_ms(
        served: Served, workspace: Workspace) -> None:
    app = served_app(served, workspace)
    other = served.client()

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            await until(pilot, lambda: app.driver is not None and app.driver.pushed,
                        what="the server's push")
            assert _unlit(app, "switch 1") and _unlit(app, "switch 2")
            latencies = []
            t0 = time.monotonic()
            other.arm.set_gravity_compensation(True)
            latencies.append(await shown_within(
                pilot, lambda: _lit(app, "switch 1") and "GRAVITY COMP" in screen_text(app),
                t0, "gravity compensation on"))
            t0 = time.monotonic()
            other.tool_changer.lock()           # a run latching a tool, as far as we can see
            latencies.append(await shown_within(
                pilot, lambda: _lit(app, "switch 2") and " locked" in _line(app, "changer"),
                t0, "the changer locked"))
            t0 = time.monotonic()
            other.tool_changer.unlock()         # opened elsewhere (a safe stop's recovery)
            other.arm.set_gravity_compensation(False)
            latencies.append(await shown_within(
                pilot, lambda: _unlit(app, "switch 2") and _unlit(app, "switch 1")
                and "unlocked" in _line(app, "changer")
                and "position control" in screen_text(app), t0, "the changer open"))
            t0 = time.monotonic()
            other.tool_changer.set_air(False)
            latencies.append(await shown_within(
                pilot, lambda: _unlit(app, "button B") and "air off" in _line(app, "changer"),
                t0, "the air off"))
            check_latencies(latencies)
            # the LEDs and the Robot panel came by push, not by reading the cell every tick
            assert app.driver is not None and app.driver.pushed

    try:
        run(go())
    finally:
        other.close()


def test_a_fault_elsewhere_shows_as_a_protective_stop_within_200_ms(
        served: Served, workspace: Workspace) -> None:
    app = served_app(served, workspace)
    other = served.client()

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            await until(pilot, lambda: app.driver is not None and app.driver.pushed,
                        what="the server's push")
            assert "PROTECTIVE STOP" not in screen_text(app)
            assert isinstance(other, FaultInjector)
            other.inject_fault("collision")         # the next motion stops half-way
            q0 = np.asarray(other.arm.state().q, dtype=float)
            other.arm.follow_joint_trajectory([0.0, 1.0], [q0, q0 + 0.2])
            end = time.monotonic() + 10
            while not other.arm.state().protective_stop:
                assert time.monotonic() < end, "the collision did not stop the arm"
                await pilot.pause(0.005)
            stopped = time.monotonic()
            latency = await shown_within(pilot, lambda: "PROTECTIVE STOP" in screen_text(app),
                                         stopped, "the protective stop")
            check_latencies([latency])
            other.arm.reset_protective_stop()       # reset elsewhere too
            reset = time.monotonic()
            latency = await shown_within(
                pilot, lambda: "PROTECTIVE STOP" not in screen_text(app), reset, "the reset")
            check_latencies([latency])

    try:
        run(go())
    finally:
        other.close()


# -- the store --------------------------------------------------------------------------------
def _seed(store: SkillStore) -> None:
    store.put(Skill("home", "joint_pose", {"q": [0.0] * 7}))
    store.put(Skill("home", "joint_pose", {"q": [0.1] * 7}), expected_version=1)
    store.put(Skill("pick", "joint_pose", {"q": [0.2] * 7}))


async def _cli(ws: Workspace, done: Callable[[SkillStore], bool], *args: str
               ) -> tuple[float, asyncio.subprocess.Process]:
    """Start ``cell ARGS --home WS`` in another process while the console runs; returns the
    monotonic time its change is in the store (``done(store)``, looked at by the test itself
    whenever the store's change stamp moved, checked every 5 ms) and the process (await its
    end)."""
    store = SkillStore(ws.store_dir)
    stamp = store.db.change_stamp()
    proc = await asyncio.create_subprocess_exec(*CELL, *args, "--home", str(ws.root),
                                                stdout=asyncio.subprocess.PIPE,
                                                stderr=asyncio.subprocess.PIPE)
    while True:
        if store.db.change_stamp() != stamp:        # look closer only after a write
            stamp = store.db.change_stamp()
            if done(store):
                break
        if proc.returncode is not None:
            out, err = await proc.communicate()
            raise AssertionError(f"cell {' '.join(args)} did not do it: {out!r} {err!r}")
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(asyncio.shield(proc.wait()), 0.005)
    return time.monotonic(), proc


async def _ended(proc: asyncio.subprocess.Process) -> None:
    out, err = await proc.communicate()
    assert proc.returncode == 0, (out, err)


def _skills_rows(app: CellConsole) -> set[str]:
    return set(app.screen.query_one(SkillTable).infos) if isinstance(app.screen,
                                                                      SkillsScreen) else set()


def _skills_screen_follows_the_cli(app: CellConsole, ws: Workspace) -> None:
    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await until(pilot, lambda: app.control_known, what="control")
            await pilot.press("f2")
            await until(pilot, lambda: _skills_rows(app) == {"home", "pick"}, what="skills")
            await settle(pilot)
            written, proc = await _cli(ws, lambda st: "pick" not in st, "skills", "rm",
                                       "pick")
            deleted = await shown_within(pilot, lambda: "pick" not in screen_text(app),
                                         written, "pick gone")
            await _ended(proc)
            await pilot.press("h")                   # history of home, open while ...
            await until(pilot, lambda: isinstance(app.screen, HistoryDialog), what="history")
            written, proc = await _cli(ws, lambda st: st.info("home").version == 3,
                                       "skills", "restore", "home", "1")   # ... restored
            restored = await shown_within(
                pilot, lambda: re.search(r"\b3\s+joint_pose.*current", _line(app, "current"))
                is not None, written,
                "the restored version in the history dialog")
            await _ended(proc)
            await pilot.press("escape")
            await until(pilot, lambda: isinstance(app.screen, SkillsScreen), what="skills")
            assert re.search(r"home\s+joint_pose\s+3\s", _line(app, "home"))  # v3 shown
            check_latencies([deleted, restored])

    run(go())


def test_skills_screen_follows_the_cli_through_the_servers_push(
        served: Served, workspace: Workspace) -> None:
    _seed(SkillStore(workspace.store_dir))
    app = served_app(served, workspace)
    _skills_screen_follows_the_cli(app, workspace)


def test_skills_screen_follows_the_cli_without_a_server(tmp_path: Path) -> None:
    app = fake_app(tmp_path, cell_factory=None)
    _seed(app.ctx.store)
    _skills_screen_follows_the_cli(app, app.ctx.workspace)
    assert app.driver is None and app.store_stamp is not None   # told by the console's watch
