"""The Teach screen: robot state, the wrist panel, keyboard guiding, recording, the capture
buffer and saving captures as named skills (thesis 2.3.1-2.3.2).

Keys mirror the wrist one to one: ``1`` switch 1 (gravity compensation), ``2`` switch 2 (tool
changer lock), ``a`` button A (mark), ``b`` button B (air). The real inputs (``cell.wrist``)
do the same. Every press is logged with its source and user, here and in the store
(``console/presses-YYYYMMDD``).
"""

from __future__ import annotations

import contextlib
import datetime as dt
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Header

from engine.errors import Conflict, EngineError, NotFound
from engine.events import DeviceEvent, WristEvent, WristInput
from engine.ports import Cell
from engine.provenance import write_stamp
from engine.store import Skill, VersionedTable
from skills.errors import SkillsError

from ..cell_driver import CellSnapshot, Recording
from ..teaching import (
    Capture,
    WristOutcome,
    apply_wrist,
    capture_from_recording,
    capture_from_snapshot,
    demonstration_of,
    kinds_for,
    skill_from_capture,
    wrist_value,
)
from ..widgets.capture_buffer import CaptureBuffer
from ..widgets.guide_bar import GuideBar
from ..widgets.journal_log import JournalLog
from ..widgets.robot_state import RobotState
from ..widgets.wrist_panel import WristPanel
from .dialogs import ConfirmDialog, OverwriteFrameDialog, PromptDialog, SaveCaptureDialog

if TYPE_CHECKING:
    from ..app import CellConsole

_NAMES = {"switch1": "switch 1", "switch2": "switch 2", "button_a": "button A",
          "button_b": "button B"}


class TeachScreen(Screen[None]):
    """Kinesthetic teaching from the keyboard or the wrist."""

    BINDINGS = [
        Binding("1", "wrist('switch1')", "Sw1 grav"),
        Binding("2", "wrist('switch2')", "Sw2 lock"),
        Binding("a", "wrist('button_a')", "A mark"),
        Binding("b", "wrist('button_b')", "B air"),
        Binding("r", "record", "Rec"),
        Binding("ctrl+s", "save", "Save", priority=True),
        Binding("x", "discard", "Discard", show=False),
        Binding("c", "calibrate", "Calibrate", show=False),
        Binding("g", "guide_mode", "Guide mode", show=False),
        Binding("comma", "axis(-1)", "Previous axis", show=False),
        Binding("full_stop", "axis(1)", "Next axis", show=False),
        Binding("left", "jog(-1)", "Guide -", show=False, priority=True),
        Binding("right", "jog(1)", "Guide +", show=False, priority=True),
        Binding("minus", "step(-1)", "Smaller step", show=False),
        Binding("plus,equals_sign", "step(1)", "Larger step", show=False),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.recording = False
        self.last_saved: Skill | None = None
        self._pending_presses: list[WristOutcome] = []

    @property
    def console(self) -> CellConsole:
        return cast("CellConsole", self.app)

    def compose(self) -> ComposeResult:
        yield Header()
        with Horizontal():
            with Vertical(id="teach-left"):
                yield RobotState()
                yield WristPanel()
            with Vertical(id="teach-right"):
                yield CaptureBuffer()
                yield JournalLog("Presses", id="presses")
        yield GuideBar()
        yield Footer()

    def on_mount(self) -> None:
        self.watch(self.app, "snapshot", self._show_snapshot)
        self.query_one(CaptureBuffer).focus()
        self.set_interval(1.0, self._flush_presses)

    def on_unmount(self) -> None:
        if self._pending_presses:          # at exit: write what is left, here and now
            batch, self._pending_presses = self._pending_presses, []
            with contextlib.suppress(EngineError, OSError):
                self._write_presses(batch)

    def _show_snapshot(self, snap: CellSnapshot | None) -> None:
        self.query_one(RobotState).snapshot = snap
        if snap is not None:
            self.query_one(WristPanel).leds = snap.leds
            self.query_one(GuideBar).enabled = snap.gravity_compensation

    # -- the wrist --------------------------------------------------------------------------
    def on_cell_events(self, wrist: list[WristEvent], events: list[DeviceEvent]) -> None:
        """Real wrist inputs (from the driver) and device events."""
        log = self.query_one("#presses", JournalLog)
        for ev in events:
            colour = {"error": "red", "warning": "yellow"}.get(ev.level, "grey62")
            log.add(f"[{colour}]{ev.device}: {ev.message}[/]")
        for w in wrist:
            if not self.console.in_control:
                log.add(f"[grey62]{_NAMES[w.input]} on the wrist (watching: not applied)[/]")
                continue
            self._apply(w)

    def action_wrist(self, which: str) -> None:
        """A console key standing for a wrist input (``source="keyboard"``)."""
        if not self.console.require_control():
            return
        user = self.console.ctx.user
        name = cast(WristInput, which)
        snap = self.console.snapshot
        if name == "button_a" and snap is not None:
            # marking needs no device action: answer at once from the latest snapshot
            event = WristEvent(time=snap.time, input=name, value=True, source="keyboard",
                               user=user)
            self._applied(WristOutcome(event, True, "configuration marked", mark=True), None)
            return

        def press(cell: Cell) -> WristOutcome:
            ev = WristEvent(time=cell.clock.now(), input=name, value=wrist_value(cell, name),
                            source="keyboard", user=user)
            return apply_wrist(cell, ev)

        self.console.cell_call(press, self._applied)

    def _apply(self, event: WristEvent) -> None:
        self.console.cell_call(lambda cell: apply_wrist(cell, event), self._applied)

    def _applied(self, outcome: WristOutcome | None, error: BaseException | None) -> None:
        log = self.query_one("#presses", JournalLog)
        if outcome is None:
            log.add(f"[red]wrist input failed: {error}[/]")
            return
        ev = outcome.event
        stamp = dt.datetime.now().strftime("%H:%M:%S")
        colour = "green" if outcome.ok else "red"
        log.add(f"{stamp} [bold]{_NAMES[ev.input]}[/] ({ev.source}, {ev.user or '-'}) "
                f"[{colour}]{outcome.message}[/]")
        self._pending_presses.append(outcome)
        if not outcome.ok:
            self.notify(outcome.message, severity="warning")
        if outcome.mark:
            self._mark(ev.source, ev.user)

    def _flush_presses(self) -> None:
        if self._pending_presses:
            batch, self._pending_presses = self._pending_presses, []
            self._journal_presses(batch)

    @work(thread=True, group="press-journal", exit_on_error=False)
    def _journal_presses(self, batch: list[WristOutcome]) -> None:
        """Append presses to the store's press journal (batched: one write per second)."""
        self._write_presses(batch)

    def _write_presses(self, batch: list[WristOutcome]) -> None:
        day = dt.datetime.now(dt.UTC).strftime("%Y%m%d")
        console_id, at = write_stamp()
        rows = [{**o.event.to_dict(), "ok": o.ok, "message": o.message, "at": at,
                 "console": console_id} for o in batch]
        with self.console.ctx.store.db.transaction() as tx:
            tx.table(f"console/presses-{day}", "presses", keyed=False).insert_multiple(rows)

    def _mark(self, source: str, user: str) -> None:
        snap = self.console.snapshot
        if snap is None:
            self.notify("no cell state to mark", severity="warning")
            return
        self.query_one(CaptureBuffer).add_capture(
            capture_from_snapshot(snap, source=source, user=user))

    # -- guiding ----------------------------------------------------------------------------
    def action_guide_mode(self) -> None:
        bar = self.query_one(GuideBar)
        bar.mode = "cartesian" if bar.mode == "joint" else "joint"
        bar.axis = 0

    def action_axis(self, delta: int) -> None:
        bar = self.query_one(GuideBar)
        bar.axis = (bar.axis + delta) % len(bar.axes)

    def action_step(self, delta: int) -> None:
        bar = self.query_one(GuideBar)
        bar.step_index = int(np.clip(bar.step_index + delta, 0, 5))

    def action_jog(self, sign: int) -> None:
        """Nudge the selected axis by one step (only in gravity compensation)."""
        if not self.console.require_control() or self.console.driver is None:
            return
        bar = self.query_one(GuideBar)
        n = 7 if bar.mode == "joint" else 6
        delta = np.zeros(n)
        delta[bar.axis % n] = sign * bar.step
        fut = self.console.driver.jog(bar.mode, delta)
        self.console.deliver(fut, self._jogged)

    def _jogged(self, result: Any, error: BaseException | None) -> None:
        if error is not None:
            self.notify(f"guiding refused: {error}", severity="warning")

    # -- recording --------------------------------------------------------------------------
    def action_record(self) -> None:
        """Start or stop recording a trajectory."""
        driver = self.console.driver
        if not self.console.require_control() or driver is None:
            return
        if not self.recording:
            self.recording = True
            self.console.deliver(driver.start_recording(), None)
            self.query_one("#presses", JournalLog).add("[red]● recording[/]")
            return
        self.recording = False
        self.console.deliver(driver.stop_recording(), self._recorded)

    def _recorded(self, rec: Recording | None, error: BaseException | None) -> None:
        snap = self.console.snapshot
        if rec is None or snap is None:
            self.notify(f"recording failed: {error}", severity="error")
            return
        try:
            cap = capture_from_recording(rec, snap, source="keyboard", user=self.console.ctx.user)
        except EngineError as exc:
            self.notify(str(exc), severity="warning")
            return
        self.query_one(CaptureBuffer).add_capture(cap)
        self.query_one("#presses", JournalLog).add(f"■ recorded {cap.summary()}")

    def action_discard(self) -> None:
        cap = self.query_one(CaptureBuffer).discard_selected()
        if cap is not None:
            self.notify(f"discarded capture {cap.id}")

    # -- saving -----------------------------------------------------------------------------
    def action_save(self) -> None:
        """Save the selected capture as a named skill (name and kind asked in a dialog)."""
        if not self.console.require_control():
            return
        cap = self.query_one(CaptureBuffer).selected()
        if cap is None:
            self.notify("nothing to save: mark (a) or record (r) first", severity="warning")
            return

        def chosen(answer: tuple[str, str] | None) -> None:
            if answer is not None:
                self._check_and_save(cap, *answer)

        self.app.push_screen(SaveCaptureDialog(f"Save capture {cap.id}: {cap.summary()}",
                                               kinds_for(cap)), chosen)

    def _check_and_save(self, cap: Capture, name: str, kind: str) -> None:
        store = self.console.ctx.store
        members = self.query_one(CaptureBuffer).recordings()
        try:
            info = store.info(name)
        except NotFound:
            self._save(cap, name, kind, None, members)
            return
        except EngineError as exc:
            self.notify(str(exc), severity="error")
            return

        def answered(yes: bool | None) -> None:
            if yes:
                self._save(cap, name, kind, info.version, members)
            else:
                self.notify(f"not saved; {name!r} is unchanged")

        body = (f"'{name}' exists: version {info.version} ({info.kind}) by {info.written_by} "
                f"at {info.written_at[:19].replace('T', ' ')} UTC.\nOverwrite it with this "
                f"{kind}? Version {info.version} stays in the history.")
        self.app.push_screen(ConfirmDialog("Overwrite skill?", body), answered)

    @work(thread=True, group="save", exit_on_error=False)
    def _save(self, cap: Capture, name: str, kind: str, expected: int | None,
              members: list[Capture]) -> None:
        """Fit and store (off the UI thread); a lost race asks again."""
        try:
            skill = skill_from_capture(cap, name, kind, robot=self.console.ctx.robot,
                                       family_members=members)
            stored = self.console.ctx.store.put(skill, expected, demonstration=None
                                                if kind == "family" else
                                                demonstration_of(cap, kind))
        except Conflict:
            self.app.call_from_thread(self._check_and_save, cap, name, kind)
            return
        except (EngineError, SkillsError) as exc:
            self.app.call_from_thread(self.notify, f"not saved: {exc}", severity="error")
            return
        self.last_saved = stored
        self.app.call_from_thread(self._saved, stored)

    def _saved(self, skill: Skill) -> None:
        self.notify(f"saved {skill.name!r} version {skill.version} ({skill.kind})")
        self.query_one("#presses", JournalLog).add(
            f"[green]saved {skill.name} v{skill.version} ({skill.kind})[/]")

    # -- calibration ------------------------------------------------------------------------
    def action_calibrate(self) -> None:
        """Store the frame of the component the tool changer is latched onto (thesis 3.2);
        a component that already has a calibrated frame asks first (never overwrites silently).
        """
        if not self.console.require_control():
            return
        snap = self.console.snapshot
        if snap is None or not snap.locked or not snap.attached:
            self.notify("calibrate: latch onto the component first (guide the flange onto its "
                        "coupling, switch 2 to lock)", severity="warning")
            return
        pose = snap.tool_pose.copy()

        def named(name: str | None) -> None:
            if name:
                self._check_and_calibrate(name, pose)

        self.app.push_screen(PromptDialog("Calibrate component: store the flange pose as its "
                                          "frame", value=snap.attached), named)

    def _frames(self) -> VersionedTable:
        """Calibrated frames in the store (versioned: an overwritten frame stays in history)."""
        return VersionedTable(self.console.ctx.store.db, "frames", write_stamp, noun="frame")

    def _check_and_calibrate(self, name: str, pose: np.ndarray) -> None:
        """Store ``pose`` (7,) as ``name``'s frame; an existing frame opens a confirmation."""
        try:
            stored = self._frames().get(name)
        except NotFound:
            self._calibrate(name, pose, None)
            return
        except EngineError as exc:
            self.notify(f"calibration not stored: {exc}", severity="error")
            return

        def answered(overwrite: bool | None) -> None:
            if overwrite:
                self._calibrate(name, pose, stored.version)
            else:
                self.notify(f"calibration not stored; the frame of {name} is unchanged "
                            f"(version {stored.version})")

        self.app.push_screen(OverwriteFrameDialog(
            name, stored.body["pose"], pose, stored.version, stored.written_by,
            stored.written_at), answered)

    @work(thread=True, group="calibrate", exit_on_error=False)
    def _calibrate(self, name: str, pose: np.ndarray, expected: int | None) -> None:
        """Write the frame (off the UI thread), then set it on the cell; a lost race asks
        again."""
        try:
            rec = self._frames().put(name, {"pose": pose.tolist()}, expected_version=expected)
        except Conflict:
            self.app.call_from_thread(self._check_and_calibrate, name, pose)
            return
        except EngineError as exc:
            self.app.call_from_thread(self.notify, f"calibration not stored: {exc}",
                                      severity="error")
            return

        def apply(cell: Cell) -> None:
            cell.frames.set(name, pose)

        self.app.call_from_thread(self.console.cell_call, apply, None)
        self.app.call_from_thread(self.notify, f"frame of {name} stored (version {rec.version})")
