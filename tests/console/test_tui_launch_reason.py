"""The Launches box says why a launch failed (it used to say ``refused`` or ``died`` and wrap
the reason out of its four lines): the reason of the selected or most recent failed launch
under its row, cut to the box with an ellipsis, the whole reason in the box's tooltip and on
Enter; a launch refused or dying in another process shows its reason without a key press."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from _screen_text import screen_text
from _tui_helpers import fake_app, run, until
from textual.widgets import DataTable

from console.tui.app import CellConsole
from console.tui.screens.dialogs import ConfirmDialog
from console.tui.screens.sequences import SequencesScreen
from console.tui.widgets.launch_list import (
    LaunchList,
    explained,
    full_reasons,
    launch_rows,
    launches_text,
    reason_lines,
)
from engine.operations.runs_launch import LaunchRequest, LaunchStatus, launch, launch_status

ASK = """\
outcomes: [finished, failed]
states:
  ask:
    type: confirm
    args: {message: "Is the part in place?"}
    transitions: {confirmed: finished, rejected: failed, failed: failed}
"""
CELL = Path(sys.executable).with_name("cell")
#: The Launches box's inner width and height at 80x24 (30 columns, border and padding).
BOX_WIDTH, BOX_HEIGHT = 26, 4


def _app(tmp_path: Path) -> CellConsole:
    app = fake_app(tmp_path, cell_factory=None, extras={"run_cell": "fake"})
    beh = app.ctx.workspace.behaviours_dir
    beh.mkdir(parents=True, exist_ok=True)
    (beh / "ask.yaml").write_text(ASK)
    return app


def _sequences_screen(app: CellConsole) -> SequencesScreen | None:
    """The Sequences screen, also under a dialog it opened."""
    return next((s for s in app.screen_stack if isinstance(s, SequencesScreen)), None)


async def _sequences(pilot: Any) -> SequencesScreen:
    app = pilot.app
    await until(pilot, lambda: app.control_known, what="control")
    await pilot.press("f3")
    await until(pilot, lambda: (s := _sequences_screen(app)) is not None and "ask" in s.trees,
                timeout=20.0, what="the behaviours")
    screen = _sequences_screen(app)
    assert screen is not None
    return screen


def _box(app: CellConsole) -> list[str]:
    """The Launches box's inner lines as shown (rows 10-13 of the left column at 80x24)."""
    lines = screen_text(app).splitlines()
    top = next(i for i, s in enumerate(lines) if "Launches" in s)
    return [s[2:28].rstrip() for s in lines[top + 1:top + 1 + BOX_HEIGHT]]


def _kill(pid: int | None) -> None:
    if pid is not None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(pid, signal.SIGTERM)


def test_a_launch_refused_elsewhere_shows_its_reason_without_a_key_press(
        tmp_path: Path) -> None:
    """``cell run ask`` holds the cell; another client launches ``ask`` through the engine
    (as another console would): this console, untouched, shows the refusal and its reason."""
    app = _app(tmp_path)
    store, ws = app.ctx.store, app.ctx.workspace
    holder = subprocess.Popen([str(CELL), "run", "ask", "--cell", "fake", "--operator", "store",
                               "--home", str(ws.root)], stdin=subprocess.DEVNULL,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              start_new_session=True)
    launched: list[str] = []

    async def go() -> None:
        async with app.run_test(size=(80, 24), notifications=True) as pilot:
            screen = await _sequences(pilot)
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog), timeout=30,
                        what="the other run's question")
            app.pop_screen()                                # it holds the cell meanwhile
            status = launch(store, ws, LaunchRequest("ask"), user="elsewhere",
                            command=[str(CELL), "run", "--cell", "fake"])
            launched.append(status.launch)
            end = time.monotonic() + 30
            while launch_status(store, status.launch).status != "refused":
                assert time.monotonic() < end, launch_status(store, status.launch)
                await pilot.pause(0.02)
            reason = launch_status(store, status.launch).reason
            assert reason.startswith("cell busy: run R")
            # no key pressed since: the box shows the refusal and the start of its reason
            await until(pilot, lambda: any(s.endswith("ask refused") for s in _box(app)),
                        timeout=5, what=f"the refusal in the box: {_box(app)}")
            box = _box(app)
            row = next(i for i, s in enumerate(box) if s.endswith("ask refused"))
            assert box[row + 1].startswith("  cell busy: run"), box
            # the reason on the lines left, cut with an ellipsis
            assert all(s.startswith("  ") for s in box[row + 1:]) and box[-1].endswith("…")
            shown = "".join(box[row + 1:])[:-1].replace(" ", "")
            assert reason.replace(" ", "").startswith(shown), (box, reason)
            lines = screen_text(app).splitlines()
            assert len(lines) == 24 and max(len(s) for s in lines) <= 80
            launches = screen.query_one(LaunchList)
            assert reason in str(launches.tooltip)            # the whole reason
            # Enter on the box (Tab from the behaviours) tells the whole reason
            assert screen.query_one(DataTable).has_focus
            assert status.launch not in screen_text(app)
            await pilot.press("tab")
            assert launches.has_focus and launches.selected == status.launch
            await pilot.press("enter")
            await until(pilot, lambda: status.launch in screen_text(app), timeout=5,
                        what="the whole outcome")
            text = screen_text(app)
            assert "by user" in text and "Launch at" in text, text

    try:
        run(go())
    finally:
        _kill(holder.pid)
        holder.communicate(timeout=30)
        for launch_id in launched:
            _kill(launch_status(store, launch_id).pid)


def test_a_launch_dying_in_another_process_shows_why(tmp_path: Path) -> None:
    """A launch made elsewhere whose process dies before it reports: ``died`` and how it
    ended, with the last line of its log, without a key press."""
    app = _app(tmp_path)
    store, ws = app.ctx.store, app.ctx.workspace
    dies = [sys.executable, "-c", "import sys; print('no cell on this computer'); sys.exit(3)"]

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await _sequences(pilot)
            status = launch(store, ws, LaunchRequest("ask"), command=dies, user="elsewhere")
            end = time.monotonic() + 30
            while launch_status(store, status.launch).status != "died":
                assert time.monotonic() < end, launch_status(store, status.launch)
                await pilot.pause(0.02)
            await until(pilot, lambda: any(s.endswith("ask died") for s in _box(app)),
                        timeout=5, what=f"the failure in the box: {_box(app)}")
            box = _box(app)
            row = next(i for i, s in enumerate(box) if s.endswith("ask died"))
            assert box[row + 1] == "  the run process (pid", box
            assert box[row + 2].startswith(f"  {status.pid}) exited with"), box
            whole = launch_status(store, status.launch).reason
            assert whole.endswith("no cell on this computer")
            assert whole in str(app.screen.query_one(LaunchList).tooltip)

    run(go())


def _launch(status: str, launch_id: str = "L1", **fields: Any) -> LaunchStatus:
    return LaunchStatus(launch=launch_id, behaviour="headlight_x07", params={},
                        autonomy="high", user="ada", host="h",
                        created="2026-01-01T00:00:00.000000Z", pid=1, log="x.log",
                        status=status, **fields)  # type: ignore[arg-type]


BUSY = ("cell busy: run R20261220-072052-b552 by user root since 2026-12-20T07:20:52Z; wait "
        "for it, or stop it with `cell runs abort R20261220-072052-b552`")


def test_the_reason_fits_the_box_and_follows_the_selection() -> None:
    launches = [_launch("running", "L4", run="R4"), _launch("refused", "L3", reason=BUSY),
                _launch("finished", "L2", run="R2", outcome="finished"),
                _launch("died", "L1", reason="the run process (pid 9) exited with code 2")]
    rows = launch_rows(launches, BOX_WIDTH, BOX_HEIGHT)
    lines = [r.text.plain for r in rows]
    assert len(lines) == BOX_HEIGHT and max(len(s) for s in lines) <= BOX_WIDTH
    # the most recent failure (not the newest launch) is explained under its row
    assert explained(launches) == 1
    assert [r.index for r in rows] == [0, 1, 1, 1]
    assert lines[1].endswith("refused") and lines[2] == "  cell busy: run"
    assert lines[3].endswith("…")
    # the older failure selected: the rows in between give way, its reason shows
    rows = launch_rows(launches, BOX_WIDTH, BOX_HEIGHT, selected="L1")
    assert [r.index for r in rows] == [0, 3, 3, 3]
    assert rows[1].text.plain.startswith("▸") and rows[1].text.plain.endswith("died")
    assert rows[2].text.plain == "  the run process (pid 9)"
    # a launch that did not fail selected: no reason, every row fits
    assert [r.index for r in launch_rows(launches, BOX_WIDTH, BOX_HEIGHT, "L2")] == \
        [0, 1, 2, 3]
    # a lone failure takes the lines nobody else needs
    alone = launch_rows(launches[1:2], BOX_WIDTH, BOX_HEIGHT)
    assert len(alone) == BOX_HEIGHT and alone[-1].text.plain.endswith("…")
    assert reason_lines("short", BOX_WIDTH) == ["  short"]
    text = full_reasons(launches)
    assert BUSY in text and "exited with code 2" in text and "running" not in text
    assert launches_text([], BOX_WIDTH, BOX_HEIGHT).plain == "none yet (s starts a run)"
    names = {r.text.plain.split()[1] for r in launch_rows(launches, BOX_WIDTH, BOX_HEIGHT)
             if not r.text.plain.startswith(" ")}
    assert all(n.endswith("x07") for n in names), names        # cut in the middle
