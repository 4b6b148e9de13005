"""The Teach screen's teach mode: a reconfiguration program taught by guidance for one passive
part (the rail, the rotary table or a hexapod; thesis 3.2).

The procedure, its order and its interlocks are the engine's
(:class:`engine.operations.teach_program.ProgramTeaching`); this module turns the operator's
keys into its calls and shows where the teaching stands:

* button A (key ``a`` or the wrist's) records the initial and the final pose, the brake key
  ``b`` releases and engages the part's brakes (the table's plungers), ``B`` is the wrist's
  button B (air); switches 1 and 2 keep their meaning;
* the step shown is derived from the cell's state on every change the driver publishes
  (:meth:`ProgramTeachMode.refresh`), so a change made elsewhere (another console, the CLI, a
  safe stop that engaged the brakes) shows as the step it leads to;
* ``s`` saves the generated program as a named entry of kind ``reconfiguration`` through the
  teaching pipeline (:func:`~engine.operations.teach_program.prepare_program`, then the Teach
  screen's overwrite confirmation and commit, as for a capture), ``e`` runs a saved program;
* every recording and brake change keeps the teaching in the workspace
  (:class:`~engine.operations.teach_program.KeptTeaching`), so a console that is killed gets it
  back when it opens again.

Every cell call runs on the cell driver's thread (``console.cell_call``); the store is read and
written on workers.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import Label, OptionList

from engine.errors import EngineError, excerpt
from engine.operations.reconfigure import run_program
from engine.operations.teach_program import (
    KeptTeaching,
    ProgramTeaching,
    prepare_program,
    teachable_parts,
)
from engine.programs.taught import program_from_payload
from engine.store import Skill

from ..teaching import program_view
from ..widgets.journal_log import JournalLog
from ..widgets.program_teach import ProgramPanel, ProgramView
from .dialogs import ConfirmDialog, PromptDialog, SaveCaptureDialog

if TYPE_CHECKING:
    from ..app import CellConsole
    from .teach import TeachScreen


class ChoosePartDialog(ModalScreen[str | None]):
    """Choose the passive part to teach a program for; Enter chooses, Escape cancels."""

    DEFAULT_CSS = """
    ChoosePartDialog { align: center middle; }
    ChoosePartDialog > Vertical { width: 50; max-width: 95%; height: auto;
                                  border: thick $accent; background: $surface; padding: 1 2; }
    ChoosePartDialog Label { width: 100%; }
    ChoosePartDialog Label.title { text-style: bold; margin-bottom: 1; }
    ChoosePartDialog Label.hint { color: $text-muted; margin-top: 1; }
    ChoosePartDialog OptionList { height: auto; max-height: 8; }
    """
    BINDINGS = [Binding("escape", "cancel", "Cancel")]

    def __init__(self, parts: list[str]) -> None:
        super().__init__()
        self.parts = parts

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Label("Teach a reconfiguration program for", classes="title")
            yield OptionList(*self.parts)
            yield Label("↑/↓ choose · Enter teach · Esc cancel", classes="hint")

    def on_mount(self) -> None:
        self.query_one(OptionList).focus()

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        self.dismiss(self.parts[event.option_index])

    def action_cancel(self) -> None:
        self.dismiss(None)


def choose_part(screen: TeachScreen) -> None:
    """``p``: offer the cell's passive parts, then enter teach mode for the one chosen."""
    console = screen.console

    def entered(teaching: ProgramTeaching | None, error: BaseException | None) -> None:
        if teaching is None:
            screen.notify(f"teach mode: {error}", severity="error")
        else:
            screen.enter_program(teaching)

    def chosen(part: str | None) -> None:
        if part:
            console.cell_call(lambda cell: ProgramTeaching(cell, part), entered)

    def offered(parts: list[str] | None, error: BaseException | None) -> None:
        if parts is None:
            screen.notify(f"teach mode: {error}", severity="error")
        else:
            console.push_screen(ChoosePartDialog(parts), chosen)

    console.cell_call(teachable_parts, offered)


def offer_kept_teaching(screen: TeachScreen) -> None:
    """Bring a teaching kept by an earlier console back in teach mode (read once the cell is
    connected: the teaching is checked against it)."""
    kept = KeptTeaching(screen.console.ctx.workspace)

    def loaded(teaching: ProgramTeaching | None, error: BaseException | None) -> None:
        if error is not None:
            screen.notify(f"could not read the kept teaching: {error}", severity="warning")
        elif teaching is not None and screen.program is None:
            screen.enter_program(teaching)
            screen.notify(f"the teaching of the {teaching.part} from an earlier session is "
                          "back (kept until saved or discarded)")

    screen.console.cell_call(kept.load, loaded)


class ProgramTeachMode:
    """The teach mode of the Teach screen for one teaching (module docstring).

    Parameters
    ----------
    screen : TeachScreen
        The screen whose keys and panel this mode uses.
    teaching : ProgramTeaching
        The teaching (new, or kept by an earlier console).
    """

    def __init__(self, screen: TeachScreen, teaching: ProgramTeaching) -> None:
        self.screen = screen
        self.teaching = teaching
        #: What the panel shows (None until the cell was read once).
        self.view: ProgramView | None = None
        #: Something was recorded since the program was last saved.
        self.unsaved = teaching.initial is not None
        #: The name the program was last saved under (offered when saving and running).
        self.last_name = ""
        self._reading = False
        self._again = False

    @property
    def console(self) -> CellConsole:
        return self.screen.console

    @property
    def kept(self) -> KeptTeaching:
        return KeptTeaching(self.console.ctx.workspace)

    @property
    def default_name(self) -> str:
        return self.last_name or f"{self.teaching.part}_program"

    def on(self, cell: Any) -> ProgramTeaching:
        """The teaching on ``cell``, the one the driver owns now (called on the driver's
        thread): after a reconnection the record carries over to the new link."""
        if self.teaching.cell is not cell:
            self.teaching = ProgramTeaching.from_dict(cell, self.teaching.to_dict())
        return self.teaching

    def _log(self, line: str) -> None:
        self.screen.query_one("#presses", JournalLog).add(line)

    def _refused(self, error: BaseException) -> None:
        self._log(f"[red]{excerpt(str(error), 200)}[/]")
        self.screen.notify(str(error), severity="warning")

    # -- following the cell -------------------------------------------------------------------
    def refresh(self) -> None:
        """Read the step from the cell again (one read at a time; changes meanwhile read
        once more when it is done)."""
        if self._reading:
            self._again = True
            return
        self._reading = True
        if not self.console.cell_call(lambda cell: program_view(self.on(cell)), self._viewed):
            self._reading = False

    def _viewed(self, view: ProgramView | None, error: BaseException | None) -> None:
        self._reading = False
        if self.screen.program is not self:          # left teach mode meanwhile
            return
        if view is not None and view != self.view:
            self.view = view
            self.screen.query_one(ProgramPanel).view = view
        elif error is not None:
            self._log(f"[red]reading the teaching failed: {error}[/]")
        if self._again:
            self._again = False
            self.refresh()

    # -- the operator's inputs ----------------------------------------------------------------
    def record(self) -> None:
        """Button A: record the pose the step asks for (kept in the workspace at once)."""
        kept = self.kept

        def do(cell: Any) -> str:
            teaching = self.on(cell)
            which = "initial" if teaching.step().key == "record_initial" else "final"
            pose = teaching.record()
            kept.keep(teaching)
            return f"recorded the {which} pose: {teaching.describe(pose.value)}"

        self.console.cell_call(do, lambda message, error: self._done(message, error, True))

    def toggle_brakes(self) -> None:
        """The brake key: release or engage the part's brakes (the cell's interlocks refuse
        what is unsafe; the message says what to do)."""
        kept = self.kept

        def do(cell: Any) -> str:
            teaching = self.on(cell)
            what = teaching.toggle_brakes()
            kept.keep(teaching)
            return what

        self.console.cell_call(do, self._done)

    def approach(self) -> None:
        """Key n: the arm moves onto the part's coupling by itself
        (:meth:`ProgramTeaching.approach`); the operator then locks the tool changer."""
        self._log(f"moving onto {self.teaching.coupling} ...")
        self.console.cell_call(lambda cell: self.on(cell).approach(), self._done)

    def _done(self, message: str | None, error: BaseException | None,
              recorded: bool = False) -> None:
        if message is None:
            self._refused(error or RuntimeError("no answer from the cell"))
        else:
            self.unsaved = self.unsaved or recorded
            self._log(f"[green]{message}[/]")
        self.refresh()

    def leave(self) -> None:
        """Leave teach mode (asks first when recorded poses are not saved)."""
        if not self.unsaved:
            self.screen.leave_program()
            return

        def answered(yes: bool | None) -> None:
            if yes:
                self.screen.leave_program()

        self.screen.app.push_screen(ConfirmDialog(
            "Leave teach mode?", f"The poses recorded for the {self.teaching.part} are not "
            "saved; leaving forgets them.", markup=False), answered)

    def discard(self) -> None:
        """Forget what was recorded (asks first when something is recorded)."""
        if self.teaching.initial is None:
            self.screen.notify("nothing recorded yet", severity="information")
            return

        def answered(yes: bool | None) -> None:
            if yes:
                self.teaching.reset()
                self.unsaved = False
                self.screen.forget_teaching()
                self._log(f"discarded the poses recorded for the {self.teaching.part}")
                self.refresh()

        self.screen.app.push_screen(ConfirmDialog(
            "Discard the recorded poses?",
            f"The poses recorded for the {self.teaching.part} are forgotten; teaching starts "
            "again from the initial pose.", markup=False), answered)

    # -- saving and running -------------------------------------------------------------------
    def save(self) -> None:
        """Ask for the program's name, then prepare it (a worker) and store it through the
        Teach screen's overwrite confirmation."""
        view = self.view
        if view is None or not view.can_save:
            what = view.instruction if view is not None else "the cell is not read yet"
            self.screen.notify(f"nothing to save yet: {what}", severity="warning")
            return
        try:
            program = self.teaching.program()
        except EngineError as exc:           # recorded since the step was read: say why
            self.screen.notify(f"nothing to save yet: {exc}", severity="warning")
            return

        def chosen(answer: tuple[str, str] | None) -> None:
            if answer is not None:
                self.screen.run_worker(lambda: self._prepare(answer[0]), thread=True,
                                       group="save", exit_on_error=False)

        self.screen.app.push_screen(SaveCaptureDialog(
            f"Save the program: {program.target()}", ("reconfiguration",),
            default_name=self.default_name), chosen)

    def _prepare(self, name: str) -> None:
        """Prepare the program (on a worker); the overwrite question comes after."""
        console = self.console
        try:
            prepared = prepare_program(console.ctx.store, name, self.teaching,
                                       robot=console.ctx.robot,
                                       description=self.teaching.program().target())
        except EngineError as exc:
            console.call_from_thread(self.screen.notify, f"not saved: {exc}", severity="error")
            return
        console.call_from_thread(self.screen.confirm_save, prepared)

    def saved(self, skill: Skill) -> None:
        """The program was stored as ``skill``: show it and stop keeping the teaching."""
        self.last_name = skill.name
        self.unsaved = False
        self.screen.forget_teaching()
        try:
            lines = program_from_payload(skill.payload, skill.name).lines()
        except EngineError:
            lines = []
        for line in lines[:2]:
            self._log(f"  {line}")

    def run(self) -> None:
        """Ask for a saved program's name and run it on the cell
        (:func:`engine.operations.reconfigure.run_program`, as ``cell sim program`` does)."""
        def named(name: str | None) -> None:
            if name:
                store = self.console.ctx.store
                self._log(f"running program {excerpt(name)} ...")
                self.console.cell_call(lambda cell: run_program(cell, store, name),
                                       lambda r, e: self._ran(name, r, e))

        self.screen.app.push_screen(PromptDialog(
            "Run a reconfiguration program (its seven steps, from where the part is)",
            value=self.default_name), named)

    def _ran(self, name: str, result: dict[str, Any] | None,
             error: BaseException | None) -> None:
        report = None if result is None else result.get("report")
        if result is None or report is None:
            self._log(f"[red]program {excerpt(name)} not run: {error}[/]")
            self.screen.notify(f"program {name} not run: {error}", severity="error")
        elif not report["ok"]:
            self._log(f"[red]{report['program']} failed: {report['error']}[/]")
            self.screen.notify(f"program {name} failed: {report['error']}", severity="error")
        else:
            failed = [c["name"] for c in result.get("checks", []) if not c["ok"]]
            target = result.get("program", {}).get("target", "")
            self._log(f"[green]{report['program']} done in {report['duration']:.1f} s: "
                      f"{target}[/]")
            if failed:
                self.screen.notify(f"program {name} done, but checks failed: "
                                   f"{', '.join(failed)}", severity="warning")
            else:
                self.screen.notify(f"program {name} done: {target}")
        self.refresh()


__all__ = ["ChoosePartDialog", "ProgramTeachMode", "choose_part", "offer_kept_teaching"]
