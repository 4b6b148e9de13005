"""Captures (marks and recordings) are kept in the workspace until saved or discarded (issue 13):
a console killed with SIGKILL loses none; the next console on the workspace offers them back;
saving or discarding one forgets it."""

from __future__ import annotations

import os
import re
import shutil
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pexpect
import pytest
from _screen_text import screen_text
from _tui_helpers import fake_app, ready, run, settle, until

from console.tui.screens.dialogs import ConfirmDialog, SaveCaptureDialog
from console.tui.screens.teach import TeachScreen
from console.tui.widgets.capture_buffer import CaptureBuffer
from engine.demonstration import Capture
from engine.errors import BadInput
from engine.operations.captures import (
    CAPTURE_FOLDER,
    KeptCaptures,
    capture_from_dict,
    dict_from_capture,
)
from engine.workspace import open_workspace


def _cell() -> str:
    exe = Path(sys.executable).with_name("cell")
    found = str(exe) if exe.exists() else shutil.which("cell")
    if found is None:
        pytest.skip("the cell script is not installed")
    return found


def _recording(rng: np.random.Generator) -> Capture:
    t = np.linspace(0.0, 1.5, 40)
    y = rng.normal(size=(40, 7))
    poses = np.hstack([rng.normal(size=(40, 3)), np.tile([1.0, 0.0, 0.0, 0.0], (40, 1))])
    return Capture(id=7, type="recording", taken_at="2026-12-20T00:00:01.000000Z",
                   cell_time=3.25, tool="gripper", q=y[-1], tool_pose=poses[-1],
                   cell_state={"tool": "gripper", "rail_position": 0.5, "table_index": 2,
                               "hexapods": {"h1": {"brakes_engaged": True}}},
                   source="wrist", user="ann", t=t, y=y, poses=poses)


def test_a_capture_round_trips_through_its_file(tmp_path: Path) -> None:
    rng = np.random.default_rng(13)
    cap = _recording(rng)
    kept = KeptCaptures(open_workspace(tmp_path / "ws"))
    key = kept.keep(cap)
    [(got_key, got)] = kept.load()
    assert got_key == key
    for name in ("t", "y", "poses", "q", "tool_pose"):
        np.testing.assert_array_equal(getattr(got, name), getattr(cap, name))
    assert (got.id, got.type, got.taken_at, got.cell_time, got.tool, got.cell_state,
            got.source, got.user) == (cap.id, cap.type, cap.taken_at, cap.cell_time, cap.tool,
                                      cap.cell_state, cap.source, cap.user)
    assert got.duration == pytest.approx(1.5)
    kept.drop(key)
    kept.drop(key)                                  # gone already is fine
    assert kept.load() == []


def test_a_kept_file_that_does_not_read_is_set_aside(tmp_path: Path) -> None:
    ws = open_workspace(tmp_path / "ws")
    kept = KeptCaptures(ws)
    good = kept.keep(_recording(np.random.default_rng(1)))
    bad = ws.root / CAPTURE_FOLDER / "broken.json"
    bad.write_text('{"format": 1, "type": "mark"')
    writing = ws.root / CAPTURE_FOLDER / ".tmp-now.json"      # another console writing now
    writing.write_text('{"format": 1')
    killed = ws.root / CAPTURE_FOLDER / ".tmp-old.json"       # a write killed long ago
    killed.write_text('{"format": 1')
    os.utime(killed, (time.time() - 3600, time.time() - 3600))
    assert [k for k, _ in kept.load()] == [good]
    assert writing.exists() and not killed.exists()
    assert not bad.exists() and bad.with_name("broken.json.bad").exists()
    with pytest.raises(BadInput, match="expected a capture"):
        capture_from_dict({**dict_from_capture(_recording(np.random.default_rng(2))),
                           "tool_pose": [1.0, 2.0]})


ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]|\x1b[()][A-Za-z0-9]|\x1b[>=]")


def _kept_files(home: Path) -> list[Path]:
    folder = home / CAPTURE_FOLDER
    return sorted(p for p in folder.glob("*.json") if not p.name.startswith(".")) \
        if folder.is_dir() else []


def test_captures_survive_a_killed_console_and_are_offered_back(tmp_path: Path) -> None:
    home = tmp_path / "ws"
    env = {**os.environ, "CELL_HOME": str(home), "CELL_CONSOLE_CELL": "fake",
           "TERM": "xterm-256color", "TEXTUAL_ANIMATIONS": "none", "COLUMNS": "80",
           "LINES": "24"}
    env.pop("TEXTUAL", None)
    child = pexpect.spawn(_cell(), [], env=env, dimensions=(24, 80), encoding="utf-8",
                          timeout=30)
    try:
        child.expect("Captures")
        child.expect("in control")
        child.send("a")
        child.expect("mark")
        child.send("a")
        end = time.monotonic() + 10
        while len(_kept_files(home)) < 2:           # written when taken, not at exit
            assert time.monotonic() < end, "the marks were not kept in the workspace"
            time.sleep(0.02)
        child.kill(signal.SIGKILL)                 # an SSH drop, a crash: no clean exit
        child.expect(pexpect.EOF)
    finally:
        child.close(force=True)
    assert len(_kept_files(home)) == 2

    app = fake_app(tmp_path)                        # the next console on the workspace
    assert app.ctx.workspace.root == home

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            buffer = app.screen.query_one(CaptureBuffer)
            await until(pilot, lambda: buffer.row_count == 2, what="the kept captures")
            assert isinstance(app.screen, TeachScreen)
            text = screen_text(app)
            assert "2 kept captures are back" in text
            assert text.count("mark [") == 2
            if not app.in_control:                  # the killed console's lease has not lapsed
                await pilot.press("ctrl+t")
                await until(pilot, lambda: isinstance(app.screen, ConfirmDialog))
                await pilot.press("y")
                await until(pilot, lambda: app.in_control
                            and isinstance(app.screen, TeachScreen), what="control")
            await pilot.press("x")                  # discard one: forgotten
            await until(pilot, lambda: len(_kept_files(home)) == 1, what="the discard")
            await pilot.press("ctrl+s")             # save the other: forgotten
            await until(pilot, lambda: isinstance(app.screen, SaveCaptureDialog))
            await pilot.press(*"kept_home", "enter")
            await settle(pilot)
            assert app.ctx.store.names() == ["kept_home"]
            await until(pilot, lambda: not _kept_files(home), what="the save")
            await pilot.press("a")                  # a new one is kept again
            await until(pilot, lambda: len(_kept_files(home)) == 1, what="the new mark")

    run(go())
    again = fake_app(tmp_path)

    async def reopened() -> None:
        async with again.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            buffer = again.screen.query_one(CaptureBuffer)
            await until(pilot, lambda: buffer.row_count == 1, what="the last mark")
            assert [c.type for c in buffer.captures.values()] == ["mark"]

    run(reopened())
