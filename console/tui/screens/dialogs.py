"""Modal dialogs: save a capture (name and kind), confirm (y/n), confirm overwriting a
calibrated frame, a delete or rename refused because behaviours use the skill, confirm stopping
a run (preempt or abort, saying what the stop does), ask for text."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Input, Label, Select

from engine.operations.frames import CalibratedFrame
from engine.programs.moves import pose_distance
from engine.where_used import SkillInUse

_DIALOG_CSS = """
{name} {{ align: center middle; }}
{name} > Vertical {{ width: 70; max-width: 95%; height: auto; border: thick $accent;
                     background: $surface; padding: 1 2; }}
{name} Label {{ width: 100%; }}
{name} Label.title {{ text-style: bold; margin-bottom: 1; }}
{name} Label.hint {{ color: $text-muted; margin-top: 1; }}
"""


class SaveCaptureDialog(ModalScreen[tuple[str, str] | None]):
    """Ask for the skill name (and kind); Enter saves, Escape cancels.

    Dismisses with ``(name, kind)`` or None.
    """

    DEFAULT_CSS = _DIALOG_CSS.format(name="SaveCaptureDialog")
    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, title: str, kinds: tuple[str, ...], default_name: str = "") -> None:
        super().__init__()
        self._title = title
        self._kinds = kinds
        self._default_name = default_name

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(self._title, classes="title")
            yield Input(value=self._default_name, placeholder="skill name", id="name")
            yield Select([(k, k) for k in self._kinds], value=self._kinds[0], allow_blank=False,
                         id="kind")
            yield Label("Enter save · Tab kind · Esc cancel", classes="hint")

    def on_mount(self) -> None:
        self.query_one("#name", Input).focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        name = event.value.strip()
        if not name:
            self.notify("type a name first", severity="warning")
            return
        kind = self.query_one("#kind", Select).value
        self.dismiss((name, str(kind)))

    def action_cancel(self) -> None:
        self.dismiss(None)


class ConfirmDialog(ModalScreen[bool]):
    """A yes/no question: ``y`` confirms, ``n`` or Escape declines.

    ``hint`` replaces the key line; ``markup=False`` shows the body as plain text (for bodies
    with names or numbers that must not be read as Rich markup).
    """

    DEFAULT_CSS = _DIALOG_CSS.format(name="ConfirmDialog")
    BINDINGS = [Binding("y", "answer(True)", "Yes"), Binding("n", "answer(False)", "No"),
                Binding("escape", "answer(False)", "No", show=False)]

    def __init__(self, title: str, body: str, *, hint: str = "y yes · n no",
                 markup: bool = True) -> None:
        super().__init__()
        self._title = title
        self._body = body
        self._hint = hint
        self._markup = markup

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(self._title, classes="title", markup=self._markup)
            yield Label(self._body, markup=self._markup)
            yield Label(self._hint, classes="hint")

    def action_answer(self, yes: bool) -> None:
        self.dismiss(yes)


def frame_overwrite_text(stored: CalibratedFrame, new_pose: ArrayLike) -> str:
    """Body of :class:`OverwriteFrameDialog`: who stored the frame, both positions, the change.

    Parameters
    ----------
    stored : CalibratedFrame
        The current calibration (pose in the world frame, version, who and when).
    new_pose : array_like, shape (7,)
        The new frame [x, y, z, qw, qx, qy, qz] in the world frame (m, unit quaternion).

    Returns
    -------
    str
        Plain text (no markup): positions in mm, the position change in mm and the rotation
        change in degrees (angle of the relative rotation).
    """
    old = np.asarray(stored.pose, dtype=np.float64)
    new = np.asarray(new_pose, dtype=np.float64)
    d_pos, d_rot = pose_distance(old, new)
    at = stored.written_at
    when = at[:19].replace("T", " ") + " UTC" if at else "an unknown time"
    how = {"teach": " on the Teach screen", "program": " by calibrate_component"}.get(
        stored.method, "")

    def row(label: str, pose: np.ndarray) -> str:
        x, y, z = pose[:3] * 1e3
        return f"{label:<8}{x:>11.2f}{y:>11.2f}{z:>11.2f}"

    return (f"'{stored.name}' has a calibrated frame: version {stored.version}, stored by "
            f"{stored.written_by or 'unknown'} at {when}{how}.\n"
            f"{'':<8}{'x mm':>11}{'y mm':>11}{'z mm':>11}\n"
            f"{row('stored', old)}\n{row('new', new)}\n"
            f"Change: {d_pos * 1e3:.2f} mm in position, {np.degrees(d_rot):.2f}° in rotation.\n"
            f"Overwrite it with the new pose? Version {stored.version} stays in the history.")


class OverwriteFrameDialog(ConfirmDialog):
    """Ask before replacing a component's calibrated frame: ``y`` overwrites, ``n`` or Escape
    keeps the stored one. Shows the stored and the new pose (see :func:`frame_overwrite_text`).

    Dismisses with True (overwrite) or False (keep).
    """

    BINDINGS = [Binding("y", "answer(True)", "Overwrite"), Binding("n", "answer(False)", "Keep"),
                Binding("escape", "answer(False)", "Keep", show=False)]

    def __init__(self, stored: CalibratedFrame, new_pose: ArrayLike) -> None:
        super().__init__(f"Overwrite the frame of {stored.name}?",
                         frame_overwrite_text(stored, new_pose),
                         hint="y overwrite · n keep the stored frame", markup=False)
        self.stored = stored
        self.new_pose = np.array(new_pose, dtype=np.float64)


class InUseDialog(ConfirmDialog):
    """A delete or rename refused because behaviours refer to the skill (the engine's one
    where-used rule): the refusal line, then ``y`` does it anyway, ``n`` or Escape keeps it.

    Dismisses with True (do it anyway) or False.
    """

    BINDINGS = [Binding("y", "answer(True)", "Do it anyway"), Binding("n", "answer(False)", "Keep"),
                Binding("escape", "answer(False)", "Keep", show=False)]
    _WHAT = {"delete": ("Delete", "delete anyway", "They will not run until it is back."),
             "rename": ("Rename", "rename anyway", "They refer to it by name and will not find "
                        "the new name.")}

    def __init__(self, refusal: SkillInUse) -> None:
        verb, anyway, effect = self._WHAT[refusal.action]
        super().__init__(f"{verb} {refusal.where_used.name}? It is in use",
                         f"{refusal.uses}.\n{effect}", hint=f"y {anyway} · n keep it",
                         markup=False)
        self.refusal = refusal


#: What an operator's stop of a run does (the executor's rules, :mod:`engine.behaviours.executor`):
#: verb, and the effect with ``{state}`` for the active state.
STOP_EFFECTS = {
    "preempt": ("Preempt", "The active state {state} stops at the run's next tick through its "
                "clean-up: its preempt stops the motion, then its on_exit runs. If the cell is "
                "then not safe (a brake or plunger released, the arm moving), a safe stop "
                "follows: arm stopped, every brake and plunger engaged. The run ends preempted."),
    "abort": ("Abort", "The active state {state} stops at the run's next tick: its preempt "
              "stops the motion, a safe stop of the cell follows at once (arm stopped, every "
              "brake and plunger engaged), then its on_exit runs. The run ends aborted."),
}


def stop_run_text(command: str, state: str) -> str:
    """Body of :class:`StopRunDialog`: what ``command`` (preempt or abort) does to the run."""
    return STOP_EFFECTS[command][1].format(state=state or "(none yet)")


class StopRunDialog(ConfirmDialog):
    """Ask before preempting or aborting a run, saying what the stop will do: ``y`` stops the
    run, ``n`` or Escape keeps it running.

    Dismisses with True (stop) or False (keep running).
    """

    BINDINGS = [Binding("y", "answer(True)", "Stop the run"),
                Binding("n", "answer(False)", "Keep running"),
                Binding("escape", "answer(False)", "Keep running", show=False)]

    def __init__(self, command: str, run: str, behaviour: str, state: str) -> None:
        verb = STOP_EFFECTS[command][0]
        super().__init__(f"{verb} {behaviour} (run {run})?", stop_run_text(command, state),
                         hint=f"y {verb.lower()} · n keep running", markup=False)
        self.command = command


class PromptDialog(ModalScreen[str | None]):
    """Ask for one line of text; Enter returns it, Escape returns None."""

    DEFAULT_CSS = _DIALOG_CSS.format(name="PromptDialog")
    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, title: str, value: str = "", placeholder: str = "",
                 hint: str = "Enter ok · Esc cancel") -> None:
        super().__init__()
        self._title = title
        self._value = value
        self._placeholder = placeholder
        self._hint = hint

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label(self._title, classes="title")
            yield Input(value=self._value, placeholder=self._placeholder)
            yield Label(self._hint, classes="hint")

    def on_mount(self) -> None:
        self.query_one(Input).focus()

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.dismiss(event.value.strip())

    def action_cancel(self) -> None:
        self.dismiss(None)
