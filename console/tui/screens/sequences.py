"""The Sequences screen: behaviours with their validation status; start a run with parameters
and an autonomy level; follow it (state machine with the current state, the journal); pause,
resume, preempt, force an outcome; answer operator confirmations.

The console is a *client* of the executor: a run is a separate ``cell run`` process started in
its own session, so closing the console or losing the SSH connection never stops it. Starting
one is a launch (:mod:`engine.operations.runs_launch`): the Launches box lists the recent ones
(made here or elsewhere) with what became of each (refused, died, or the run it started) and,
under its row, the reason of the selected or most recent failed one; its tooltip and Enter on
it give the whole reason, and the journal repeats every outcome in full. The state machine
wraps each state's transitions under it, scrolls, and keeps the current state in view.
Everything shown is read from the store through :mod:`engine.operations.runs_supervise`;
commands go through it too. A console opened later attaches to the running run the same way.

The screen follows the store (:class:`console.tui.app.StoreView`): every change (a run's
journal and state, a launch's report, a skill a behaviour needs) is re-read at once, at most
one re-read at a time; a slow look every :data:`LIVENESS_PERIOD` s notices what no write tells
(a run's process gone without a word).

The KPI view (``v``) shows, in place of the state machine and the journal, the Run@Rate report
of the selected behaviour's last N ended runs (``+``/``-`` change N, ``n`` the KPI whose
histogram is drawn): the report of ``cell kpi report --behaviour B --last N``, made by
:mod:`engine.operations.kpi`. It follows the store the same way: a run that ends anywhere
(this console, another one, ``cell run``) shows in it without a key press; the journals are
read again only when the selection of ended runs changed.
"""

from __future__ import annotations

import shlex
import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, cast

from rich.markup import escape
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Static

from engine.behaviours.schema import AUTONOMY_LEVELS
from engine.errors import BadInput, EngineError
from engine.operations.behaviours import BehaviourEntry, list_behaviours
from engine.operations.kpi import DEFAULT_LAST
from engine.operations.runs import pairs_from_items
from engine.operations.runs_launch import LaunchRequest, LaunchStatus, launch, recent_launches
from engine.operations.runs_supervise import is_active, live_runs, run_journal, supervise

from ..store_watch import Coalesce
from ..widgets.journal_log import JournalLog, device_text
from ..widgets.kpi_view import KpiView
from ..widgets.launch_list import LaunchList, launch_outcome
from ..widgets.screen_tabs import ScreenTabs
from ..widgets.state_graph import StateGraph
from .dialogs import ConfirmDialog, PromptDialog, StopRunDialog

if TYPE_CHECKING:
    from ..app import CellConsole


def failure_reason(entries: list[dict[str, Any]]) -> str:
    """Why a run failed, from its journal: the error of its last failed state (or of the
    executor), "" when none is journalled."""
    for entry in reversed(entries):
        if entry.get("kind") in ("state_failed", "error") and entry.get("error"):
            where = entry.get("state") or entry.get("where") or ""
            return f"{where}: {entry.get('error')}" if where else str(entry.get("error"))
    return ""


def journal_line(entry: dict[str, Any]) -> str:
    """One journal entry as a log line (Rich markup)."""
    kind = entry.get("kind", "")
    t = float(entry.get("t", 0.0))
    if kind == "state_entered":
        body = f"→ [b]{entry.get('state')}[/b]"
    elif kind == "transition":
        body = f"{entry.get('state')} [cyan]{entry.get('outcome')}[/]"
    elif kind == "operator":
        body = (f"[yellow]operator {entry.get('action')} {entry.get('arg', '')}[/] "
                f"({entry.get('user', '')}): {entry.get('result', '')}")
    elif kind == "operator_request":
        body = f"[yellow]asks: {entry.get('message')}[/]"
    elif kind == "error":
        body = f"[red]error in {entry.get('where')}: {entry.get('error')}[/]"
    elif kind == "state_failed":
        body = (f"[red]{escape(str(entry.get('state')))} failed: "
                f"{escape(str(entry.get('error', '')))}[/]")
    elif kind == "run_ended":
        body = f"[b]run ended: {entry.get('status')} {entry.get('outcome', '')}[/b]"
    elif kind == "skill_used":
        body = f"skill {entry.get('name')} v{entry.get('version')}"
    elif kind == "device_event":
        body = f"[grey62]{device_text(str(entry.get('device')), str(entry.get('message')))}[/]"
    else:
        body = kind
    return f"{t:7.2f} {body}"


#: Launches listed in the Launches box (newest first).
SHOWN_LAUNCHES = 4
#: Seconds between two looks at the runs when the store did not change (heartbeats lapse,
#: processes die without writing).
LIVENESS_PERIOD = 2.0
#: How much ``+`` and ``-`` change the number of runs of the KPI view, and its bounds.
KPI_STEP, KPI_MAX = 10, 1000
#: Keys shown in the KPI view only, and keys of the run view only (they act on the live run,
#: which the KPI view does not show; preempt and abort stay in both).
KPI_ACTIONS = frozenset({"run_view", "kpi_last", "kpi_next"})
RUN_VIEW_ACTIONS = frozenset({"kpi_view", "command", "force"})
#: Seconds between two re-checks of the behaviours when the store changes (a run in progress
#: writes its journal many times a second; checking every behaviour each time is wasted work).
CHECK_PERIOD = 1.0


def behaviour_check_text(entry: BehaviourEntry) -> str:
    """The Behaviours box's check column: ``✓ ok``, ``✗ N`` (N problems) or ``✗ error`` (the
    check itself failed)."""
    if entry.status == "ok":
        return "✓ ok"
    return "✗ error" if entry.status == "error" else f"✗ {len(entry.problems)}"


def request_from_text(name: str, text: str) -> LaunchRequest:
    """The launch the run dialog's text asks for: ``autonomy=LEVEL`` and ``KEY=VALUE``
    parameters separated by spaces (an empty value keeps the default).

    Raises
    ------
    BadInput
        Unbalanced quotes, or an item that is not ``KEY=VALUE``.
    """
    try:
        items = shlex.split(text)
    except ValueError as exc:
        raise BadInput(f"run dialog: {exc}; quote values with spaces as KEY='a b'") from None
    autonomy = "high"
    params: dict[str, str] = {}
    for key, value in pairs_from_items(items, "run dialog:"):
        if key == "autonomy":
            autonomy = value
        elif value:
            params[key] = value
    return LaunchRequest(name, params, autonomy)


def run_dialog_text(tree: Any, autonomy: str, last: Mapping[str, str] | None = None) -> str:
    """What the run dialog starts with: ``autonomy=LEVEL`` (the operator's last choice), then
    the behaviour's parameters with the values last chosen (``last``: of its last launch, for
    parameters it still declares) or their defaults."""
    values = {p: str(spec.default) for p, spec in tree.parameters.items()
              if spec.default is not None}
    values.update({k: v for k, v in (last or {}).items() if k in tree.parameters})
    return " ".join([f"autonomy={autonomy}", *(f"{k}={shlex.quote(v)}"
                                               for k, v in values.items())])


class SequencesScreen(Screen[None]):
    """Behaviours, runs and supervision."""

    BINDINGS = [
        Binding("s", "start", "Run"),
        Binding("p", "command('pause')", "Pause"),
        Binding("c", "command('resume')", "Resume"),
        # stopping a run asks first, on keys no other screen uses
        Binding("k", "stop('preempt')", "Preempt", tooltip="Stop the run through the active "
                "state's clean-up (asks first)"),
        Binding("ctrl+k", "stop('abort')", "Abort", tooltip="Stop the run with a safe stop "
                "of the cell (asks first)"),
        Binding("f", "force", "Force"),
        Binding("v", "kpi_view", "KPIs", tooltip="Run@Rate of the selected behaviour's last N "
                "runs (Table 4.4, Fig. 4.3)"),
        Binding("v", "run_view", "Runs", tooltip="Back to the state machine and journal"),
        Binding("plus,equals_sign", "kpi_last(1)", f"N+{KPI_STEP}", key_display="+",
                tooltip=f"Report on {KPI_STEP} more runs"),
        Binding("minus", "kpi_last(-1)", f"N-{KPI_STEP}", key_display="-",
                tooltip=f"Report on {KPI_STEP} fewer runs"),
        Binding("n", "kpi_next", "KPI", tooltip="Histogram of the next measured KPI"),
        Binding("ctrl+r", "refresh", "Refresh", show=False),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.trees: dict[str, Any] = {}
        self.problems: dict[str, list[str]] = {}
        self.live: dict[str, Any] | None = None
        self.run_id = ""
        self._seen_seq = -1
        self._asked: set[str] = set()
        #: Ids of the launches made from this screen, oldest first.
        self.launched: list[str] = []
        #: The recent launches as last read, newest first.
        self.launches: list[LaunchStatus] = []
        self._launch_seen: dict[str, str] | None = None
        #: The run dialog's last choices in this console session: autonomy, and parameters
        #: per behaviour.
        self.last_autonomy = ""
        self.run_params: dict[str, dict[str, str]] = {}
        #: Why the last start from this screen could not even be launched ("" after a launch).
        self.not_started = ""
        self._polls = Coalesce(self.poll)
        self._loads = Coalesce(self.load)
        self._checked_at = 0.0
        #: The KPI view: shown or not, and the number of runs it reports on.
        self.kpi_shown = False
        self.kpi_last = DEFAULT_LAST

    @property
    def console(self) -> CellConsole:
        return cast("CellConsole", self.app)

    def compose(self) -> ComposeResult:
        yield ScreenTabs()
        with Horizontal():
            with Vertical(id="seq-left"):
                # no cell padding: the check column gets its gap from its text, so the longest
                # example name (20) and "✗ error" fit the 28 columns with the scrollbar
                yield DataTable(id="behaviours", cursor_type="row", cell_padding=0)
                yield LaunchList(id="launches")
                yield Static(id="run-status")
            with Vertical(id="seq-right"):
                yield StateGraph()
                yield JournalLog("Journal", id="journal")
                yield KpiView(self.console.ctx.store, id="kpi-view")
        yield Footer()

    def on_mount(self) -> None:
        table = self.query_one("#behaviours", DataTable)
        table.border_title = "Behaviours"
        table.add_columns("name", " check")
        table.focus()
        self.query_one(KpiView).display = False
        self.action_refresh()
        self.set_interval(LIVENESS_PERIOD, self.follow)

    def on_screen_resume(self) -> None:
        self.action_refresh()

    def on_store_change(self, stamp: object) -> None:
        """The store changed somewhere: the runs and launches at once (and the KPI view's
        selection of runs), the behaviours' check at most once a :data:`CHECK_PERIOD`."""
        self.follow()
        if self.kpi_shown:
            self.query_one(KpiView).follow()
        now = time.monotonic()
        if now - self._checked_at >= CHECK_PERIOD:
            self._checked_at = now
            self._loads.request()
        else:
            self.set_timer(CHECK_PERIOD, self._check_later)

    def _check_later(self) -> None:
        if time.monotonic() - self._checked_at >= CHECK_PERIOD:
            self._checked_at = time.monotonic()
            self._loads.request()

    def follow(self) -> None:
        """Re-read the runs and launches (one re-read at a time)."""
        self._polls.request()

    # -- behaviours -------------------------------------------------------------------------
    def action_refresh(self) -> None:
        self._checked_at = time.monotonic()
        self._loads.request()
        self.follow()

    @work(thread=True, group="seq-load", exit_on_error=False)
    def load(self) -> None:
        try:
            self._load()
        finally:
            self.app.call_from_thread(self._loads.done)

    def _load(self) -> None:
        ctx = self.console.ctx
        rows: list[tuple[str, str, Any, list[str]]] = []
        for entry in list_behaviours(ctx.workspace.behaviours_dir, ctx.store):
            rows.append((entry.name, behaviour_check_text(entry), entry.tree,
                         [str(p) for p in entry.problems]))
        self.app.call_from_thread(self._loaded, rows)

    def _loaded(self, rows: list[tuple[str, str, Any, list[str]]]) -> None:
        table = self.query_one("#behaviours", DataTable)
        current = self._selected()
        table.clear()
        self.trees = {}
        self.problems = {}
        for name, status, tree, problems in rows:
            self.trees[name] = tree
            self.problems[name] = problems
            table.add_row(name, f" {status}", key=name)
        names = [r[0] for r in rows]
        if current in names:
            table.move_cursor(row=names.index(current))
        if not rows:
            self.query_one("#run-status", Static).update(
                f"No behaviours in {self.console.ctx.workspace.behaviours_dir}")
        self._show_tree()

    def _selected(self) -> str | None:
        table = self.query_one("#behaviours", DataTable)
        if table.row_count == 0:
            return None
        key = table.coordinate_to_cell_key(table.cursor_coordinate).row_key.value
        return None if key is None else str(key)

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        self._show_tree()
        if self.kpi_shown:
            self.read_kpis()

    def on_data_table_row_selected(self, event: DataTable.RowSelected) -> None:
        self.action_start()

    def _show_tree(self) -> None:
        graph = self.query_one(StateGraph)
        if self.live is not None and self.live_active():
            graph.tree = self.trees.get(str(self.live.get("behaviour"))) or graph.tree
            return
        name = self._selected()
        graph.tree = self.trees.get(name) if name else None
        problems = self.problems.get(name or "", [])
        if problems and not self.live_active():
            first = problems[0].rsplit("/", 1)[-1]
            self.query_one("#run-status", Static).update(
                f"{len(problems)} problem(s), cannot run:\n{first}"[:200])

    def live_active(self) -> bool:
        """Whether a run is going on now."""
        return is_active(self.live)

    # -- starting ---------------------------------------------------------------------------
    def action_start(self) -> None:
        """Ask for the autonomy level and parameters, then start ``cell run`` detached."""
        if not self.console.require_control():
            return
        name = self._selected()
        if name is None:
            return
        tree = self.trees.get(name)
        if tree is None or self.problems.get(name):
            self.notify(f"{name} does not pass validation; fix it first (`cell check {name}`)",
                        severity="error")
            return
        self._ask_run(name, tree)

    @work(thread=True, group="seq-ask", exit_on_error=False)
    def _ask_run(self, name: str, tree: Any) -> None:
        """The run dialog, filled with the choices made last: in this session, else those of
        this operator's launches recorded in the workspace (so they survive a restart)."""
        ctx = self.console.ctx
        try:
            mine = recent_launches(ctx.store, limit=50, user=ctx.user)
        except EngineError:
            mine = []
        autonomy = self.last_autonomy or (mine[0].autonomy if mine else "high")
        params = self.run_params.get(name)
        if params is None:
            params = next((s.params for s in mine if s.behaviour == name), None)
        self.app.call_from_thread(self._show_run_dialog, name,
                                  run_dialog_text(tree, autonomy, params))

    def _show_run_dialog(self, name: str, text: str) -> None:
        def answered(answer: str | None) -> None:
            if answer is None:
                return
            try:
                request = request_from_text(name, answer)
            except BadInput:
                pass                               # _launch says what is wrong
            else:
                self.last_autonomy = request.autonomy
                self.run_params[name] = dict(request.params)
            self._launch(name, answer)

        self.app.push_screen(PromptDialog(
            f"Run {name}: autonomy ({'/'.join(AUTONOMY_LEVELS)}) and parameters",
            value=text, hint="KEY=VALUE separated by spaces · Enter start · Esc cancel"),
            answered)

    @work(thread=True, group="seq-launch", exit_on_error=False)
    def _launch(self, name: str, text: str) -> None:
        ctx = self.console.ctx
        command = [*ctx.run_command, "run", "--cell", str(ctx.extras.get("run_cell", "sim"))]
        try:
            status = launch(ctx.store, ctx.workspace, request_from_text(name, text),
                            command=command, user=ctx.user)
        except EngineError as exc:
            self.app.call_from_thread(self._not_launched, name, str(exc))
            return
        self.app.call_from_thread(self._launched, status)

    def _not_launched(self, name: str, reason: str) -> None:
        """A launch that could not even be recorded (the run dialog's text does not parse,
        the store refused): said in the panel and the journal, not only in a toast."""
        self.notify(f"cannot run {name}: {reason}", severity="error")
        self.not_started = f"{name} not started: {reason}"[:200]
        self.query_one("#run-status", Static).update(self.not_started)
        self.query_one("#journal", JournalLog).add(f"[red]{escape(name)} not started: "
                                                   f"{escape(reason)}[/]")

    def _launched(self, status: LaunchStatus) -> None:
        self.not_started = ""
        self.launched.append(status.launch)
        log = self.query_one("#journal", JournalLog)
        if status.ended_at_start:
            self.notify(f"{status.behaviour} {launch_outcome(status)}", severity="error")
        else:
            self.notify(f"started {status.behaviour} (pid {status.pid}); it runs on without "
                        "this console")
            log.add(f"[b]started {status.behaviour}[/b] (launch {status.launch}, pid "
                    f"{status.pid})")
        self.follow()

    # -- following --------------------------------------------------------------------------
    @work(thread=True, group="seq-poll", exit_on_error=False)
    def poll(self) -> None:
        try:
            self._poll()
        finally:
            self.app.call_from_thread(self._polls.done)

    def _poll(self) -> None:
        store = self.console.ctx.store
        try:
            docs = live_runs(store)
            launches = recent_launches(store, limit=SHOWN_LAUNCHES)
        except EngineError:
            return
        running = [d for d in docs if is_active(d)]
        live = self.live
        mine = set(self.launched)
        started = [s.run for s in launches if s.launch in mine and s.run]
        if running:
            live = running[0]
        elif started and started[0] != self.run_id:
            # a run this screen launched, perhaps over before it was seen running
            live = next((d for d in docs if d.get("run") == started[0]), live)
        elif self.run_id:
            live = next((d for d in docs if d.get("run") == self.run_id), self.live)
        entries: list[dict[str, Any]] = []
        if live is not None:
            try:
                entries = run_journal(store, str(live.get("run")))
            except EngineError:
                entries = []
        self.app.call_from_thread(self._polled, live, entries, launches)

    def _show_launches(self, launches: list[LaunchStatus]) -> None:
        """The Launches box, and every new outcome of a launch in full in the journal (the
        launches found when the screen opened are listed, not repeated in the journal)."""
        self.launches = launches
        self.query_one(LaunchList).launches = launches
        seen = self._launch_seen
        self._launch_seen = {s.launch: s.status for s in launches}
        if seen is None:
            return
        log = self.query_one("#journal", JournalLog)
        for status in reversed(launches):
            before = seen.get(status.launch)
            if before == status.status:
                continue
            if status.ended_at_start:
                log.add(f"[red]{status.behaviour} {launch_outcome(status)}[/]")
            elif status.started and before in (None, "starting"):
                log.add(f"{status.behaviour}: launch {status.launch} started run {status.run}")

    def _failed_launch(self, live: dict[str, Any] | None) -> LaunchStatus | None:
        """The newest launch when it ended at start after the run shown last began (what the
        status box shows instead of that run)."""
        newest = self.launches[0] if self.launches else None
        if newest is None or not newest.ended_at_start or is_active(live):
            return None
        if live is not None and newest.created <= str(live.get("since", "")):
            return None
        return newest

    def _polled(self, live: dict[str, Any] | None, entries: list[dict[str, Any]],
                launches: list[LaunchStatus]) -> None:
        self._show_launches(launches)
        failed = self._failed_launch(live)
        if failed is not None:
            self.query_one("#run-status", Static).update(
                f"{failed.behaviour} {launch_outcome(failed)}")
        if live is None:
            if failed is None and not self.problems.get(self._selected() or ""):
                self.query_one("#run-status", Static).update(self.not_started
                                                             or "no run (s starts one)")
            return
        run = str(live.get("run", ""))
        if run != self.run_id:
            self.run_id = run
            self._seen_seq = -1
            self.query_one("#journal", JournalLog).add(f"[b]attached to run {run}[/b]")
        paused = bool((self.live or {}).get("paused"))
        self.live = live
        if bool(live.get("paused")) != paused:
            self.refresh_bindings()             # Pause or Resume
        log = self.query_one("#journal", JournalLog)
        for e in entries:
            if int(e.get("seq", -1)) > self._seen_seq:
                self._seen_seq = int(e.get("seq", -1))
                log.add(journal_line(e))
        graph = self.query_one(StateGraph)
        self._show_tree()
        active = is_active(live)
        graph.current = str(live.get("state", "")) if active else ""
        ended = [e for e in entries if e.get("kind") == "run_ended"]
        graph.outcome = str(ended[-1].get("outcome") or ended[-1].get("status")) if ended else ""
        status = "PAUSED" if live.get("paused") else str(live.get("status", ""))
        if live.get("stale") and live.get("status") == "running":
            status = "interrupted (no heartbeat)"
        if failed is None:
            why = failure_reason(entries) if not active else ""
            self.query_one("#run-status", Static).update(
                f"run {run}\n{live.get('behaviour', '')} by {live.get('user', '')}\n"
                f"status: {status}" + (f" ({graph.outcome})" if graph.outcome
                                       and graph.outcome != status else "") +
                (f"\nwhy: {escape(why[:200])}" if why else
                 f"\nstate: {live.get('state', '')}\nautonomy: {live.get('autonomy', '')}"))
        requests = live.get("requests") or {}
        if active and isinstance(requests, dict):
            for rid, message in requests.items():
                if rid not in self._asked and self.console.in_control:
                    self._asked.add(rid)
                    self._ask(str(rid), str(message))

    def _ask(self, rid: str, message: str) -> None:
        def answered(yes: bool | None) -> None:
            self._send("confirm" if yes else "decline", rid)

        self.app.push_screen(ConfirmDialog("The run asks", message), answered)

    # -- the KPI view -------------------------------------------------------------------------
    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        """Show and accept the keys of the view shown (the run view or the KPI view)."""
        if action in KPI_ACTIONS:
            return self.kpi_shown
        if action in RUN_VIEW_ACTIONS and self.kpi_shown:
            return False
        if action == "command" and parameters in (("pause",), ("resume",)):
            # the one that applies: resume a paused run, else pause
            return (parameters == ("resume",)) == bool((self.live or {}).get("paused"))
        return True

    def action_kpi_view(self) -> None:
        """Show the KPI report of the selected behaviour in place of the state machine."""
        self._show_kpis(True)

    def action_run_view(self) -> None:
        """Back to the state machine and the journal."""
        self._show_kpis(False)

    def _show_kpis(self, shown: bool) -> None:
        self.kpi_shown = shown
        self.query_one(StateGraph).display = not shown
        self.query_one("#journal", JournalLog).display = not shown
        self.query_one(KpiView).display = shown
        self.refresh_bindings()
        if shown:
            self.read_kpis()

    def action_kpi_last(self, direction: int) -> None:
        """Report on :data:`KPI_STEP` more (``direction`` 1) or fewer (-1) runs."""
        last = self.kpi_last + KPI_STEP * direction
        if direction < 0 and self.kpi_last <= KPI_STEP:
            last = max(1, self.kpi_last // 2)
        elif direction > 0 and self.kpi_last < KPI_STEP:
            last = KPI_STEP
        self.kpi_last = min(KPI_MAX, max(1, last))
        self.read_kpis()

    def action_kpi_next(self) -> None:
        """The histogram of the next measured KPI."""
        self.query_one(KpiView).select_next()

    def read_kpis(self) -> None:
        """Show the report of the selected behaviour's last N runs (read on a worker)."""
        self.query_one(KpiView).ask(self._selected(), self.kpi_last)

    # -- supervision ------------------------------------------------------------------------
    def action_command(self, command: str) -> None:
        if not self.console.require_control():
            return
        if not self.live or self.live.get("status") != "running":
            self.notify("no run is active", severity="warning")
            return
        self._send(command, "")

    def action_stop(self, command: str) -> None:
        """Preempt or abort the run after the operator confirmed what the stop does."""
        if not self.console.require_control():
            return
        live = self.live
        if not live or live.get("status") != "running":
            self.notify("no run is active", severity="warning")
            return

        def answered(yes: bool | None) -> None:
            if yes:
                self._send(command, "")

        self.app.push_screen(StopRunDialog(command, str(live.get("run", "")),
                                           str(live.get("behaviour", "")),
                                           str(live.get("state", ""))), answered)

    def action_force(self) -> None:
        if not self.console.require_control():
            return
        if not self.live or self.live.get("status") != "running":
            self.notify("no run is active", severity="warning")
            return

        def answered(outcome: str | None) -> None:
            if outcome:
                self._send("force", outcome)

        self.app.push_screen(PromptDialog(f"Force an outcome of {self.live.get('state')}",
                                          placeholder="outcome"), answered)

    @work(thread=True, group="seq-send", exit_on_error=False)
    def _send(self, command: str, arg: str) -> None:
        ctx = self.console.ctx
        run = str((self.live or {}).get("run", "")) or None
        try:
            reply = supervise(ctx.store, command, arg, run=run, user=ctx.user)
        except EngineError as exc:
            self.app.call_from_thread(self.notify, f"{command} failed: {exc}",
                                      severity="error")
            return
        self.app.call_from_thread(self.notify, f"{command} {arg}: {reply.result}"
                                  .replace(" :", ":"))


__all__ = ["SequencesScreen", "journal_line", "request_from_text", "run_dialog_text"]
