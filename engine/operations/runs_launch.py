"""Launch a run in a detached process, and know what became of it.

A front end that must not hold a run (the console: closing it or losing SSH never stops a run)
starts ``cell run`` in its own session. So that a run refused or failed at start is never
silent, every start is a **launch** recorded in the store *before* the process exists:

1. :func:`launch` records the launch (id, behaviour, parameters, autonomy, user, host, time,
   log file), starts ``<command> NAME --autonomy A [--param K=V ...] --operator store
   --home ROOT --launch ID`` with stdout and stderr to ``<workspace>/run-logs/NAME-ID.log``,
   records its pid, and waits for its end on a daemon thread (so the process is reaped and
   its exit code recorded while the launcher lives).
2. The process (:func:`engine.operations.runs.run_here` with ``launch=ID``) reports against the
   launch either a refusal with its one-line reason (:func:`report_refused`: cell busy, an
   invalid behaviour, a bad parameter, ...) or the run id once the executor holds the cell
   (:func:`report_started`).
3. :func:`launch_status` / :func:`recent_launches` derive, from the launch, the run's index
   entry and whether the process is alive, one :class:`LaunchStatus` per launch:

===============  ==========================================================================
status           when
===============  ==========================================================================
``starting``     no report yet and the process lives (or its host is another computer)
``refused``      the process reported a refusal (``reason``)
``died``         no report and the process is gone, or could not be started (``reason``:
                 how it ended and the last line of its log)
run status       a run started (``run``): ``running``, ``finished``, ``failed``,
                 ``preempted``, ``aborted``, or ``interrupted`` (its process is gone, or
                 its lock expired, while the run was going on)
===============  ==========================================================================

Table file ``runs/launches`` (table ``launches``, keyed by launch id) keeps the last
:data:`MAX_LAUNCHES` launches.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import threading
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

from ..behaviours.journal import RunSummary, find_run
from ..behaviours.schema import check_autonomy
from ..errors import BadInput, EngineError, NotFound, excerpt
from ..provenance import current_host, current_user, pid_alive, utc_now
from ..store import Database, SkillStore, get_doc, new_doc, remove_doc
from ..workspace import Workspace

LAUNCH_FILE, LAUNCH_TABLE = "runs/launches", "launches"
#: Folder of the launched processes' logs, inside the workspace.
LOG_FOLDER = "run-logs"
#: Launches kept in the store (the oldest are dropped when a new one is recorded).
MAX_LAUNCHES = 200
#: Characters of a log line quoted in a reason.
MAX_QUOTE = 200

LaunchState = Literal["starting", "refused", "died", "running", "finished", "failed",
                      "preempted", "aborted", "interrupted"]


@dataclass(frozen=True)
class LaunchRequest:
    """What to launch (values are text, typed by the behaviour in the launched process).

    Attributes
    ----------
    behaviour : str
        Behaviour name in the workspace's behaviour folder.
    params : mapping of str to str
        Parameter values as text.
    autonomy : {"off", "low", "high", "full"}
    """

    behaviour: str
    params: Mapping[str, str] = field(default_factory=dict)
    autonomy: str = "high"


@dataclass(frozen=True)
class LaunchStatus:
    """Everything a front end shows about one launch (see the module docstring).

    Attributes
    ----------
    launch : str
        Launch id (``L<UTC yyyymmdd-hhmmss>-<4 hex>``).
    behaviour, autonomy : str
    params : dict of str to str
    user, host : str
        Who launched it, on which computer (the process runs there).
    created : str
        UTC ISO 8601 time of the launch.
    pid : int or None
        The launched process (None until it was started).
    log : str
        Path of its log file.
    status : str
        One of :data:`LaunchState`.
    reason : str
        One line: why it was refused or died, or the run's error.
    run : str
        Id of the run it started ("" before).
    outcome, last_state : str
        Of that run.
    """

    launch: str
    behaviour: str
    params: dict[str, str]
    autonomy: str
    user: str
    host: str
    created: str
    pid: int | None
    log: str
    status: LaunchState
    reason: str = ""
    run: str = ""
    outcome: str = ""
    last_state: str = ""

    @property
    def started(self) -> bool:
        """A run was started (``run`` is set)."""
        return bool(self.run)

    @property
    def ended_at_start(self) -> bool:
        """Refused, or died before a run started."""
        return self.status in ("refused", "died")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON form."""
        return asdict(self)


def new_launch_id() -> str:
    """A sortable, unique launch id: ``L<UTC yyyymmdd-hhmmss>-<4 hex>``."""
    return time.strftime("L%Y%m%d-%H%M%S", time.gmtime()) + "-" + uuid.uuid4().hex[:4]


def one_line(text: str) -> str:
    """The first line of a message, saying how many lines follow (a behaviour with several
    problems reports the first)."""
    lines = [s for s in text.strip().splitlines() if s.strip()]
    if not lines:
        return ""
    more = len(lines) - 1
    return lines[0].strip() + (f" (and {more} more line(s))" if more else "")


# -- launcher side ----------------------------------------------------------------------------
def launch(store: SkillStore, workspace: Workspace, request: LaunchRequest, *,
           command: Sequence[str], user: str | None = None) -> LaunchStatus:
    """Record a launch, start its process detached, and return its first status.

    Parameters
    ----------
    store : SkillStore
        The workspace's store.
    workspace : Workspace
        The process runs in its root, with ``--home`` set to it; its log goes to
        ``<root>/run-logs``.
    request : LaunchRequest
    command : sequence of str
        The command line of ``cell run`` without the behaviour and its options, e.g.
        ``[python, -m, console.cli, run, --cell, sim]``.
    user : str, optional
        Operator (default: the OS user).

    Returns
    -------
    LaunchStatus
        ``starting``, or ``died`` when the process could not be started.

    Raises
    ------
    BadInput
        No behaviour name, an unknown autonomy level, or an empty command (nothing recorded).
    """
    if not request.behaviour.strip():
        raise BadInput("launch: expected a behaviour name, got ''")
    autonomy = check_autonomy(request.autonomy)
    if not command:
        raise BadInput("launch: expected the command that starts `cell run NAME` (what comes "
                       "before NAME), got []")
    params = {str(k): str(v) for k, v in request.params.items()}
    launch_id = new_launch_id()
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", Path(request.behaviour).stem) or "run"
    log = workspace.root / LOG_FOLDER / f"{safe}-{launch_id}.log"
    doc: dict[str, Any] = {
        "launch": launch_id, "behaviour": request.behaviour, "params": params,
        "autonomy": autonomy, "user": user or current_user(), "host": current_host(),
        "created": utc_now(), "pid": None, "log": str(log), "refused": "", "refused_kind": "",
        "runs": [], "exit_code": None, "spawn_error": ""}
    with store.db.transaction() as tx:
        table = tx.table(LAUNCH_FILE, LAUNCH_TABLE)
        table.insert(new_doc(doc, launch_id))
        docs = [dict(get_doc(table, k) or {}) for k in tx.keys(LAUNCH_FILE, LAUNCH_TABLE)]
        for old in _newest_first(docs)[MAX_LAUNCHES:]:
            remove_doc(table, str(old.get("launch")))
    argv = [*command, request.behaviour, "--autonomy", autonomy,
            *(a for k, v in params.items() for a in ("--param", f"{k}={v}")),
            "--operator", "store", "--home", str(workspace.root), "--launch", launch_id]
    try:
        log.parent.mkdir(parents=True, exist_ok=True)
        with log.open("w", encoding="utf-8") as out:
            proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out,
                                    stderr=subprocess.STDOUT, start_new_session=True,
                                    cwd=str(workspace.root))
    except OSError as exc:
        _update(store.db, launch_id, {"spawn_error": f"could not start the run process "
                                                     f"{argv[0]!r}: {exc.strerror or exc}"})
        return launch_status(store, launch_id)
    reaper = threading.Thread(target=_reap, args=(store.db, launch_id, proc), daemon=True,
                              name=f"reap-{launch_id}")
    _REAPERS[launch_id] = reaper
    reaper.start()
    _update(store.db, launch_id, {"pid": proc.pid})
    return launch_status(store, launch_id)


#: The threads reaping the processes this process launched, by launch id, while they run.
_REAPERS: dict[str, threading.Thread] = {}
#: How long a status read waits for this process's own reaper to record an exit code [s].
REAP_WAIT = 2.0


def _reap(db: Database, launch_id: str, proc: subprocess.Popen[bytes]) -> None:
    """Wait for the launched process to end, record its exit code, then reap it (until then
    its pid stays taken, so nobody sees it gone without its exit code)."""
    try:
        code = _exit_code(proc.pid)
        if code is not None:
            # informative only: without it launch_status still sees that the pid is gone
            with contextlib.suppress(EngineError, OSError):
                _update(Database(db.root, lock_timeout=db.lock_timeout), launch_id,
                        {"exit_code": code})
        proc.wait()
    finally:
        _REAPERS.pop(launch_id, None)


def _await_own_reaper(launch_id: str) -> None:
    """A process this process launched has ended (it is a zombie until reaped): wait until the
    reaper has recorded its exit code, so the status says how it ended, not only "ended"."""
    reaper = _REAPERS.get(launch_id)
    if reaper is not None and reaper is not threading.current_thread():
        reaper.join(REAP_WAIT)


def _exit_code(pid: int) -> int | None:
    """Exit code of a child once it ended, without reaping it (negative: killed by that
    signal, as :attr:`subprocess.Popen.returncode`); None where that cannot be told."""
    try:
        info = os.waitid(os.P_PID, pid, os.WEXITED | os.WNOWAIT)
    except (OSError, AttributeError):
        return None
    if info is None:
        return None
    killed = info.si_code in (os.CLD_KILLED, os.CLD_DUMPED)
    return -info.si_status if killed else info.si_status


def _update(db: Database, launch_id: str, fields: Mapping[str, Any]) -> dict[str, Any]:
    """Merge ``fields`` into a launch (read-modify-write under the lock)."""
    with db.transaction() as tx:
        table = tx.table(LAUNCH_FILE, LAUNCH_TABLE)
        doc = get_doc(table, launch_id)
        if doc is None:
            raise NotFound(f"no launch {excerpt(launch_id)} in {db.root}; it was never recorded or "
                           f"is older than the last {MAX_LAUNCHES}")
        merged = {**doc, **fields}
        remove_doc(table, launch_id)
        table.insert(new_doc(merged, launch_id))
    return merged


# -- launched side ----------------------------------------------------------------------------
def report_refused(store: SkillStore, launch_id: str, reason: str, kind: str = "error") -> None:
    """Record that the launched process refused to start the run, with the one-line
    ``reason`` (``kind``: the error's exit-code family, e.g. ``busy``)."""
    _update(store.db, launch_id, {"refused": one_line(reason) or "refused (no reason given)",
                                  "refused_kind": kind, "reported": utc_now()})


def report_started(store: SkillStore, launch_id: str, run: str) -> None:
    """Record that the launched process started run ``run`` (the executor holds the cell)."""
    with store.db.transaction() as tx:
        table = tx.table(LAUNCH_FILE, LAUNCH_TABLE)
        doc = get_doc(table, launch_id)
        if doc is None:
            raise NotFound(f"no launch {excerpt(launch_id)} in {store.db.root}")
        runs = [*doc.get("runs", []), run]
        remove_doc(table, launch_id)
        table.insert(new_doc({**doc, "runs": runs, "reported": utc_now()}, launch_id))


# -- reading ----------------------------------------------------------------------------------
def launch_status(store: SkillStore, launch_id: str) -> LaunchStatus:
    """What became of launch ``launch_id`` (see the module docstring).

    Raises
    ------
    NotFound
        No such launch.
    """
    doc = _read(store.db, launch_id)
    if doc is None:
        raise NotFound(f"no launch {excerpt(launch_id)}; recent launches: "
                       f"{[s.launch for s in recent_launches(store, limit=5)]}")
    return _status(store.db, doc)


def recent_launches(store: SkillStore, *, limit: int = 10, user: str | None = None
                    ) -> list[LaunchStatus]:
    """The last ``limit`` launches (of ``user`` when given), newest first."""
    with store.db.snapshot() as tx:
        if not tx.file_exists(LAUNCH_FILE):
            return []
        table = tx.table(LAUNCH_FILE, LAUNCH_TABLE)
        docs = [dict(get_doc(table, k) or {}) for k in tx.keys(LAUNCH_FILE, LAUNCH_TABLE)]
    docs = [d for d in docs if d and (user is None or d.get("user") == user)]
    return [_status(store.db, d) for d in _newest_first(docs)[:max(0, limit)]]


def _newest_first(docs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Launch documents by creation time, newest first (ids share a second's prefix)."""
    return sorted(docs, key=lambda d: (str(d.get("created", "")), str(d.get("launch", ""))),
                  reverse=True)


def _read(db: Database, launch_id: str) -> dict[str, Any] | None:
    with db.snapshot() as tx:
        if not tx.file_exists(LAUNCH_FILE):
            return None
        doc = get_doc(tx.table(LAUNCH_FILE, LAUNCH_TABLE), launch_id)
    return dict(doc) if doc is not None else None


def _reported(doc: Mapping[str, Any]) -> bool:
    return bool(doc.get("refused") or doc.get("runs") or doc.get("spawn_error"))


def _status(db: Database, doc: dict[str, Any]) -> LaunchStatus:
    """Reads what :func:`status_from_launch` needs: the process (checked *before* the launch
    is read again, so a report written just before the process ended is seen), the run's
    index entry and, for a process that died, its log's last line."""
    alive = process_alive(doc)
    if alive is False and not _reported(doc):
        if doc.get("exit_code") is None:
            _await_own_reaper(str(doc["launch"]))
        doc = _read(db, str(doc["launch"])) or doc
    runs = doc.get("runs") or []
    run = find_run(db, str(runs[-1])) if runs else None
    line = ""
    if alive is False and not _reported(doc):
        line = last_log_line(Path(str(doc.get("log", ""))))
    return status_from_launch(doc, run, alive, line)


def process_alive(doc: Mapping[str, Any]) -> bool | None:
    """Whether the launched process lives: None when that cannot be told here (not started
    yet, or launched on another computer)."""
    pid = doc.get("pid")
    if not isinstance(pid, int) or doc.get("host") != current_host():
        return None
    if doc.get("exit_code") is not None:
        return False
    return pid_alive(pid)


def last_log_line(path: Path) -> str:
    """Last non-empty line of a log (at most :data:`MAX_QUOTE` characters; "" when the file
    is empty or missing)."""
    try:
        with path.open("rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 8192))
            tail = f.read().decode("utf-8", errors="replace")
    except OSError:
        return ""
    lines = [s.strip() for s in tail.splitlines() if s.strip()]
    if not lines:
        return ""
    line = lines[-1]
    return line if len(line) <= MAX_QUOTE else line[:MAX_QUOTE - 1] + "…"


def _ended(pid: Any, exit_code: Any) -> str:
    """How the process ended, as words."""
    if isinstance(exit_code, int) and exit_code < 0:
        try:
            name = signal.Signals(-exit_code).name
        except ValueError:
            name = f"signal {-exit_code}"
        how = f"was killed by {name}"
    elif isinstance(exit_code, int):
        how = f"exited with code {exit_code}"
    else:
        how = "ended"
    return f"the run process (pid {pid}) {how}"


def status_from_launch(doc: Mapping[str, Any], run: RunSummary | None, alive: bool | None,
                       log_line: str) -> LaunchStatus:
    """The :class:`LaunchStatus` of a launch document (a pure function of what was read).

    Parameters
    ----------
    doc : mapping
        The launch as stored.
    run : RunSummary or None
        Index entry of the launch's (last) run, when it reported one.
    alive : bool or None
        Whether its process lives (None: cannot tell).
    log_line : str
        Last line of its log (read only for a process that died before reporting).
    """
    runs = [str(r) for r in doc.get("runs") or []]
    log = str(doc.get("log", ""))
    status: LaunchState
    reason, run_id, outcome, last_state = "", "", "", ""
    if doc.get("refused"):
        status, reason = "refused", str(doc["refused"])
    elif runs:
        run_id = runs[-1]
        if run is None:
            status = "interrupted" if alive is False else "running"
        else:
            status = cast(LaunchState, run.status)
            reason, outcome, last_state = run.error, run.outcome, run.last_state
        if status == "running" and alive is False:
            status = "interrupted"
            reason = (f"{_ended(doc.get('pid'), doc.get('exit_code'))} while the run was "
                      "going on")
    elif doc.get("spawn_error"):
        status, reason = "died", str(doc["spawn_error"])
    elif alive is False:
        status = "died"
        name = Path(log).name
        reason = (f"{_ended(doc.get('pid'), doc.get('exit_code'))} before it reported; "
                  + (f"last line of {name}: {log_line}" if log_line else f"its log {name} is "
                     "empty"))
    else:
        status = "starting"
    pid = doc.get("pid")
    return LaunchStatus(launch=str(doc.get("launch", "")),
                        behaviour=str(doc.get("behaviour", "")),
                        params={str(k): str(v) for k, v in (doc.get("params") or {}).items()},
                        autonomy=str(doc.get("autonomy", "")), user=str(doc.get("user", "")),
                        host=str(doc.get("host", "")), created=str(doc.get("created", "")),
                        pid=pid if isinstance(pid, int) else None, log=log, status=status,
                        reason=reason, run=run_id, outcome=outcome, last_state=last_state)


__all__ = ["LAUNCH_FILE", "LAUNCH_TABLE", "LOG_FOLDER", "LaunchRequest", "LaunchState",
           "LaunchStatus", "MAX_LAUNCHES", "last_log_line", "launch", "launch_status",
           "new_launch_id", "one_line", "process_alive", "recent_launches", "report_refused",
           "report_started", "status_from_launch"]
