"""Supervision side of the executor: commands from the store, stopping safely, device events,
the heartbeat thread (a mixin of :class:`engine.behaviours.executor.Executor`)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from ..errors import BadInput, EngineError
from ..ports import Cell
from ..store import Database
from . import control
from .journal import RunJournal
from .machine import BehaviourMachine
from .operator import RunOperator
from .runs import RunOptions, Stop, unsafe_reasons
from .schema import Autonomy, check_autonomy
from .state import Context, State


class Supervision:
    """Command handling and safe stopping; expects the attributes below (set by Executor)."""

    cell: Cell
    db: Database
    journal: RunJournal
    operator: RunOperator
    options: RunOptions
    autonomy: Autonomy
    paused: bool
    run_id: str
    _machine: BehaviourMachine
    _status: dict[str, Any]
    _lost_lock: bool

    def _poll(self) -> tuple[str, str] | None:
        """Handle pending commands; returns one that changes the flow (preempt, abort,
        force) for the loop to act on."""
        try:
            pending = control.pending_commands(self.db, self.cell.name, self.run_id)
        except EngineError as exc:
            raise Stop("failed", f"cannot read supervision commands: {exc}") from None
        flow: tuple[str, str] | None = None
        for cid, doc in pending:
            kind, arg, user = doc["command"], str(doc.get("arg", "")), str(doc.get("user", ""))
            ok, result = True, "done"
            if flow is not None:
                ok, result = False, f"ignored: {flow[0]} came first"
            elif kind == "pause":
                self.paused = True
                result = "pausing: the run holds before the next state"
            elif kind == "resume":
                self.paused = False
            elif kind == "autonomy":
                try:
                    self.autonomy = check_autonomy(arg)
                    self._status["autonomy"] = self.autonomy
                except BadInput as exc:
                    ok, result = False, str(exc)
            elif kind in ("confirm", "decline"):
                try:
                    result = "answered " + self.operator.deliver(kind == "confirm", arg)
                except KeyError:
                    ok, result = False, "no open operator request to answer"
            elif kind == "force":
                leaf = self._machine.state
                outs = tuple(self._machine.leaves[leaf].spec.transitions)
                if arg not in outs:
                    ok, result = False, (f"state {leaf!r} has no outcome {arg!r}; its "
                                         f"outcomes are {list(outs)}")
                else:
                    flow = (kind, arg)
            elif kind in ("preempt", "abort"):
                flow = (kind, arg)
            self.journal.record("operator", action=kind, arg=arg, user=user, ok=ok,
                                result=result)
            control.finish_command(self.db, self.cell.name, cid, result, ok)
        return flow

    def _on_request(self, rid: str, message: str) -> None:
        self.journal.record("operator_request", id=rid, message=message,
                            state=self._machine.state)

    def _stop_now(self, st: State, ctx: Context, *, active: bool, abort: bool) -> None:
        name = self._machine.state
        if active:
            self._call(st.preempt, ctx, name, "preempt")
        if abort:
            self._safe_stop()
        if active:
            self._call(st.on_exit, ctx, name, "on_exit")
        if not abort:
            unsafe = unsafe_reasons(self.cell)
            if unsafe:
                self.journal.record("safe_stop", reason="after preempt: " + "; ".join(unsafe))
                self._safe_stop()
        self._drain()

    def _call(self, fn: Callable[[Context], None], ctx: Context, state: str, hook: str) -> None:
        try:
            fn(ctx)
        except Exception as exc:  # noqa: BLE001 - recorded; stopping must go on
            self.journal.record("error", where=f"{state}.{hook}", error=str(exc),
                                error_type=type(exc).__name__)

    def _safe_stop(self) -> None:
        try:
            self.cell.safe_stop()
        except Exception as exc:  # noqa: BLE001 - safe_stop must never stop the shutdown
            if hasattr(self, "journal"):
                self.journal.record("error", where="safe_stop", error=str(exc),
                                    error_type=type(exc).__name__)

    def _drain(self) -> None:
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

    def _heartbeat(self, stop: threading.Event) -> None:
        db = type(self.db)(self.db.root, lock_timeout=self.db.lock_timeout)
        interval = self.options.flush_interval
        while not stop.wait(interval):
            entries = self.journal.take()
            status = dict(self._status)
            status["requests"] = self.operator.pending()
            try:
                with db.transaction() as tx:
                    self.journal.write(tx, entries)
                    if not control.update_live(tx, self.cell.name, self.run_id, status):
                        self._lost_lock = True
            except (EngineError, OSError):
                self.journal.put_back(entries)


