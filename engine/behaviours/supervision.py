"""Supervision of one run: its commands, its heartbeat and live status, device events, and
stopping a state safely.

:class:`Supervision` is a collaborator of the run (:class:`engine.behaviours.executor.Run`)
and is given everything it touches when it is made. It reads the supervision commands from the
store and records how each was handled; what a command *means* is the run's business (its
command-dispatch table answers each with a :class:`Reply`). The heartbeat thread writes the
journal and the live status every ``flush_interval`` and notices a lost run lock.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..errors import EngineError
from ..ports import Cell
from ..store import Database
from . import control
from .journal import RunJournal
from .runs import unsafe_reasons
from .state import Context, State


@dataclass(frozen=True)
class Command:
    """A supervision command waiting for the run (:func:`control.send_command`).

    Attributes
    ----------
    id : str
        Command id (key of its document).
    name : str
        One of :data:`control.COMMANDS`.
    arg : str
        Its argument ("" when it takes none).
    user : str
        Who sent it.
    """

    id: str
    name: str
    arg: str
    user: str


@dataclass(frozen=True)
class Reply:
    """How the run handled a command.

    Attributes
    ----------
    ok : bool
        Whether the command was carried out.
    result : str
        One line for the sender.
    action : callable or None
        What the run must do next, before anything else (``force``, ``preempt``, ``abort``);
        called once every pending command has been answered.
    """

    ok: bool = True
    result: str = "done"
    action: Callable[[], None] | None = None


class Supervision:
    """Commands, heartbeat, device events and safe stopping of one run.

    Parameters
    ----------
    cell : Cell
        The cell the run moves.
    db : Database
        The workspace's store database (commands, live status, journal).
    journal : RunJournal
        The run's journal.
    run_id : str
        The run's id (it holds the cell's run lock).
    flush_interval : float
        Wall-clock period [s] of the heartbeat (journal flush and live status).
    live : callable
        Returns the live status to publish (state, progress, paused, requests, ...); called
        from the heartbeat thread.
    """

    def __init__(self, cell: Cell, db: Database, journal: RunJournal, run_id: str, *,
                 flush_interval: float, live: Callable[[], dict[str, Any]]) -> None:
        self.cell = cell
        self.db = db
        self.journal = journal
        self.run_id = run_id
        self.flush_interval = flush_interval
        self._live = live
        #: Set by the heartbeat when the run lock was lost (its lease ran out).
        self.lost_lock = False
        self._stop = threading.Event()
        self._beat = threading.Thread(target=self._heartbeat, daemon=True,
                                      name=f"heartbeat-{run_id}")

    # -- commands -------------------------------------------------------------------------
    def commands(self) -> list[Command]:
        """Commands waiting for this run, oldest first.

        Raises
        ------
        EngineError
            The store cannot be read.
        """
        pending = control.pending_commands(self.db, self.cell.name, self.run_id)
        if not pending:
            return []
        return [Command(cid, str(doc["command"]), str(doc.get("arg", "")),
                        str(doc.get("user", ""))) for cid, doc in pending]

    def reply(self, command: Command, reply: Reply) -> None:
        """Journal how ``command`` was handled (``operator``) and mark it done for its sender."""
        self.journal.record("operator", action=command.name, arg=command.arg,
                            user=command.user, ok=reply.ok, result=reply.result)
        control.finish_command(self.db, self.cell.name, command.id, reply.result, reply.ok)

    # -- stopping -------------------------------------------------------------------------
    def stop_state(self, st: State, ctx: Context, *, active: bool, abort: bool) -> None:
        """Stop the run in state ``st``: ``preempt`` (if it is ``active``, i.e. was entered),
        on abort ``cell.safe_stop()``, ``on_exit``; after a preempt, a safe stop as well when
        the cell is not safe. Exceptions of the hooks are journalled and the next step runs."""
        if active:
            self.call(st.preempt, ctx, st.name, "preempt")
        if abort:
            self.safe_stop()
        if active:
            self.call(st.on_exit, ctx, st.name, "on_exit")
        if not abort:
            unsafe = unsafe_reasons(self.cell)
            if unsafe:
                self.journal.record("safe_stop", reason="after preempt: " + "; ".join(unsafe))
                self.safe_stop()
        self.drain()

    def call(self, fn: Callable[[Context], None], ctx: Context, state: str, hook: str) -> None:
        """Run a state's ``hook`` (``on_exit``, ``preempt``); an exception is journalled."""
        try:
            fn(ctx)
        except Exception as exc:  # noqa: BLE001 - recorded; stopping must go on
            self.journal.record("error", where=f"{state}.{hook}", error=str(exc),
                                error_type=type(exc).__name__)

    def safe_stop(self) -> None:
        """``cell.safe_stop()``; never raises (an exception is journalled)."""
        try:
            self.cell.safe_stop()
        except Exception as exc:  # noqa: BLE001 - safe_stop must never stop the shutdown
            self.journal.record("error", where="safe_stop", error=str(exc),
                                error_type=type(exc).__name__)

    def drain(self) -> None:
        """Journal the cell's device events (``device_event``); never raises."""
        try:
            events = self.cell.drain_events()
        except Exception as exc:  # noqa: BLE001 - events are informative only
            self.journal.record("error", where="drain_events", error=str(exc),
                                error_type=type(exc).__name__)
            return
        for ev in events:
            d = ev.to_dict()
            d["event"] = d.pop("kind", "")
            d["device_time"] = d.pop("time", None)
            self.journal.record("device_event", **d)

    # -- heartbeat ------------------------------------------------------------------------
    def start(self) -> None:
        """Start the heartbeat thread."""
        self._beat.start()

    def stop(self) -> None:
        """Stop the heartbeat thread (if it was started) and wait for it."""
        self._stop.set()
        if self._beat.is_alive():
            self._beat.join(timeout=5.0)

    def _heartbeat(self) -> None:
        db = type(self.db)(self.db.root, lock_timeout=self.db.lock_timeout)
        while not self._stop.wait(self.flush_interval):
            entries = self.journal.take()
            try:
                with db.transaction() as tx:
                    self.journal.write(tx, entries)
                    if not control.update_live(tx, self.cell.name, self.run_id, self._live()):
                        self.lost_lock = True
            except (EngineError, OSError):
                self.journal.put_back(entries)
