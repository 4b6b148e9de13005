"""Pilot tests of the Teach screen: the wrist keys, marks, saving (never silently over a name,
and only after every check passed), guiding, recording a demonstration into an AL-DMP."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from _tui_helpers import fake_app, ready, run, settle, until
from textual.widgets import Select

from console.tui.screens.dialogs import ConfirmDialog, PromptDialog, SaveCaptureDialog
from console.tui.widgets.capture_buffer import CaptureBuffer
from console.tui.widgets.journal_log import JournalLog
from engine.operations import wrist
from engine.operations.frames import CalibratedFrames
from engine.ports import Cell
from engine.store import Skill


def test_mark_save_and_overwrite_with_confirmation(tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            store = app.ctx.store
            await pilot.press("a")
            await until(pilot, lambda: app.screen.query_one(CaptureBuffer).row_count == 1,
                        what="the mark")
            await pilot.press("ctrl+s")
            await until(pilot, lambda: isinstance(app.screen, SaveCaptureDialog))
            await pilot.press(*"home", "enter")
            await settle(pilot)
            assert store.names() == ["home"]
            first = store.get("home")
            assert first.kind == "joint_pose" and first.version == 1
            assert first.provenance is not None and first.provenance.author
            # the same name again: a confirmation with the current version, its author, time
            await pilot.press("a", "ctrl+s")
            await until(pilot, lambda: isinstance(app.screen, SaveCaptureDialog))
            await pilot.press(*"home", "enter")
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog),
                        what="the overwrite confirmation")
            text = " ".join(str(w.render()) for w in app.screen.query("Label"))
            assert "version 1" in text and first.written_by in text
            assert first.written_at[:10] in text
            assert store.get("home").version == 1          # nothing written yet
            await pilot.press("y")
            await settle(pilot)
            assert store.get("home").version == 2
            assert [h.version for h in store.history("home")] == [1]
            # a third time, declined: unchanged
            await pilot.press("a", "ctrl+s")
            await until(pilot, lambda: isinstance(app.screen, SaveCaptureDialog))
            await pilot.press(*"home", "enter")
            await until(pilot, lambda: isinstance(app.screen, ConfirmDialog))
            await pilot.press("n")
            await settle(pilot)
            assert store.get("home").version == 2

    run(go())


def test_wrist_keys_drive_the_cell_and_are_logged(tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            await pilot.press("1")
            await until(pilot, lambda: app.snapshot.gravity_compensation,
                        what="gravity compensation")
            await until(pilot, lambda: app.snapshot.leds["switch1"], what="LED 1")
            air = app.snapshot.air
            await pilot.press("b")
            await until(pilot, lambda: app.snapshot.air != air, what="air toggled")
            await pilot.press("1")
            await until(pilot, lambda: not app.snapshot.gravity_compensation)
            await settle(pilot)
            log = app.screen.query_one("#presses", JournalLog).lines_written
            assert any("switch 1" in line and "keyboard" in line and "tester" in line
                       for line in log)
            # and persisted with source and user (batched, once a second)
            await until(pilot, lambda: len(wrist.read_presses(app.ctx.store)) == 3,
                        what="the press journal")
            journal = wrist.read_presses(app.ctx.store)
            assert [r["input"] for r in journal] == ["switch1", "button_b", "switch1"]
            assert {r["source"] for r in journal} == {"keyboard"}
            assert {r["user"] for r in journal} == {"tester"}

    run(go())


def test_real_wrist_inputs_do_the_same(tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            cell = app.cell
            app.driver.submit(lambda c: c.wrist.press("switch1", True, source="wrist"))
            await until(pilot, lambda: app.snapshot.gravity_compensation)
            app.driver.submit(lambda c: c.wrist.press("button_a", True, source="wrist"))
            await until(pilot, lambda: app.screen.query_one(CaptureBuffer).row_count == 1)
            cap = app.screen.query_one(CaptureBuffer).selected()
            assert cap is not None and cap.source == "wrist"
            assert cell is app.cell

    run(go())


def test_guiding_needs_gravity_compensation_and_recording_makes_an_aldmp(
        tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            q0 = app.snapshot.q.copy()
            await pilot.press("right")
            await pilot.pause(0.3)
            assert np.allclose(app.snapshot.q, q0)          # refused: not in gravity comp
            await pilot.press("1")
            await until(pilot, lambda: app.snapshot.gravity_compensation)
            await pilot.press("r")
            await pilot.pause(0.1)
            for key in ["right"] * 6 + ["full_stop"] + ["right"] * 4:
                await pilot.press(key)
                await pilot.pause(0.06)
            await pilot.pause(0.4)
            await pilot.press("r")
            await until(pilot, lambda: app.screen.query_one(CaptureBuffer).row_count == 1,
                        what="the recording")
            cap = app.screen.query_one(CaptureBuffer).selected()
            assert cap is not None and cap.type == "recording"
            assert cap.y is not None and np.ptp(cap.y[:, 0]) > 0.05
            await pilot.press("ctrl+s")
            await until(pilot, lambda: isinstance(app.screen, SaveCaptureDialog))
            await pilot.press(*"reach", "enter")
            await settle(pilot)
            skill = app.ctx.store.get("reach")
            assert skill.kind == "aldmp"
            assert app.ctx.store.demonstration("reach") is not None
            t, y = skill.to_object().rollout(0.01)
            assert np.allclose(y[-1], cap.y[-1], atol=1e-2)

    run(go())


def _messages(app: object) -> list[str]:
    return [n.message for n in app._notifications]  # type: ignore[attr-defined]


def test_a_recording_that_cannot_be_fitted_fails_before_the_overwrite_question(
        tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24), notifications=True) as pilot:
            await ready(pilot)
            store = app.ctx.store
            store.put(Skill("reach", "joint_pose", {"q": [0.0] * 7}))   # the name exists
            await pilot.press("r")                         # record without guiding the arm
            await pilot.pause(1.0)
            await pilot.press("r")
            await until(pilot, lambda: app.screen.query_one(CaptureBuffer).row_count == 1,
                        what="the recording")
            await pilot.press("ctrl+s")
            await until(pilot, lambda: isinstance(app.screen, SaveCaptureDialog))
            await pilot.press(*"reach", "enter")           # default kind: aldmp
            await until(pilot, lambda: any("not saved" in m for m in _messages(app)),
                        what="the refusal")
            await settle(pilot)
            assert not isinstance(app.screen, ConfirmDialog)   # never asked to overwrite
            refusal = next(m for m in _messages(app) if "not saved" in m)
            assert "does not move" in refusal and "guide the arm" in refusal
            # a family from the only recording: the kind does not suit the buffer
            await pilot.press("ctrl+s")
            await until(pilot, lambda: isinstance(app.screen, SaveCaptureDialog))
            app.screen.query_one("#kind", Select).value = "family"
            await pilot.press(*"reach", "enter")
            await until(pilot, lambda: any("at least 2 recordings" in m
                                           for m in _messages(app)), what="the refusal")
            await settle(pilot)
            assert not isinstance(app.screen, ConfirmDialog)
            assert store.get("reach").version == 1 and store.get("reach").kind == "joint_pose"

    run(go())


def test_cartesian_guiding_and_calibration_needs_a_latched_component(tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    async def go() -> None:
        async with app.run_test(size=(80, 24), notifications=True) as pilot:
            await ready(pilot)
            await pilot.press("1")
            await until(pilot, lambda: app.snapshot.gravity_compensation)
            x0 = app.snapshot.tool_pose.copy()
            await pilot.press("g", "plus", "right")        # Cartesian, x, 10 mm
            bar = app.screen.query_one("GuideBar")
            assert bar.mode == "cartesian" and bar.unit() == "m"
            await until(pilot, lambda: app.snapshot.tool_pose[0] > x0[0] + 0.005,
                        what="the flange to move along x")
            assert np.allclose(app.snapshot.tool_pose[1:3], x0[1:3], atol=1e-3)
            await pilot.press("c")                         # nothing latched: refused
            await pilot.pause(0.1)
            assert any("latch onto the component first" in n.message
                       for n in app._notifications)

    run(go())


def test_calibrate_a_latched_component_stores_its_frame(tmp_path: Path) -> None:
    app = fake_app(tmp_path)

    def move_to_gripper(cell: Cell) -> None:          # the operator guides onto the coupling
        goal = next(c for c in cell.components() if c.name == "gripper").coupling
        cur = cell.arm.state().tool_pose
        t = np.linspace(0.0, 0.5, 26)
        s = t / t[-1]
        poses = np.array([np.r_[cur[:3] + si * (goal[:3] - cur[:3]), cur[3:]] for si in s])
        cell.arm.follow_cartesian_trajectory(t, poses)

    async def go() -> None:
        async with app.run_test(size=(80, 24)) as pilot:
            await ready(pilot)
            app.driver.submit(move_to_gripper)
            await until(pilot, lambda: not app.snapshot.moving and
                        abs(app.snapshot.tool_pose[1] - 0.45) < 1e-3, what="at the coupling")
            await pilot.press("2")                         # switch 2: lock onto it
            await until(pilot, lambda: app.snapshot.attached == "gripper", what="latched")
            await pilot.press("c")
            await until(pilot, lambda: isinstance(app.screen, PromptDialog))
            await pilot.press("enter")                     # default name: the attached part
            await settle(pilot)
            pose = CalibratedFrames(app.ctx.store).get("gripper").pose
            assert np.allclose(pose, app.snapshot.tool_pose, atol=1e-6)
            assert np.allclose(app.cell.frames.get("gripper"), pose)

    run(go())
