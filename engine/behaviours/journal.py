"""The run journal: what every run did, in the store (``cell runs ls|show``).

Each entry is a plain JSON object ``{"seq", "kind", "t", "wall", ...}``: ``t`` is cell-clock
time [s], ``wall`` UTC ISO 8601. Kinds written by the executor:

=====================  ====================================================================
kind                   data
=====================  ====================================================================
``run_started``        behaviour, file, parameters, userdata, autonomy, start_at, cell
``state_entered``      state (dotted path for sub-behaviour states), entry (1, 2, ...)
``transition``         state, outcome, to, forced (bool)
``skill_used``         name, version, skill_kind, state — every skill load (:class:`StoreSkills`)
``device_event``       :meth:`engine.events.DeviceEvent.to_dict` fields (its ``kind`` and
                       ``time`` as ``event`` and ``device_time``)
``operator``           action (pause, resume, preempt, abort, force, autonomy, confirm,
                       decline), arg, user, result
``operator_request``   id, message, state
``state_failed``       state, device, error, error_type (from :meth:`State.tick`)
``kpi``                name, value, lsl, usl, ... (measure states)
``error``              where, error, error_type
``run_ended``          status, outcome, last_state, error
=====================  ====================================================================

Entries are buffered and written in batches (every flush of the executor's heartbeat thread,
at most ``flush_interval`` apart, and at once for errors and at the end), so a run killed with
SIGKILL loses at most the last fraction of a second; its index entry then shows
``interrupted`` with the last state from the live status. A journal file damaged afterwards
(truncated, overwritten) is recovered by ``cell skills store recover`` to its last complete
event: every event of its last good copy plus every complete event before the damage
(:func:`engine.store.recover_store`).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from ..errors import DeviceError, NotFound
from ..provenance import utc_now
from ..store import Database, SkillStore, get_doc
from .control import INDEX_FILE, INDEX_TABLE, LIVE_FILE, LIVE_TABLE, STALLED_AFTER, is_stale

EVENTS_TABLE = "events"
_RESERVED = frozenset({"seq", "kind", "t", "wall"})


def journal_file(run: str) -> str:
    """Table file of a run's journal."""
    return f"runs/journal/{run}"


def _plain(value: Any) -> Any:
    """JSON-safe copy (numpy scalars and arrays become floats and lists)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, bool | int | str) or value is None:
        return value
    if isinstance(value, float):
        return value if value == value and abs(value) != float("inf") else str(value)
    tolist = getattr(value, "tolist", None)
    if callable(tolist):
        return _plain(tolist())
    return str(value)


class RunJournal:
    """Buffered, thread-safe journal of one run (implements :class:`~.state.Journal`).

    Parameters
    ----------
    db : Database
        The workspace's store database.
    run : str
        Run id.
    now : callable
        Cell-clock time [s] stamped on each entry.
    """

    def __init__(self, db: Database, run: str, now: Callable[[], float]) -> None:
        self.db = db
        self.run = run
        self._now = now
        self._lock = threading.Lock()
        self._pending: list[dict[str, Any]] = []
        self._seq = 0
        self._t = 0.0
        #: Called with every entry as it is recorded (progress display); must not raise.
        self.listener: Callable[[dict[str, Any]], None] | None = None

    def record(self, kind: str, /, **data: Any) -> None:
        """Append one entry (written at the next :meth:`flush`). Data keys named like the
        entry's own fields (``seq``, ``kind``, ``t``, ``wall``) get a ``data_`` prefix."""
        fields = {("data_" + k if k in _RESERVED else k): v for k, v in _plain(data).items()}
        try:        # outside the lock: a stalled cell server must not hold up the heartbeat
            t = round(float(self._now()), 6)
        except DeviceError:     # the cell's clock cannot be read: the last time stamped
            t = self._t
        with self._lock:
            self._seq += 1
            self._t = t
            entry = {"seq": self._seq, "kind": kind, "t": t,
                     "wall": utc_now(), **fields}
            self._pending.append(entry)
        if self.listener is not None:
            self.listener(entry)

    @property
    def entries_recorded(self) -> int:
        """Entries recorded so far (written or pending)."""
        return self._seq

    @property
    def last_t(self) -> float:
        """Cell time [s] stamped on the last entry (0 before the first)."""
        return self._t

    def take(self) -> list[dict[str, Any]]:
        """Remove and return the entries not yet written."""
        with self._lock:
            out, self._pending = self._pending, []
        return out

    def put_back(self, entries: list[dict[str, Any]]) -> None:
        """Return entries whose write failed (they go first at the next flush)."""
        with self._lock:
            self._pending = entries + self._pending

    def write(self, tx: Any, entries: list[dict[str, Any]]) -> None:
        """Inside a transaction: append ``entries`` to the journal table."""
        if entries:
            tx.table(journal_file(self.run), EVENTS_TABLE, keyed=False).insert_multiple(entries)

    def flush(self) -> None:
        """Write pending entries now (own transaction)."""
        entries = self.take()
        if not entries:
            return
        try:
            with self.db.transaction() as tx:
                self.write(tx, entries)
        except BaseException:
            self.put_back(entries)
            raise


class StoreSkills:
    """Skills by name from the store; every load is journalled with its version.

    Implements :class:`~engine.behaviours.state.SkillSource`. Each :meth:`load` reads the
    store afresh, so a skill re-taught (overwritten) between runs changes the next run.
    """

    def __init__(self, store: SkillStore, journal: Any = None,
                 state: Callable[[], str] | None = None) -> None:
        self.store = store
        self.journal = journal
        self._state = state or (lambda: "")

    def load(self, name: str) -> tuple[str, int, Any]:
        """``(kind, version, object)`` of the current version of ``name`` (NotFound if none)."""
        skill = self.store.get(name)
        if self.journal is not None:
            self.journal.record("skill_used", name=name, version=skill.version,
                                skill_kind=skill.kind,
                                state=self._state(), written_by=skill.written_by,
                                written_at=skill.written_at)
        return skill.kind, skill.version, skill.to_object()

    def kind_of(self, name: str) -> str | None:
        """Kind of ``name``, or None when no such skill exists."""
        try:
            return self.store.info(name).kind
        except NotFound:
            return None


@dataclass(frozen=True)
class RunSummary:
    """One run as listed by ``cell runs ls``."""

    run: str
    behaviour: str
    cell: str
    user: str
    started: str
    ended: str
    status: str
    outcome: str
    last_state: str
    error: str
    data: dict[str, Any]
    #: What holds up a running run ("cell server stalled 4 s"), "" when nothing does.
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON (the index document with the derived status)."""
        return {**self.data, "run": self.run, "status": self.status,
                "last_state": self.last_state, "error": self.error, "note": self.note}


def _summary(doc: dict[str, Any], live: dict[str, dict[str, Any]]) -> RunSummary:
    status = str(doc.get("status", ""))
    last = str(doc.get("last_state", ""))
    error = str(doc.get("error", ""))
    note = ""
    if status == "running":
        cur = live.get(str(doc.get("cell")))
        owns = cur is not None and cur.get("run") == doc.get("run")
        if owns and cur is not None:
            last = str(cur.get("state") or last)
        if not owns or cur is None or is_stale(cur):
            status = "interrupted"
            error = error or "the run stopped without finishing (process killed or crashed)"
        elif float(cur.get("cell_unanswered") or 0.0) >= STALLED_AFTER:
            note = f"cell server stalled {float(cur['cell_unanswered']):.0f} s"
    return RunSummary(run=str(doc.get("run")), behaviour=str(doc.get("behaviour", "")),
                      cell=str(doc.get("cell", "")), user=str(doc.get("user", "")),
                      started=str(doc.get("started", "")), ended=str(doc.get("ended", "")),
                      status=status, outcome=str(doc.get("outcome", "")), last_state=last,
                      error=error, data=dict(doc), note=note)


def list_runs(db: Database, *, behaviour: str | None = None, limit: int | None = None
              ) -> list[RunSummary]:
    """Runs, oldest first; a run whose process died shows as ``interrupted``."""
    with db.snapshot() as tx:
        keys = tx.keys(INDEX_FILE, INDEX_TABLE)
        runs = tx.table(INDEX_FILE, INDEX_TABLE)
        docs = [dict(get_doc(runs, k) or {}) for k in keys]
        cells = tx.table(LIVE_FILE, LIVE_TABLE)
        live = {k: dict(get_doc(cells, k) or {}) for k in tx.keys(LIVE_FILE, LIVE_TABLE)}
    out = [_summary(d, live) for d in docs
           if behaviour is None or d.get("behaviour") == behaviour]
    out.sort(key=lambda r: (r.started, r.run))
    return out[-limit:] if limit else out


def find_run(db: Database, run: str) -> RunSummary | None:
    """Summary of the run with exactly this id (None when the index has none), read without
    the rest of the index."""
    with db.snapshot() as tx:
        doc = get_doc(tx.table(INDEX_FILE, INDEX_TABLE), run)
        if doc is None:
            return None
        cell = str(doc.get("cell", ""))
        live = get_doc(tx.table(LIVE_FILE, LIVE_TABLE), cell) if cell else None
    return _summary(dict(doc), {cell: dict(live)} if live is not None else {})


def show_run(db: Database, run: str) -> tuple[RunSummary, list[dict[str, Any]]]:
    """Summary and journal entries of ``run`` (a unique prefix of the id is enough).

    For an interrupted run the last state is also taken from the journal's last
    ``state_entered`` entry.
    """
    runs = list_runs(db)
    hits = [r for r in runs if r.run == run] or [r for r in runs if r.run.startswith(run)]
    if len(hits) != 1:
        near = [r.run for r in runs[-5:]]
        raise NotFound(f"no run {run!r}" + ("" if not hits else f" ({len(hits)} match)")
                       + f"; recent runs: {near}" if near else f"no run {run!r}; none yet")
    summary = hits[0]
    entries = read_journal(db, summary.run)
    if summary.status == "interrupted" and not summary.last_state:
        entered = [e for e in entries if e.get("kind") == "state_entered"]
        if entered:
            summary = replace(summary, last_state=str(entered[-1].get("state", "")))
    return summary, entries


def read_journal(db: Database, run: str) -> list[dict[str, Any]]:
    """Journal entries of ``run`` in order (empty when none were written)."""
    with db.snapshot() as tx:
        if not tx.file_exists(journal_file(run)):
            return []
        table = tx.table(journal_file(run), EVENTS_TABLE, keyed=False)
        entries = [dict(d) for d in table.all()]
    entries.sort(key=lambda e: int(e.get("seq", 0)))
    return entries
