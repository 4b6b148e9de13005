"""Pilot tests of calibrating a component on the Teach screen (thesis 3.2): the first calibration
stores the frame; over a stored frame a confirmation shows both poses, ``n``/Escape keeps the
stored frame and ``y`` replaces it (the old version stays in the store's history). A frame
calibrated by the engine program is seen the same way."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from _tui_helpers import fake_app, ready, run, settle, until

from console.tui.app import CellConsole
from console.tui.screens.dialogs import OverwriteFrameDialog, PromptDialog
from engine.operations.frames import CalibratedFrames, calibrate_by_guidance, list_frames
from engine.ports import Cell


def _move_to_gripper(cell: Cell) -> None:
    """The operator guides the flange onto the gripper's coupling (a straight line)."""
    goal = next(c for c in cell.components() if c.name == "gripper").coupling
    cur = cell.arm.state().tool_pose
    t = np.linspace(0.0, 0.5, 26)
    s = t / t[-1]
    poses = np.array([np.r_[cur[:3] + si * (goal[:3] - cur[:3]), cur[3:]] for si in s])
    cell.arm.follow_cartesian_trajectory(t, poses)


async def _latch_onto_gripper(pilot: Any) -> None:
    app = pilot.app
    await ready(pilot)
    app.driver.submit(_move_to_gripper)
    await until(pilot, lambda: not app.snapshot.moving and
                abs(app.snapshot.tool_pose[1] - 0.45) < 1e-3, what="the flange at the coupling")
    await pilot.press("2")                                 # switch 2: lock onto it
    await until(pilot, lambda: app.snapshot.attached == "gripper", what="latched")


async def _calibrate(pilot: Any) -> None:
    """``c`` and Enter on the default name (the attached component)."""
    app = pilot.app
    await pilot.press("c")
    await until(pilot, lambda: isinstance(app.screen, PromptDialog), what="the name prompt")
    await pilot.press("enter")


def _frames(app: CellConsole) -> CalibratedFrames:
    return CalibratedFrames(app.ctx.store)


def _dialog_text(app: CellConsole) -> str:
    return " ".join(str(w.render()) for w in app.screen.query("Label"))


def test_first_calibration_stores_and_the_second_asks_before_overwriting(tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await _latch_onto_gripper(pilot)
            flange = app.snapshot.tool_pose.copy()
            await _calibrate(pilot)                        # no stored frame: stored at once
            await settle(pilot)
            assert not isinstance(app.screen, OverwriteFrameDialog)
            first = _frames(app).get("gripper")
            assert first.version == 1
            assert np.allclose(first.pose, flange, atol=1e-9) and first.method == "teach"
            await until(pilot, lambda: np.allclose(app.cell.frames.get("gripper"), flange),
                        what="the frame on the cell")
            # again: a confirmation first; n keeps the stored frame
            await _calibrate(pilot)
            await until(pilot, lambda: isinstance(app.screen, OverwriteFrameDialog),
                        what="the overwrite confirmation")
            text = _dialog_text(app)
            assert "version 1" in text and first.written_by in text
            assert "0.00 mm in position, 0.00° in rotation" in text
            assert "stays in the history" in text
            await pilot.press("n")
            await settle(pilot)
            assert not isinstance(app.screen, OverwriteFrameDialog)
            kept = _frames(app).get("gripper")
            assert kept.version == 1 and np.array_equal(kept.pose, first.pose)
            assert kept.written_at == first.written_at
            # Escape keeps it too
            await _calibrate(pilot)
            await until(pilot, lambda: isinstance(app.screen, OverwriteFrameDialog))
            await pilot.press("escape")
            await settle(pilot)
            assert _frames(app).get("gripper").version == 1
            # y overwrites: version 2, version 1 in the history
            await _calibrate(pilot)
            await until(pilot, lambda: isinstance(app.screen, OverwriteFrameDialog))
            await pilot.press("y")
            await settle(pilot)
            second = _frames(app).get("gripper")
            assert second.version == 2
            assert np.allclose(second.pose, flange, atol=1e-9)
            assert [(h.version, h.pose.tolist()) for h in _frames(app).history("gripper")] == [
                (1, first.pose.tolist())]

    run(go())


def test_overwrite_dialog_shows_both_poses_and_y_replaces_an_older_frame(tmp_path: Path) -> None:
    app = fake_app(tmp_path)
    half = np.radians(2.0) / 2.0                           # 2 degrees about z, 3 mm along x

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await _latch_onto_gripper(pilot)
            flange = app.snapshot.tool_pose.copy()
            w, x, y, z = flange[3:]
            c, s = np.cos(half), np.sin(half)             # q_old = q_flange * (c, 0, 0, s)
            q_old = np.array([c * w - s * z, c * x + s * y, c * y - s * x, c * z + s * w])
            old = np.r_[flange[:3] + [0.003, 0.0, 0.0], q_old]
            colleague = CalibratedFrames(app.ctx.store,
                                         lambda: ("colleague@cell", "2026-01-02T03:04:05+00:00"))
            colleague.put("gripper", old, expected_version=None)
            on_cell = app.cell.frames.get("gripper")
            await _calibrate(pilot)
            await until(pilot, lambda: isinstance(app.screen, OverwriteFrameDialog),
                        what="the overwrite confirmation")
            text = _dialog_text(app)
            assert "version 1" in text and "colleague@cell" in text
            assert "2026-01-02 03:04:05 UTC" in text
            assert f"{old[0] * 1e3:.2f}" in text and f"{flange[0] * 1e3:.2f}" in text
            assert f"{flange[1] * 1e3:.2f}" in text and f"{flange[2] * 1e3:.2f}" in text
            assert "3.00 mm in position, 2.00° in rotation" in text
            await pilot.press("n")                         # keep the colleague's frame
            await settle(pilot)
            kept = _frames(app).get("gripper")
            assert kept.version == 1 and np.allclose(kept.pose, old, atol=1e-12)
            assert np.array_equal(app.cell.frames.get("gripper"), on_cell)
            await _calibrate(pilot)
            await until(pilot, lambda: isinstance(app.screen, OverwriteFrameDialog))
            await pilot.press("y")
            await settle(pilot)
            new = _frames(app).get("gripper")
            assert new.version == 2 and new.written_by != "colleague@cell"
            assert np.allclose(new.pose, flange, atol=1e-9)
            (hist,) = _frames(app).history("gripper")
            assert hist.version == 1 and hist.written_by == "colleague@cell"
            assert np.allclose(hist.pose, old, atol=1e-12)
            await until(pilot, lambda: np.allclose(app.cell.frames.get("gripper"), flange),
                        what="the new frame on the cell")

    run(go())


def test_a_frame_calibrated_by_the_engine_program_is_seen_by_the_teach_screen(
        tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            app.driver.submit(_move_to_gripper)
            await until(pilot, lambda: not app.snapshot.moving and
                        abs(app.snapshot.tool_pose[1] - 0.45) < 1e-3, what="at the coupling")
            frames = CalibratedFrames(app.ctx.store)
            done = app.driver.submit(lambda cell: calibrate_by_guidance(
                cell, frames, "gripper", unlatch=False))        # a script's calibration
            await until(pilot, done.done, what="the program")
            report, frame = done.result()
            assert report.ok and frame.version == 1 and frame.method == "program"
            await until(pilot, lambda: app.snapshot.attached == "gripper", what="latched")
            # the frames listing shows it calibrated, with its version; the rest nominal
            listing = app.driver.submit(lambda cell: list_frames(frames, cell.frames))
            await until(pilot, listing.done)
            entries = {e.name: e for e in listing.result()}
            cal = entries["gripper"].calibration
            assert cal is not None and cal.version == 1 and cal.method == "program"
            assert entries["gripper"].in_sync
            assert not any(e.calibrated for n, e in entries.items() if n != "gripper")
            # the Teach screen asks before replacing it, naming the program's version
            await _calibrate(pilot)
            await until(pilot, lambda: isinstance(app.screen, OverwriteFrameDialog),
                        what="the overwrite confirmation")
            text = _dialog_text(app)
            assert "version 1" in text and "by calibrate_component" in text
            assert frame.written_by in text
            await pilot.press("y")
            await settle(pilot)
            assert _frames(app).get("gripper").version == 2
            assert _frames(app).get("gripper").method == "teach"
            assert [h.method for h in _frames(app).history("gripper")] == ["program"]

    run(go())
