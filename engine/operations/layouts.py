"""Accepting a fixture layout: the cell's hexapod layout is a versioned document in the store.

The operator accepts the layout a job found (the Jobs screen's ``a``, ``cell layout accept
JOB``): :func:`accept_job` stores the job's layout solution as a new version of the entry
``"accepted"`` of the versioned table ``"layouts"`` (:class:`engine.store.VersionedTable`),
with who accepted it and when (``written_by``/``written_at``) and which job it came from.
Earlier versions stay in its history. The operator's ``cell.yaml`` is never touched: the cell
server builds the hexapods from :func:`accepted` when there is one (through
``sim.cell.config.with_solution``), else from ``cell.yaml``'s ``hexapods.solution``.

Only one valid layout can be accepted: a solution mapping
(``sim.layout.solution.LayoutSolution.to_dict``) with status ``optimal`` and every margin
within :data:`FEASIBILITY_TOL`. A batch or a search holds no single layout; a multi-start
holds its best start's (:func:`job_solution`).

When the cell changes
---------------------
The cell lives in the workspace's cell server while one runs. The server follows the accepted
layout itself (:class:`LayoutFollower`, called whenever the store changes): a newer accepted
version is applied -- the served cell saved, closed and built anew on it, the rest of its
state (rail, table, arm, tools, the workpiece the plates hold) kept -- **at once when the cell
is idle** (no run holds its run lock and no client motion runs), **else as soon as the
current run ends**. The server records what it did in the store (table file
``layouts/applied``, one document per cell: :class:`AppliedLayout`), and
:func:`accept_and_apply` (``cell layout accept``, the Jobs screen's accept) waits for that
record to tell the operator which happened. With no server, the cell is built on the accepted
layout when it next starts (the console or ``cell server start``; ``cell run`` and ``cell sim``
without a server build it on every call).
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

from engine.errors import BadInput, EngineError, NotFound
from engine.jobs import JobQueue
from engine.provenance import pid_alive, write_stamp
from engine.store import Database, Record, SkillStore, VersionedTable, new_doc, remove_doc

from .layout_jobs import LAYOUT, LAYOUT_MULTISTART

__all__ = ["FEASIBILITY_TOL", "KEY", "TABLE", "Acceptance", "AcceptedLayout", "AppliedLayout",
           "LayoutFollower", "accept", "accept_and_apply", "accept_job", "accepted",
           "accepted_version", "applied", "check_layout", "current", "history", "job_solution"]

log = logging.getLogger("engine.operations.layouts")

#: Versioned table of accepted layouts, and the key of the cell's layout in it.
TABLE, KEY = "layouts", "accepted"
#: Largest margin violation (m or rad) of a layout that can be accepted.
FEASIBILITY_TOL = 1e-8
_BLOB = "solution"


@dataclass(frozen=True)
class AcceptedLayout:
    """One accepted version of the cell's layout.

    Attributes
    ----------
    version : int
        1, 2, ... (every accept is a new version).
    job, kind, label : str
        The job it came from ("" when accepted from elsewhere), its kind and label.
    accepted_by, accepted_at : str
        ``user@host`` and UTC ISO 8601 time of the accept.
    solution : dict
        The layout solution mapping.
    """

    version: int
    job: str
    kind: str
    label: str
    accepted_by: str
    accepted_at: str
    solution: dict[str, Any]


def _table(store: SkillStore, stamp: Callable[[], tuple[str, str]] = write_stamp
           ) -> VersionedTable:
    return VersionedTable(store.db, TABLE, stamp, noun="layout")


def job_solution(kind: str, result: dict[str, Any]) -> dict[str, Any] | None:
    """The layout solution a job of ``kind`` produced (the one accepting it would store), None
    when its result is not one layout (a batch, a search, a multi-start without a valid
    start)."""
    if kind == LAYOUT:
        return result
    if kind == LAYOUT_MULTISTART:
        solution = result.get("solution")
        return solution if isinstance(solution, dict) else None
    return None


def check_layout(solution: Any) -> None:
    """Raise :class:`BadInput` unless ``solution`` is a valid layout (see the module docstring).
    """
    if not isinstance(solution, dict) or not isinstance(solution.get("hexapods"), list):
        raise BadInput(f"Expected a layout solution (a mapping with hexapods), got "
                       f"{type(solution).__name__}")
    status, violation = solution.get("status"), solution.get("max_violation")
    if status != "optimal" or not isinstance(violation, int | float) \
            or not violation <= FEASIBILITY_TOL:
        raise BadInput(f"Expected a valid layout (status optimal, violation <= "
                       f"{FEASIBILITY_TOL:g}), got status {status!r}, violation {violation!r}; "
                       "accept a layout job that found a valid layout")


def accept(store: SkillStore, solution: dict[str, Any], *, job: str = "", kind: str = "",
           label: str = "", stamp: Callable[[], tuple[str, str]] = write_stamp
           ) -> AcceptedLayout:
    """Store ``solution`` as the cell's new layout version.

    Raises
    ------
    BadInput
        When it is not a valid layout (:func:`check_layout`).
    """
    check_layout(solution)
    body = {"job": job, "kind": kind, "label": label, "status": solution["status"],
            "objective": solution.get("objective")}
    rec = _table(store, stamp).put(KEY, body, {_BLOB: solution}, overwrite=True)
    return _accepted(rec, solution)


def accept_job(store: SkillStore, job_id: str, *,
               stamp: Callable[[], tuple[str, str]] = write_stamp) -> AcceptedLayout:
    """Accept the layout job ``job_id`` found (a unique prefix is enough).

    Raises
    ------
    NotFound
        No such job, or it has no result (not succeeded).
    BadInput
        Its result holds no single layout, or not a valid one.
    """
    queue = JobQueue(store.db)
    job = queue.get(job_id)
    solution = job_solution(job.kind, queue.result(job.id))
    if solution is None:
        raise BadInput(f"job {job.id} ({job.kind}) holds no single layout to accept; accept a "
                       f"{LAYOUT} job or a {LAYOUT_MULTISTART} job with a valid start")
    return accept(store, solution, job=job.id, kind=job.kind, label=job.label, stamp=stamp)


def _accepted(rec: Record, solution: dict[str, Any]) -> AcceptedLayout:
    return AcceptedLayout(rec.version, str(rec.body.get("job", "")),
                          str(rec.body.get("kind", "")), str(rec.body.get("label", "")),
                          rec.written_by, rec.written_at, solution)


def current(store: SkillStore) -> AcceptedLayout | None:
    """The cell's accepted layout, None when none was ever accepted."""
    table = _table(store)
    with store.db.snapshot() as tx:
        rec = table.find(tx, KEY)
        if rec is None:
            return None
        return _accepted(rec, table.read_blob(rec, _BLOB, tx))


def accepted(store: SkillStore) -> tuple[int, dict[str, Any]] | None:
    """``(version, solution mapping)`` of the cell's accepted layout, None when there is none
    (the cell then uses ``cell.yaml``'s ``hexapods.solution``)."""
    layout = current(store)
    return None if layout is None else (layout.version, layout.solution)


def history(store: SkillStore) -> list[AcceptedLayout]:
    """Every accepted version, oldest first (the current one last)."""
    table = _table(store)
    try:
        old = table.history(KEY)
    except NotFound:
        return []
    layouts = [_accepted(rec, table.read_blob(rec, _BLOB)) for rec in old]
    now = current(store)
    return layouts + ([] if now is None else [now])


def accepted_version(store: SkillStore) -> int | None:
    """Version of the cell's accepted layout (None when none was accepted); one small read,
    without the solution."""
    with store.db.snapshot() as tx:
        rec = _table(store).find(tx, KEY)
    return None if rec is None else rec.version


# -- applying the accepted layout to the served cell --------------------------------------------
APPLIED_FILE, APPLIED_TABLE = "layouts/applied", "cells"
ApplyState = Literal["applied", "applying", "pending", "failed"]
#: Seconds :func:`accept_and_apply` waits for the cell server to say what it did.
APPLY_WAIT = 30.0


@dataclass(frozen=True)
class AppliedLayout:
    """What the cell server did with the accepted layout (one record per cell).

    Attributes
    ----------
    cell : str
        The served cell's name.
    version : int or None
        Accepted layout version the served cell stands on (None: ``cell.yaml``'s).
    target : int or None
        The newest accepted version the server saw.
    state : {"applied", "applying", "pending", "failed"}
        ``applied`` (``version == target``), ``applying`` (building the cell on it now),
        ``pending`` (waiting for ``waiting_for`` to end), ``failed`` (``reason``).
    waiting_for : str
        The run (``run R``) or ``a motion`` the apply waits for.
    reason : str
        Why it failed.
    pid : int
        The cell server's process.
    at : float
        POSIX s of the record.
    """

    cell: str
    version: int | None
    target: int | None
    state: ApplyState
    waiting_for: str = ""
    reason: str = ""
    pid: int = 0
    at: float = 0.0


def applied(db: Database) -> list[AppliedLayout]:
    """The cell servers' records (:class:`AppliedLayout`), one per cell."""
    with db.snapshot() as tx:
        docs = [dict(d) for d in tx.table(APPLIED_FILE, APPLIED_TABLE).all()]
    fields = AppliedLayout.__dataclass_fields__
    return [AppliedLayout(**{k: v for k, v in d.items() if k in fields}) for d in docs]


def _record(db: Database, rec: AppliedLayout) -> None:
    with db.transaction() as tx:
        table = tx.table(APPLIED_FILE, APPLIED_TABLE)
        remove_doc(table, rec.cell)
        table.insert(new_doc(asdict(rec), rec.cell))


def _running_run(db: Database, cell: str) -> str:
    """``run R`` when a live run holds the cell's run lock, else ""."""
    from engine.behaviours.control import live_status  # the server's side only

    for doc in live_status(db, cell):
        if doc.get("status") == "running" and not doc["stale"]:
            return f"run {doc.get('run')}"
    return ""


class LayoutFollower:
    """The cell server's side: keeps the served cell on the newest accepted layout.

    Call :meth:`check` whenever the store changed (the server's ``on_store_change``); see the
    module docstring for when the cell changes.

    Parameters
    ----------
    store : SkillStore
        The workspace's store.
    cell : str
        The served cell's name (the key of its run lock).
    version : int or None
        The accepted version the served cell was built on (None: ``cell.yaml``'s).
    rebuild : callable
        ``rebuild(solution) -> bool``: build the served cell on the layout solution mapping;
        False when it cannot now (a client's motion runs); raises
        :class:`~engine.errors.EngineError` (or ValueError) when the layout does not fit the
        cell, leaving the cell as it was.
    """

    def __init__(self, store: SkillStore, cell: str, version: int | None,
                 rebuild: Callable[[dict[str, Any]], bool]) -> None:
        self.store, self.cell, self.version = store, cell, version
        self.rebuild = rebuild
        self._failed: int | None = None
        self._said: tuple[Any, ...] = ()
        self._say("applied", version)

    def _say(self, state: ApplyState, target: int | None, waiting_for: str = "",
             reason: str = "") -> None:
        key = (state, target, waiting_for, reason)
        if key == self._said:
            return
        self._said = key
        _record(self.store.db, AppliedLayout(self.cell, self.version, target, state,
                                             waiting_for, reason, os.getpid(), time.time()))

    def check(self) -> ApplyState | None:
        """Apply a newer accepted layout if the cell is idle; returns what it did (None when
        there is nothing new)."""
        target = accepted_version(self.store)
        if target is None or target == self.version or target == self._failed:
            return None
        busy = _running_run(self.store.db, self.cell)
        if busy:
            self._say("pending", target, busy)
            return "pending"
        layout = current(self.store)
        if layout is None:
            return None
        self._say("applying", layout.version)
        try:
            done = self.rebuild(layout.solution)
        except (EngineError, ValueError, OSError) as exc:
            self._failed = layout.version
            log.error("layout version %d not applied: %s", layout.version, exc)
            self._say("failed", layout.version, reason=str(exc))
            return "failed"
        if not done:
            self._say("pending", layout.version, "a motion")
            return "pending"
        self.version = layout.version
        log.info("the cell stands on accepted layout version %d now", layout.version)
        self._say("applied", layout.version)
        return "applied"


@dataclass(frozen=True)
class Acceptance:
    """An accepted layout and when the cell changes (:func:`accept_and_apply`).

    Attributes
    ----------
    layout : AcceptedLayout
    when : {"now", "after_run", "next_start", "unconfirmed", "failed"}
    message : str
        One line for the operator.
    """

    layout: AcceptedLayout
    when: Literal["now", "after_run", "next_start", "unconfirmed", "failed"]
    message: str


def _server_pid(root: Path) -> int | None:
    from engine.remote import read_info  # not at import: it brings the ports and skills

    info = read_info(root)
    return info.pid if info is not None and pid_alive(info.pid) else None


def accept_and_apply(store: SkillStore, root: Path, job_id: str, *, wait: float = APPLY_WAIT,
                     stamp: Callable[[], tuple[str, str]] = write_stamp) -> Acceptance:
    """Accept the layout job ``job_id`` found (:func:`accept_job`) and say when the cell
    changes: the workspace's cell server (when one runs) applies it at once when the cell is
    idle, else after the current run; this waits up to ``wait`` seconds for the server to say
    which. Without a server the cell is built on it at its next start. ``cell.yaml`` is never
    written.

    Raises
    ------
    NotFound, BadInput
        As :func:`accept_job` (nothing is accepted).
    """
    layout = accept_job(store, job_id, stamp=stamp)
    head = f"layout of job {layout.job} accepted as version {layout.version}"
    pid = _server_pid(root)
    if pid is None:
        return Acceptance(layout, "next_start", f"{head}; no cell server runs, so the cell is "
                          "built on it when it next starts (the console or `cell server "
                          "start`)")
    deadline = time.monotonic() + wait
    while True:
        rec = next((a for a in applied(store.db) if a.pid == pid
                    and a.target is not None and a.target >= layout.version), None)
        if rec is not None and rec.target == layout.version:
            if rec.state == "applied":
                return Acceptance(layout, "now", f"{head}; the cell server (pid {pid}) built "
                                  "the cell on it now (the cell was idle)")
            if rec.state == "pending":
                return Acceptance(layout, "after_run", f"{head}; the cell is busy ("
                                  f"{rec.waiting_for}): the cell server (pid {pid}) applies "
                                  "it as soon as that ends")
            if rec.state == "failed":
                return Acceptance(layout, "failed", f"{head}, but the cell server (pid {pid}) "
                                  f"could not build the cell on it: {rec.reason}; the cell "
                                  f"stays on {_version_text(rec.version)}")
        elif rec is not None:   # a newer version was accepted meanwhile
            return Acceptance(layout, "unconfirmed", f"{head}; version {rec.target} was "
                              "accepted since, and the cell server applies that one")
        if time.monotonic() >= deadline or _server_pid(root) != pid:
            return Acceptance(layout, "unconfirmed", f"{head}; the cell server (pid {pid}) "
                              f"did not confirm within {wait:.0f} s; it applies the layout "
                              "when the cell is idle, and a restarted server builds the cell "
                              "on it")
        time.sleep(0.1)


def _version_text(version: int | None) -> str:
    return "cell.yaml's layout" if version is None else f"layout version {version}"
