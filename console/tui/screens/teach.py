"""The Teach screen: robot state, the wrist panel, keyboard guiding, recording, the capture
buffer and saving captures as named skills (thesis 2.3.1-2.3.2).

Keys mirror the wrist one to one: ``1`` switch 1 (gravity compensation), ``2`` switch 2 (tool
changer lock), ``a`` button A (mark), ``b`` button B (air). The real inputs (``cell.wrist``)
do the same (:mod:`engine.operations.wrist`, which also journals every press in the store).
Every capture is kept in the workspace until it is saved or discarded
(:mod:`engine.operations.captures`, written on a thread of its own in the order taken), so a
dropped SSH session or a restarted console loses none: the screen offers the kept ones back
when it opens. Saving (:mod:`engine.operations.teach`) fits and checks the capture first and
asks before overwriting only when all of that passed; calibrating
(:mod:`engine.operations.frames`) asks before replacing a calibrated frame. The screen
collects keys and shows outcomes.

Teach mode (``p``, :mod:`.teach_program`) teaches a reconfiguration program by guidance for
one passive part (thesis 3.2): the panel shows the six steps of the teaching with the current
one highlighted, what to do and what was recorded; ``a`` (button A) records the program's
initial and final pose instead of a mark, ``b`` releases and engages the part's brakes, ``B``
is button B (air), ``s`` saves the program, ``e`` runs a saved one, ``p`` leaves. The keys of
the other mode are hidden (``check_action``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer

from engine.demonstration import Capture
from engine.errors import Conflict, EngineError, excerpt
from engine.events import DeviceEvent, WristEvent, WristInput
from engine.operations import teach, wrist
from engine.operations.captures import KeptCaptures
from engine.operations.frames import CalibratedFrame, CalibratedFrames, apply_frame
from engine.operations.teach_program import KeptTeaching, ProgramTeaching
from engine.operations.wrist import WRIST_NAMES, WristOutcome
from engine.store import Skill
from skills.errors import SkillsError

from ..cell_driver import CellSnapshot, Recording
from ..teaching import capture_from_recording, capture_from_snapshot, renumbered
from ..widgets.capture_buffer import CaptureBuffer
from ..widgets.guide_bar import GuideBar
from ..widgets.journal_log import JournalLog, device_text
from ..widgets.program_teach import ProgramPanel
from ..widgets.robot_state import RobotState
from ..widgets.screen_tabs import ScreenTabs
from ..widgets.wrist_panel import WristPanel
from .dialogs import ConfirmDialog, OverwriteFrameDialog, PromptDialog, SaveCaptureDialog
from .teach_program import ProgramTeachMode, choose_part, offer_kept_teaching

if TYPE_CHECKING:
    from ..app import CellConsole


#: Actions of teach mode only, and of capturing only (:meth:`TeachScreen.check_action`).
TEACH_MODE_ACTIONS = frozenset({"record_pose", "brakes", "air", "save_program", "run_program",
                                "leave_program", "approach"})
CAPTURE_ACTIONS = frozenset({"record", "save", "calibrate", "program"})


class TeachScreen(Screen[None]):
    """Kinesthetic teaching from the keyboard or the wrist."""

    BINDINGS = [
        Binding("1", "wrist('switch1')", "Grav", tooltip="Wrist switch 1: gravity compensation "
                "on or off (hand guiding)"),
        Binding("2", "wrist('switch2')", "Lock", tooltip="Wrist switch 2: tool changer lock"),
        Binding("a", "wrist('button_a')", "Mark", tooltip="Wrist button A: mark a pose"),
        Binding("a", "record_pose", "Record", tooltip="Wrist button A in teach mode: record "
                "the program's initial or final pose"),
        Binding("b", "wrist('button_b')", "Air", tooltip="Wrist button B: air on or off"),
        Binding("b", "brakes", "Brakes", tooltip="Teach mode: release or engage the part's "
                "brakes (the table's plungers)"),
        Binding("B", "air", "Air", show=False,
                tooltip="Wrist button B in teach mode: air on or off"),
        Binding("r", "record", "Rec", tooltip="Start or stop recording a motion"),
        Binding("ctrl+s", "save", "Save", priority=True,
                tooltip="Save the selected capture as a named skill"),
        Binding("s", "save_program", "Save", tooltip="Teach mode: save the taught program as "
                "a named entry (asks before overwriting)"),
        Binding("n", "approach", "Approach", show=False,
                tooltip="Teach mode: the arm moves onto the part's coupling by itself"),
        Binding("e", "run_program", "Run", show=False,
                tooltip="Teach mode: run a saved reconfiguration program"),
        Binding("x", "discard", "Discard", tooltip="Discard the selected capture (in teach "
                "mode: the recorded poses)"),
        Binding("p", "program", "Program", tooltip="Teach mode: teach a reconfiguration "
                "program for the rail, the table or a hexapod by guidance"),
        Binding("p", "leave_program", "Leave", tooltip="Leave teach mode"),
        Binding("c", "calibrate", "Calibrate", show=False,
                tooltip="Store the selected mark as a component's calibrated frame"),
        Binding("g", "guide_mode", "Guide mode", show=False,
                tooltip="Keyboard guiding in joints or Cartesian axes"),
        Binding("comma", "axis(-1)", "Previous axis", show=False, key_display=","),
        Binding("full_stop", "axis(1)", "Next axis", show=False, key_display="."),
        Binding("left", "jog(-1)", "Guide -", show=False, priority=True, key_display="←"),
        Binding("right", "jog(1)", "Guide +", show=False, priority=True, key_display="→"),
        Binding("minus", "step(-1)", "Smaller step", show=False, key_display="-"),
        Binding("plus,equals_sign", "step(1)", "Larger step", show=False, key_display="+"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.recording = False
        self.last_saved: Skill | None = None
        self._pending_presses: list[WristOutcome] = []
        #: Key of each capture of the buffer kept in the workspace, by capture id.
        self._kept: dict[int, str] = {}
        self._keeper = ThreadPoolExecutor(max_workers=1, thread_name_prefix="captures")
        #: The capture being saved, by skill name (no longer kept once saved).
        self._saving: dict[str, Capture] = {}
        #: Teach mode (None: capturing).
        self.program: ProgramTeachMode | None = None
        self._kept_teaching_asked = False

    @property
    def console(self) -> CellConsole:
        return cast("CellConsole", self.app)

    def compose(self) -> ComposeResult:
        yield ScreenTabs()
        with Horizontal():
            with Vertical(id="teach-left"):
                yield RobotState()
                yield WristPanel()
            with Vertical(id="teach-right"):
                yield CaptureBuffer()
                yield ProgramPanel()
                yield JournalLog("Presses", id="presses")
        yield GuideBar()
        yield Footer(compact=True)

    @property
    def frames(self) -> CalibratedFrames:
        """The workspace's calibrated component frames."""
        return CalibratedFrames(self.console.ctx.store)

    @property
    def kept(self) -> KeptCaptures:
        """The captures kept in the workspace."""
        return KeptCaptures(self.console.ctx.workspace)

    def on_mount(self) -> None:
        self.watch(self.app, "snapshot", self._show_snapshot)
        self.query_one(CaptureBuffer).focus()
        self.set_interval(1.0, self._flush_presses)
        self.console.deliver(self._keeper.submit(self.kept.load), self._offer_kept)

    def on_unmount(self) -> None:
        self._keeper.shutdown(wait=True)       # the captures taken last are written
        if self._pending_presses:          # at exit: write what is left, here and now
            batch, self._pending_presses = self._pending_presses, []
            with contextlib.suppress(EngineError, OSError):
                wrist.journal_presses(self.console.ctx.store, batch)

    def _show_snapshot(self, snap: CellSnapshot | None) -> None:
        self.query_one(RobotState).snapshot = snap
        if snap is not None:
            self.query_one(WristPanel).leds = snap.leds
            self.query_one(GuideBar).enabled = snap.gravity_compensation
            if not self._kept_teaching_asked and self.console.driver is not None:
                self._kept_teaching_asked = True
                offer_kept_teaching(self)
            if self.program is not None:
                self.program.refresh()

    # -- teach mode (teach_program) ---------------------------------------------------------
    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        """Show and accept the keys of the mode the screen is in (capturing or teach mode)."""
        teaching = self.program is not None
        if action in TEACH_MODE_ACTIONS:
            return teaching
        if action in CAPTURE_ACTIONS or (action == "wrist"
                                         and parameters in (("button_a",), ("button_b",))):
            return not teaching
        return True

    def action_program(self) -> None:
        """Enter teach mode: choose the part, then teach it."""
        if self.console.require_control():
            choose_part(self)

    def enter_program(self, teaching: ProgramTeaching) -> None:
        """Show teach mode for ``teaching``."""
        self.program = ProgramTeachMode(self, teaching)
        self.add_class("-program")
        self.query_one(WristPanel).teach_mode = True
        bar = self.query_one(GuideBar)
        bar.mode, bar.axis = "cartesian", 0       # a released part is guided in Cartesian axes
        self.query_one(ProgramPanel).view = None
        self.query_one("#presses", JournalLog).add(
            f"[b]teach mode: {teaching.part}[/b] (a record, b brakes, s save, p leave)")
        self.refresh_bindings()
        self.program.refresh()

    def action_leave_program(self) -> None:
        """Leave teach mode (asks first when recorded poses are not saved)."""
        if self.program is not None:
            self.program.leave()

    def leave_program(self) -> None:
        """Back to capturing (what was recorded is forgotten)."""
        self.program = None
        self.forget_teaching()
        self.remove_class("-program")
        self.query_one(WristPanel).teach_mode = False
        self.query_one("#presses", JournalLog).add("[b]teach mode left[/b]")
        self.refresh_bindings()

    def forget_teaching(self) -> None:
        """The teaching was saved, discarded or left: it is no longer kept."""
        kept = KeptTeaching(self.console.ctx.workspace)
        self.console.deliver(self._keeper.submit(kept.drop), self._keep_failed)

    def action_record_pose(self) -> None:
        """Button A in teach mode (the press is journalled like every wrist input)."""
        self.action_wrist("button_a")

    def action_air(self) -> None:
        self.action_wrist("button_b")

    def action_brakes(self) -> None:
        if self.program is not None and self.console.require_control():
            self.program.toggle_brakes()

    def action_save_program(self) -> None:
        if self.program is not None and self.console.require_control():
            self.program.save()

    def action_run_program(self) -> None:
        if self.program is not None and self.console.require_control():
            self.program.run()

    def action_approach(self) -> None:
        if self.program is not None and self.console.require_control():
            self.program.approach()

    # -- the wrist --------------------------------------------------------------------------
    def on_cell_events(self, inputs: list[WristEvent], events: list[DeviceEvent]) -> None:
        """Real wrist inputs (from the driver) and device events."""
        log = self.query_one("#presses", JournalLog)
        for ev in events:
            colour = {"error": "red", "warning": "yellow"}.get(ev.level, "grey62")
            log.add(f"[{colour}]{device_text(ev.device, ev.message)}[/]")
        for w in inputs:
            if not self.console.in_control:
                log.add(f"[grey62]{WRIST_NAMES[w.input]} on the wrist (watching: not applied)[/]")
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
            self._applied(wrist.marked(snap.time, source="keyboard", user=user), None)
            return
        self.console.cell_call(lambda cell: wrist.press(cell, name, source="keyboard",
                                                        user=user), self._applied)

    def _apply(self, event: WristEvent) -> None:
        self.console.cell_call(lambda cell: wrist.apply_wrist(cell, event), self._applied)

    def _applied(self, outcome: WristOutcome | None, error: BaseException | None) -> None:
        log = self.query_one("#presses", JournalLog)
        if outcome is None:
            log.add(f"[red]wrist input failed: {error}[/]")
            return
        if outcome.mark and self.program is not None:      # teach mode: A records, not marks
            outcome = dataclasses.replace(outcome, message="record the program's pose")
        ev = outcome.event
        stamp = dt.datetime.now().strftime("%H:%M:%S")
        colour = "green" if outcome.ok else "red"
        log.add(f"{stamp} [bold]{WRIST_NAMES[ev.input]}[/] ({ev.source}, {ev.user or '-'}) "
                f"[{colour}]{outcome.message}[/]")
        self._pending_presses.append(outcome)
        if not outcome.ok:
            self.notify(outcome.message, severity="warning")
        if outcome.mark and self.program is not None:
            self.program.record()
        elif outcome.mark:
            self._mark(ev.source, ev.user)

    def _flush_presses(self) -> None:
        if self._pending_presses:
            batch, self._pending_presses = self._pending_presses, []
            self._journal_presses(batch)

    @work(thread=True, group="press-journal", exit_on_error=False)
    def _journal_presses(self, batch: list[WristOutcome]) -> None:
        """Append presses to the store's press journal (batched: one write per second)."""
        wrist.journal_presses(self.console.ctx.store, batch)

    def _mark(self, source: str, user: str) -> None:
        snap = self.console.snapshot
        if snap is None:
            self.notify("no cell state to mark", severity="warning")
            return
        self._add_capture(capture_from_snapshot(snap, source=source, user=user))

    # -- keeping captures -------------------------------------------------------------------
    def _offer_kept(self, kept: list[tuple[str, Capture]] | None,
                    error: BaseException | None) -> None:
        """Put the captures kept by an earlier console back into the buffer."""
        if error is not None:
            self.notify(f"could not read the kept captures: {error}", severity="warning")
            return
        if not kept:
            return
        buffer = self.query_one(CaptureBuffer)
        for key, capture in kept:
            capture = renumbered(capture)
            self._kept[capture.id] = key
            buffer.add_capture(capture)
        what = f"{len(kept)} kept capture{'s are' if len(kept) > 1 else ' is'} back"
        self.query_one("#presses", JournalLog).add(f"[b]{what}[/b] (ctrl+s save, x discard)")
        self.notify(f"{what}: taken in an earlier session, kept until saved or discarded")

    def _add_capture(self, capture: Capture) -> None:
        """Show ``capture`` in the buffer and keep it in the workspace."""
        self.query_one(CaptureBuffer).add_capture(capture)
        key = KeptCaptures.new_key(capture)
        self._kept[capture.id] = key
        self.console.deliver(self._keeper.submit(self.kept.keep, capture, key),
                             self._keep_failed)

    def _forget_capture(self, capture: Capture) -> None:
        """The capture was saved or discarded: it is no longer kept."""
        key = self._kept.pop(capture.id, None)
        if key is not None:
            self.console.deliver(self._keeper.submit(self.kept.drop, key), self._keep_failed)

    def _keep_failed(self, result: Any, error: BaseException | None) -> None:
        if error is not None:
            self.notify(f"the capture is not kept in the workspace ({error}); save it before "
                        "closing the console", severity="warning")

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
        self._add_capture(cap)
        self.query_one("#presses", JournalLog).add(f"■ recorded {cap.summary()}")

    def action_discard(self) -> None:
        if self.program is not None:
            self.program.discard()
            return
        cap = self.query_one(CaptureBuffer).discard_selected()
        if cap is not None:
            self._forget_capture(cap)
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

        members = self.query_one(CaptureBuffer).recordings()

        def chosen(answer: tuple[str, str] | None) -> None:
            if answer is not None:
                self._saving[answer[0]] = cap
                self._prepare(cap, *answer, members)

        self.app.push_screen(SaveCaptureDialog(f"Save capture {cap.id}: {cap.summary()}",
                                               teach.kinds_for(cap)), chosen)

    @work(thread=True, group="save", exit_on_error=False)
    def _prepare(self, cap: Capture, name: str, kind: str, members: list[Capture]) -> None:
        """Fit and check everything off the UI thread; the overwrite question comes after."""
        try:
            prepared = teach.prepare_capture(self.console.ctx.store, name, kind, cap,
                                             members=members, robot=self.console.ctx.robot)
        except (EngineError, SkillsError) as exc:
            self.app.call_from_thread(self.notify, f"not saved: {exc}", severity="error")
            return
        self.app.call_from_thread(self.confirm_save, prepared)

    def confirm_save(self, prepared: teach.Prepared) -> None:
        """Store at once when the name is free; otherwise ask first (never silently)."""
        info = prepared.existing
        if info is None:
            self._commit(prepared, None)
            return
        name, kind = prepared.skill.name, prepared.skill.kind

        def answered(yes: bool | None) -> None:
            if yes:
                self._commit(prepared, info.version)
            else:
                self.notify(f"not saved; {excerpt(name)} is unchanged")

        body = (f"'{name}' exists: version {info.version} ({info.kind}) by {info.written_by} "
                f"at {info.written_at[:19].replace('T', ' ')} UTC.\nOverwrite it with this "
                f"{kind}? Version {info.version} stays in the history.")
        self.app.push_screen(ConfirmDialog("Overwrite skill?", body, markup=False), answered)

    @work(thread=True, group="save", exit_on_error=False)
    def _commit(self, prepared: teach.Prepared, expected: int | None) -> None:
        """Store (off the UI thread); a lost race asks again with the new current version."""
        store = self.console.ctx.store
        try:
            stored = teach.commit(store, prepared, expected)
        except Conflict:
            try:
                again = teach.refresh(store, prepared)
            except EngineError as exc:
                self.app.call_from_thread(self.notify, f"not saved: {exc}", severity="error")
                return
            self.app.call_from_thread(self.confirm_save, again)
            return
        except EngineError as exc:
            self.app.call_from_thread(self.notify, f"not saved: {exc}", severity="error")
            return
        self.last_saved = stored
        self.app.call_from_thread(self._saved, stored, prepared.standstill_seconds)

    def _saved(self, skill: Skill, standstill_seconds: float) -> None:
        saved = self._saving.pop(skill.name, None)
        if saved is not None:
            self._forget_capture(saved)
        if skill.kind == "reconfiguration" and self.program is not None:
            self.program.saved(skill)
        cut = f", {standstill_seconds:.1f} s of standstill cut out" if standstill_seconds else ""
        self.notify(f"saved {excerpt(skill.name)} version {skill.version} ({skill.kind}){cut}")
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

    @work(thread=True, group="calibrate", exit_on_error=False)
    def _check_and_calibrate(self, name: str, pose: np.ndarray) -> None:
        """Look up ``name``'s calibration (off the UI thread): none stores ``pose`` (7,) at
        once, an existing one opens the overwrite confirmation."""
        try:
            current = self.frames.find(name)
        except EngineError as exc:
            self.app.call_from_thread(self.notify, f"calibration not stored: {exc}",
                                      severity="error")
            return
        if current is None:
            self._store_frame(name, pose, None)
        else:
            self.app.call_from_thread(self._ask_overwrite_frame, current, pose)

    def _ask_overwrite_frame(self, current: CalibratedFrame, pose: np.ndarray) -> None:
        def answered(overwrite: bool | None) -> None:
            if overwrite:
                self._calibrate(current.name, pose, current.version)
            else:
                self.notify(f"calibration not stored; the frame of {current.name} is unchanged "
                            f"(version {current.version})")

        self.app.push_screen(OverwriteFrameDialog(current, pose), answered)

    @work(thread=True, group="calibrate", exit_on_error=False)
    def _calibrate(self, name: str, pose: np.ndarray, expected: int | None) -> None:
        """Store the calibration the operator agreed to (off the UI thread)."""
        self._store_frame(name, pose, expected)

    def _store_frame(self, name: str, pose: np.ndarray, expected: int | None) -> None:
        """Store the calibration (on a worker thread), then set it on the cell; a lost race
        asks again."""
        try:
            frame = self.frames.put(name, pose, expected_version=expected, method="teach")
        except Conflict:
            self.app.call_from_thread(self._check_and_calibrate, name, pose)
            return
        except EngineError as exc:
            self.app.call_from_thread(self.notify, f"calibration not stored: {exc}",
                                      severity="error")
            return
        self.app.call_from_thread(self.console.cell_call,
                                  lambda cell: apply_frame(cell, frame), None)
        self.app.call_from_thread(self.notify,
                                  f"frame of {name} stored (version {frame.version})")
