"""The run lock, the live status and the supervision channel, all in the store.

Every process that runs or supervises behaviours opens the workspace's store
(:class:`~engine.store.Database`); nothing else is shared. Table files:

=======================  ==========  =========================================================
file                     table       content
=======================  ==========  =========================================================
``runs/live``            ``cells``   per cell: the run lock **and** the live status of its
                                     run (run id, user, host, pid, since, heartbeat, lease,
                                     state, progress, last outcome, paused, pending operator
                                     requests); written by the running process every
                                     heartbeat and on every flush
``runs/index``           ``runs``    per run: summary (behaviour, parameters, user, start,
                                     end, status, outcome, last state, error)
``runs/journal/<run>``   ``events``  the run's journal (:mod:`engine.behaviours.journal`)
``runs/commands/<cell>`` ``commands`` supervision commands for the cell's run, each marked
                                     done with a result by the executor
=======================  ==========  =========================================================

The lock is a lease: a run holds it while its heartbeat (wall-clock seconds since the epoch,
comparable across processes) is younger than ``lease`` seconds. A killed run stops beating; its
lock expires, the next run takes it over and the killed run shows as ``interrupted`` with its
last state. A live lock refuses a second run with ``cell busy: run R by user U since T``.
"""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Mapping
from typing import Any

from ..errors import BadInput, CellBusy, NotFound, excerpt
from ..provenance import current_host, current_user, pid_alive, utc_now
from ..store import Database, get_doc, new_doc, remove_doc

LIVE_FILE, LIVE_TABLE = "runs/live", "cells"
INDEX_FILE, INDEX_TABLE = "runs/index", "runs"
COMMAND_TABLE = "commands"
#: Seconds a run's lock stays valid without a heartbeat (``$CELL_RUN_LEASE`` overrides).
DEFAULT_LEASE = 5.0
LEASE_VAR = "CELL_RUN_LEASE"

#: Supervision commands and whether they take an argument.
COMMANDS: dict[str, bool] = {"pause": False, "resume": False, "preempt": False, "abort": False,
                             "force": True, "autonomy": True, "confirm": False,
                             "decline": False}


def lease_seconds(environ: Mapping[str, str] | None = None) -> float:
    """The lock lease [s]: ``$CELL_RUN_LEASE`` or :data:`DEFAULT_LEASE`."""
    raw = (os.environ if environ is None else environ).get(LEASE_VAR, "")
    try:
        value = float(raw) if raw else DEFAULT_LEASE
    except ValueError:
        raise BadInput(f"${LEASE_VAR} must be a number of seconds, got {excerpt(raw)}") from None
    if not value > 0:
        raise BadInput(f"${LEASE_VAR} must be > 0 s, got {excerpt(raw)}")
    return value


def new_run_id() -> str:
    """A sortable, unique run id: ``R<UTC yyyymmdd-hhmmss>-<4 hex>``."""
    return time.strftime("R%Y%m%d-%H%M%S", time.gmtime()) + "-" + uuid.uuid4().hex[:4]


def commands_file(cell: str) -> str:
    """Table file of the cell's supervision commands."""
    safe = "".join(c if c.isalnum() or c in "_.-" else "_" for c in cell) or "cell"
    return f"runs/commands/{safe}"


def is_stale(live: Mapping[str, Any], now: float | None = None) -> bool:
    """Whether a live document's heartbeat is older than its lease, or its process is gone
    (same host, no such pid: a killed run need not be waited for)."""
    t = time.time() if now is None else now
    if t - float(live.get("heartbeat", 0.0)) > float(live.get("lease", DEFAULT_LEASE)):
        return True
    pid = live.get("pid")
    return (live.get("host") == current_host() and isinstance(pid, int) and pid > 0
            and not pid_alive(pid))


def busy_message(live: Mapping[str, Any]) -> str:
    """``cell busy: run R by user U since T`` with what to do."""
    return (f"cell busy: run {live.get('run')} by user {live.get('user')} since "
            f"{live.get('since')} (behaviour {live.get('behaviour')!r}, pid {live.get('pid')} "
            f"on {live.get('host')}); wait for it, or stop it with `cell runs abort "
            f"{live.get('run')}`")


def acquire(db: Database, cell: str, run: str, behaviour: str, summary: Mapping[str, Any],
            lease: float) -> dict[str, Any]:
    """Take the cell's run lock for ``run`` and write its index entry, atomically.

    A stale lock (killed run) is taken over and its run is marked ``interrupted``. A live run
    on another cell of the workspace (the fake cell beside the simulated one) also holds it:
    one run at a time per workspace.

    Raises
    ------
    CellBusy
        Another live run holds the cell.
    """
    now = time.time()
    live = {"run": run, "cell": cell, "behaviour": behaviour, "user": current_user(),
            "host": current_host(), "pid": os.getpid(), "since": utc_now(), "heartbeat": now,
            "lease": float(lease), "state": "", "progress": None, "last_outcome": "",
            "paused": False, "requests": {}, "status": "running"}
    with db.transaction() as tx:
        cells = tx.table(LIVE_FILE, LIVE_TABLE)
        old = get_doc(cells, cell)
        if old is not None and old.get("status") == "running" and not is_stale(old, now):
            raise CellBusy(busy_message(old))
        for key in tx.keys(LIVE_FILE, LIVE_TABLE):     # one run per workspace, whatever cell
            other = get_doc(cells, key) if key != cell else None
            if other is not None and other.get("status") == "running" \
                    and not is_stale(other, now):
                raise CellBusy(busy_message(other) + f" (on the {key} cell of this workspace: "
                               "one run at a time per workspace)")
        runs = tx.table(INDEX_FILE, INDEX_TABLE)
        if old is not None and old.get("status") == "running":
            prev = get_doc(runs, str(old.get("run")))
            if prev is not None and prev.get("status") == "running":
                remove_doc(runs, str(old.get("run")))
                runs.insert(new_doc({**prev, "status": "interrupted",
                                     "last_state": old.get("state") or prev.get("last_state"),
                                     "error": "the run stopped without finishing (process "
                                              "killed or crashed); its lock expired"},
                                    str(old.get("run"))))
        remove_doc(cells, cell)
        cells.insert(new_doc(live, cell))
        cmds = tx.table(commands_file(cell), COMMAND_TABLE)
        for key in tx.keys(commands_file(cell), COMMAND_TABLE):
            c = get_doc(cmds, key)
            if c is not None and (c.get("done") or c.get("run") not in ("", run)):
                remove_doc(cmds, key)
        runs.insert(new_doc({**summary, "run": run, "cell": cell, "behaviour": behaviour,
                             "user": live["user"], "host": live["host"], "pid": live["pid"],
                             "started": live["since"], "ended": "", "status": "running",
                             "outcome": "", "last_state": "", "error": ""}, run))
    return live


def update_live(tx: Any, cell: str, run: str, fields: Mapping[str, Any]) -> bool:
    """Inside a transaction: merge ``fields`` into the cell's live doc if ``run`` still owns
    it (returns False when another run took the lock over)."""
    cells = tx.table(LIVE_FILE, LIVE_TABLE)
    doc = get_doc(cells, cell)
    if doc is None or doc.get("run") != run:
        return False
    remove_doc(cells, cell)
    cells.insert(new_doc({**doc, **fields, "heartbeat": time.time()}, cell))
    return True


def release(db: Database, cell: str, run: str, result: Mapping[str, Any]) -> None:
    """Mark the run ended in the index and free the cell's lock (if it still holds it)."""
    with db.transaction() as tx:
        runs = tx.table(INDEX_FILE, INDEX_TABLE)
        doc = get_doc(runs, run) or {"run": run}
        remove_doc(runs, run)
        runs.insert(new_doc({**doc, **result, "ended": utc_now()}, run))
        update_live(tx, cell, run, {"status": str(result.get("status", "ended")),
                                    "requests": {}})
        cmds = tx.table(commands_file(cell), COMMAND_TABLE)
        for key in tx.keys(commands_file(cell), COMMAND_TABLE):
            c = get_doc(cmds, key)
            if c is not None and not c.get("done") and c.get("run") in (run, ""):
                remove_doc(cmds, key)
                cmds.insert(new_doc({**c, "done": True, "ok": False, "handled": utc_now(),
                                     "result": f"run {run} ended before the command was "
                                               "handled"}, key))


def live_status(db: Database, cell: str | None = None) -> list[dict[str, Any]]:
    """Live documents (one per cell, or of ``cell``), each with ``stale`` added."""
    with db.snapshot() as tx:
        keys = tx.keys(LIVE_FILE, LIVE_TABLE)
        cells = tx.table(LIVE_FILE, LIVE_TABLE)
        docs = [dict(get_doc(cells, k) or {}) for k in keys if cell in (None, k)]
    now = time.time()
    for d in docs:
        d["stale"] = is_stale(d, now)
    return docs


def active_run(db: Database, run: str | None = None) -> dict[str, Any]:
    """Live document of ``run`` (or of the only running run when None).

    Raises
    ------
    NotFound
        No such running run, or several when ``run`` is None.
    """
    docs = [d for d in live_status(db) if d.get("status") == "running" and not d["stale"]]
    if run:
        docs = [d for d in docs if d.get("run") == run]
        if not docs:
            raise NotFound(f"run {excerpt(run)} is not running; see `cell runs ls`")
        return docs[0]
    if not docs:
        raise NotFound("no run is active; start one with `cell run NAME`")
    if len(docs) > 1:
        raise NotFound(f"{len(docs)} runs are active ({[d['run'] for d in docs]}); name one")
    return docs[0]


def send_command(db: Database, cell: str, run: str, command: str, arg: str = "",
                 user: str | None = None) -> str:
    """Queue a supervision command for ``run`` on ``cell``; returns the command id.

    ``run`` may be "" for whichever run is active when the executor polls.
    """
    if command not in COMMANDS:
        raise BadInput(f"unknown command {excerpt(command)}; expected one of {list(COMMANDS)}")
    if COMMANDS[command] and not arg:
        raise BadInput(f"command {excerpt(command)} needs an argument")
    cid = f"{time.time():.6f}-{uuid.uuid4().hex[:6]}"
    with db.transaction() as tx:
        tx.table(commands_file(cell), COMMAND_TABLE).insert(new_doc(
            {"run": run, "command": command, "arg": arg, "user": user or current_user(),
             "sent": utc_now(), "done": False, "result": ""}, cid))
    return cid


def pending_commands(db: Database, cell: str, run: str) -> list[tuple[str, dict[str, Any]]]:
    """Commands not yet done for ``run`` (or for any run), oldest first (lock-free read)."""
    file = commands_file(cell)
    with db.snapshot() as tx:
        if not tx.file_exists(file):
            return []
        keys = tx.keys(file, COMMAND_TABLE)
        if not keys:
            return []
        table = tx.table(file, COMMAND_TABLE)
        out = []
        for key in sorted(keys):
            doc = get_doc(table, key)
            if doc is not None and not doc.get("done") and doc.get("run") in (run, ""):
                out.append((key, dict(doc)))
    return out


def finish_command(db: Database, cell: str, cid: str, result: str, ok: bool) -> None:
    """Mark a command done with its result (shown by the sender)."""
    file = commands_file(cell)
    with db.transaction() as tx:
        table = tx.table(file, COMMAND_TABLE)
        doc = get_doc(table, cid)
        if doc is not None:
            remove_doc(table, cid)
            table.insert(new_doc({**doc, "done": True, "ok": ok, "result": result,
                                  "handled": utc_now()}, cid))


def command_result(db: Database, cell: str, cid: str) -> dict[str, Any] | None:
    """The command's document once done (None while pending or when it is gone)."""
    file = commands_file(cell)
    with db.snapshot() as tx:
        if not tx.file_exists(file):
            return None
        doc = get_doc(tx.table(file, COMMAND_TABLE), cid)
    return dict(doc) if doc is not None and doc.get("done") else None
