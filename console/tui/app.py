"""The console app: five screens as modes, the cell driver, the control lease, the palette.

Build it with :func:`make_app`; the ``cell`` command and the tests use the same factory.
"""

from __future__ import annotations

import gc
from collections.abc import Callable, Iterable
from concurrent.futures import Future
from typing import Any, Protocol, runtime_checkable

from textual import work
from textual.actions import parse as parse_action
from textual.app import App, SystemCommand
from textual.binding import Binding
from textual.reactive import reactive
from textual.screen import Screen

from engine.events import DeviceEvent, WristEvent
from engine.ports import Cell
from engine.store import SkillStore
from engine.workspace import Workspace

from .cell_driver import CellDriver, CellSnapshot
from .context import ConsoleContext, SnapshotRenderer
from .lease import ControlLease
from .messages import CellResult, CellTick, ControlChanged, StoreChanged
from .screens.cell import CellScreen
from .screens.dialogs import ConfirmDialog
from .screens.jobs import JobsScreen
from .screens.sequences import SequencesScreen
from .screens.skills import SkillsScreen
from .screens.teach import TeachScreen
from .store_watch import StoreWatch
from .widgets.screen_tabs import SCREENS

#: Python code that runs the ``cell`` command line (detached runs use it).
RUN_CLI = "from console.cli import main; main()"
ResultCallback = Callable[[Any, BaseException | None], None]


@runtime_checkable
class CellEventsView(Protocol):
    """A screen that shows the cell's wrist and device events as they come."""

    def on_cell_events(self, wrist: list[WristEvent], events: list[DeviceEvent]) -> None:
        """Show the events of one tick (called on the UI thread)."""
        ...


@runtime_checkable
class StoreView(Protocol):
    """A screen or dialog that shows what is in the store: told whenever the store changed,
    in any process (pushed by the cell server or seen by the console's :class:`StoreWatch`)."""

    def on_store_change(self, stamp: Any) -> None:
        """Re-read what it shows (called on the UI thread; read on a worker)."""
        ...


class CellConsole(App[None]):
    """Operator console of the adaptive cell (see :mod:`console.tui`)."""

    CSS_PATH = "console.tcss"
    TITLE = "adaptive cell"
    MODES = {"teach": TeachScreen, "skills": SkillsScreen, "sequences": SequencesScreen,
             "jobs": JobsScreen, "cell": CellScreen}
    DEFAULT_MODE = "teach"
    BINDINGS = [
        # the screen tabs on the top line show F1-F5; the footer keeps its room for the
        # screen's own keys
        Binding("f1", "switch_mode('teach')", "Teach", show=False),
        Binding("f2", "switch_mode('skills')", "Skills", show=False),
        Binding("f3", "switch_mode('sequences')", "Sequences", show=False),
        Binding("f4", "switch_mode('jobs')", "Jobs", show=False),
        Binding("f5", "switch_mode('cell')", "Cell", show=False),
        Binding("ctrl+t", "take_control", "Take control", show=False),
        Binding("ctrl+q", "quit", "Quit", priority=True),
    ]

    in_control: reactive[bool] = reactive(False)
    snapshot: reactive[CellSnapshot | None] = reactive(None, always_update=True)

    def __init__(self, ctx: ConsoleContext, *, freeze_gc: bool = False) -> None:
        super().__init__()
        self.ctx = ctx
        self.freeze_gc = freeze_gc
        self._frozen_screens: set[str] = set()
        self.driver: CellDriver | None = None
        self.lease = ControlLease(ctx.store.db, ttl=ctx.lease_ttl, user=ctx.user)
        self.holder_text = ""
        self.cell_error = ""
        self.control_known = False
        #: What the top line says about the cell and its control, longest first (the screen
        #: tabs show the first that fits; see :func:`~.widgets.screen_tabs.tabs_text`).
        self.status_choices: tuple[str, ...] = ()
        #: The store's change stamp as last told to the views.
        self.store_stamp: Any = None
        self.store_watch = StoreWatch(ctx.store.db.change_stamp, self._on_store,
                                      pushed=self._store_pushed)

    # -- start and stop -------------------------------------------------------------------
    def on_mount(self) -> None:
        self.theme = "textual-dark"
        if self.ctx.cell_label:
            self.title = f"adaptive cell · {self.ctx.cell_label}"
        self._update_subtitle()
        self.acquire_control()
        self.set_interval(max(0.5, self.ctx.lease_ttl / 3.0), self.renew_control)
        self.set_interval(1.0, self.check_link)
        self.store_watch.start()
        if self.ctx.cell_factory is not None:
            self.connect_cell()

    @work(thread=True, exclusive=True, group="cell-connect", exit_on_error=False)
    def connect_cell(self) -> None:
        """Make the cell off the UI thread and start its driver."""
        factory = self.ctx.cell_factory
        if factory is None:
            return
        try:
            cell = factory()
        except Exception as exc:  # shown to the operator; the console still works
            self.cell_error = f"could not start the cell: {exc}"
            self.call_from_thread(self.notify, self.cell_error, severity="error", timeout=10)
            return
        driver = CellDriver(cell, self._on_tick, on_store=self._on_store)
        driver.start()
        self.driver = driver
        self.call_from_thread(self.freeze_heap, "cell")

    def check_link(self) -> None:
        """Reconnect when the link to the cell broke (its server stopped or crashed): the
        factory connects again, starting a server when none runs."""
        driver = self.driver
        if driver is None or not driver.lost:
            return
        self.notify(f"{driver.lost[:120]}; reconnecting", severity="warning", timeout=6)
        self.driver = None
        driver.stop(timeout=0.5)
        self.connect_cell()

    def freeze_heap(self, reason: str) -> None:
        """Move the objects alive now out of the garbage collector's reach (``gc.freeze``).

        A full (generation 2) collection over the start-up heap (numpy, scipy, pybullet,
        Textual) takes about 50 ms on the cell PC: one dropped frame every few seconds. The
        heap is frozen once after the cell connects and once when each screen is first built
        (at most six times), so those pauses go away and later garbage is still collected.
        """
        if self.freeze_gc and reason not in self._frozen_screens:
            self._frozen_screens.add(reason)
            gc.freeze()

    def switch_mode(self, mode: str) -> Any:
        """Show screen ``mode`` (and freeze the heap once the screen was first built)."""
        result = super().switch_mode(mode)
        self.set_timer(0.5, lambda: self.freeze_heap(mode))
        return result

    def _on_tick(self, snap: CellSnapshot, wrist: list[WristEvent],
                 events: list[DeviceEvent]) -> None:
        self.post_message(CellTick(snap, wrist, events))

    def on_cell_tick(self, message: CellTick) -> None:
        self.snapshot = message.snapshot
        for screen in self._mode_screens():
            if isinstance(screen, CellEventsView) and (message.wrist or message.events):
                screen.on_cell_events(message.wrist, message.events)

    # -- the store ---------------------------------------------------------------------------
    def _store_pushed(self) -> bool:
        driver = self.driver
        return driver is not None and driver.pushed

    def _on_store(self, stamp: Any) -> None:
        """A store change pushed by the server or seen by the watch (any thread)."""
        self.post_message(StoreChanged(stamp))

    def on_store_changed(self, message: StoreChanged) -> None:
        """Tell every open view of the store, dialogs included (each re-reads on a worker)."""
        if message.stamp == self.store_stamp:
            return
        self.store_stamp = message.stamp
        for screen in self._open_screens():
            if isinstance(screen, StoreView):
                screen.on_store_change(message.stamp)

    def _open_screens(self) -> list[Screen[Any]]:
        """Every screen of every opened mode, modal dialogs too."""
        out: list[Screen[Any]] = []
        for mode in self.MODES:
            try:
                out.extend(self.get_screen_stack(mode))
            except KeyError:       # a screen not opened yet
                continue
        return out

    def _mode_screens(self) -> list[Screen[Any]]:
        out: list[Screen[Any]] = []
        for mode in self.MODES:
            try:
                stack = self.get_screen_stack(mode)
            except KeyError:       # a screen not opened yet
                continue
            out.extend(s for s in stack if not s.is_modal)
        return out

    async def on_unmount(self) -> None:
        self.store_watch.stop()
        if self.driver is not None:
            self.driver.stop()
        try:
            self.lease.release()
        except Exception:  # the store may be gone at exit; a lapsed lease frees itself
            self.log.warning("could not release the control lease")

    # -- cell commands ----------------------------------------------------------------------
    @property
    def cell(self) -> Cell | None:
        """The connected cell (None before it is ready)."""
        return None if self.driver is None else self.driver.cell

    def cell_call(self, fn: Callable[[Cell], Any], done: ResultCallback | None = None) -> bool:
        """Run ``fn(cell)`` on the cell driver; ``done(result, error)`` later on the UI thread.

        Returns False (and tells the operator) when no cell is connected.
        """
        if self.driver is None:
            self.notify(self.cell_error or "the cell is not connected yet", severity="warning")
            return False
        fut = self.driver.submit(fn)
        self.deliver(fut, done)
        return True

    def deliver(self, fut: Future[Any], done: ResultCallback | None) -> None:
        """Post ``done(result, error)`` to the UI thread when ``fut`` finishes."""
        def finished(f: Future[Any]) -> None:
            err = f.exception()
            self.post_message(CellResult(done, None if err else f.result(), err))

        fut.add_done_callback(finished)

    def on_cell_result(self, message: CellResult) -> None:
        if callable(message.callback):
            message.callback(message.result, message.error)
        elif message.error is not None:
            self.notify(str(message.error), severity="error")

    # -- control lease ----------------------------------------------------------------------
    def require_control(self) -> bool:
        """True when this console controls the cell; otherwise tells the operator how to
        take control."""
        if self.in_control:
            return True
        if not self.control_known:
            self.notify("still asking the store for control of the cell; try again",
                        severity="warning")
            return False
        self.notify(f"watching only: {self.holder_text} controls the cell; ctrl+t to take "
                    "control", severity="warning")
        return False

    @work(thread=True, exclusive=True, group="lease", exit_on_error=False)
    def acquire_control(self, take: bool = False) -> None:
        other = self.lease.acquire(take=take)
        self.post_message(ControlChanged(other is None, "" if other is None
                                         else other.describe()))

    @work(thread=True, exclusive=True, group="lease", exit_on_error=False)
    def renew_control(self) -> None:
        if self.in_control:
            if not self.lease.heartbeat():
                other = self.lease.holder()
                self.post_message(ControlChanged(False, other.describe() if other else ""))
        else:
            # A lapsed lease (its console's process died, its SSH dropped) is free: a console
            # that watched only because of it takes control; a live one is described.
            other = self.lease.holder()
            if other is None:
                other = self.lease.acquire()
            self.post_message(ControlChanged(other is None, other.describe() if other else ""))

    def on_control_changed(self, message: ControlChanged) -> None:
        was = self.in_control and self.control_known
        self.control_known = True
        self.in_control = message.in_control
        self.holder_text = message.holder
        if was and not message.in_control and message.holder:
            self.notify(f"{message.holder} took control; this console now watches",
                        severity="warning", timeout=8)
        self._update_subtitle()

    def _update_subtitle(self) -> None:
        """``sub_title`` and :attr:`status_choices`: who controls the cell (the key to take
        control first when watching, so that a narrow line keeps it)."""
        user = self.ctx.user
        cell = f"{self.ctx.cell_label} · " if self.ctx.cell_label else ""
        if not self.control_known:
            self.status_choices = (f"{cell}{user} · asking for control ...",
                                   f"{cell}asking for control ...", "asking for control ...")
            self.sub_title = f"{user} · asking for control ..."
        elif self.in_control:
            self.status_choices = (f"{cell}{user} · in control", f"{cell}in control",
                                   f"{user} · in control", "in control")
            self.sub_title = f"{user} · in control"
        else:
            holder = f"{self.holder_text} controls" if self.holder_text else "control is free"
            self.status_choices = (f"{cell}watching · ctrl+t take · {holder}",
                                   f"watching · ctrl+t take · {holder}",
                                   f"{cell}watching · ctrl+t take", "watching · ctrl+t take")
            self.sub_title = f"watching · ctrl+t take · {holder}"

    def action_take_control(self) -> None:
        if self.in_control:
            self.notify("this console already controls the cell")
            return
        if not self.holder_text:
            self.acquire_control(take=False)
            return

        def answered(yes: bool | None) -> None:
            if yes:
                self.acquire_control(take=True)

        self.push_screen(ConfirmDialog("Take control of the cell?",
                                       f"{self.holder_text} controls the cell now. Taking "
                                       "control makes that console watch only."), answered)

    # -- command palette --------------------------------------------------------------------
    def get_system_commands(self, screen: Screen[Any]) -> Iterable[SystemCommand]:
        yield from super().get_system_commands(screen)
        for i, (mode, title) in enumerate(SCREENS.items()):
            yield SystemCommand(f"Go to {title}", f"Show the {title} screen · key F{i + 1}",
                                lambda m=mode: self.switch_mode(m))
        yield SystemCommand("Take control", "Control the cell from this console · key ctrl+t",
                            self.action_take_control)
        seen: set[str] = set()
        for binding in screen.BINDINGS:
            if not isinstance(binding, Binding) or not binding.description:
                continue
            if binding.action in seen:
                continue
            _, name, params = parse_action(binding.action)
            if screen.check_action(name, params) is False:     # not offered in this mode
                continue
            seen.add(binding.action)
            key = self.get_key_display(binding).replace("^", "ctrl+", 1)
            help_text = f"{binding.tooltip} · key {key}" if binding.tooltip else f"key {key}"
            yield SystemCommand(f"{type(screen).__name__.removesuffix('Screen')}: "
                                f"{binding.description}", help_text,
                                lambda a=binding.action, s=screen: self._run_screen_action(s, a))

    def _run_screen_action(self, screen: Screen[Any], action: str) -> None:
        self.run_worker(self.run_action(action, screen), exclusive=False)


def make_app(workspace: Workspace, cell_factory: Callable[[], Cell] | None = None, *,
             store: SkillStore | None = None, user: str | None = None, robot: str = "",
             renderer: SnapshotRenderer | None = None, run_command: list[str] | None = None,
             lease_ttl: float = 15.0, cell_label: str = "",
             extras: dict[str, Any] | None = None, freeze_gc: bool = False) -> CellConsole:
    """The console app on ``workspace`` (the ``cell`` command and the tests use this).

    Parameters
    ----------
    workspace : Workspace
        The cell workspace (store, behaviours).
    cell_factory : callable, optional
        Makes the cell; called once on a worker thread. None: no cell (store screens only).
    store : SkillStore, optional
        Defaults to the workspace's store.
    user : str, optional
        Operator name (default: the OS user).
    robot : str
        Robot model recorded with taught skills.
    renderer : callable, optional
        ``renderer(cell, png_path)`` draws the cell (run on the cell driver's thread).
    cell_label : str
        What the cell is, shown in the title.
    run_command : list of str, optional
        Prefix that runs the ``cell`` CLI (detached runs); default ``[python, -c, RUN_CLI]``.
    lease_ttl : float
        Seconds after which a dropped controller loses control.
    freeze_gc : bool
        Freeze the start-up heap (:meth:`CellConsole.freeze_heap`); the ``cell`` command does,
        tests do not (it is process-wide).
    """
    import sys

    ctx = ConsoleContext(workspace=workspace,
                         store=store or SkillStore(workspace.store_dir),
                         cell_factory=cell_factory, robot=robot, renderer=renderer,
                         run_command=run_command or [sys.executable, "-c", RUN_CLI],
                         lease_ttl=lease_ttl, cell_label=cell_label,
                         extras=dict(extras or {}))
    if user:
        ctx.user = user
    return CellConsole(ctx, freeze_gc=freeze_gc)


__all__ = ["CellConsole", "SCREENS", "make_app"]
