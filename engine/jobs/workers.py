"""Which workers are alive: heartbeats in the store, stop requests, and detached launches.

A job sitting ``queued`` with no worker alive never runs; every front end says so ("no worker
running — start one with `cell worker`"). Every :class:`~engine.jobs.worker.Worker` therefore
writes a heartbeat document into the job store while it runs (table file ``jobs/workers``,
keyed table ``workers``, key the worker id)::

    {"id", "host", "pid", "kinds", "started_at", "beat_at" (POSIX s), "job" (id or None),
     "stop_requested"}

It renews ``beat_at`` every :data:`BEAT_INTERVAL` seconds from a thread of its own (also
while a job runs), removes the document when it stops, and stops gracefully when it reads
``stop_requested`` (:func:`request_stop`: the Jobs screen's stop key, ``cell jobs
stop-worker``, from any host). A worker is *alive* (:func:`list_workers`) while its last beat
is younger than :data:`STALE_AFTER` seconds and, on this host, its process exists: a worker
killed outright (SIGKILL) shows as gone at once on its own host, after ``STALE_AFTER`` seconds
elsewhere.

:func:`launch_worker` starts a detached ``cell worker`` (its own session: closing the console
or losing SSH does not stop it) with its log in ``<workspace>/logs/cell-worker-<ms>.log``, and
records the launch (table ``launches`` of the same file), so a worker that dies before its
first beat is seen with the last line of its log (:func:`recent_launches`).
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from engine.errors import BadInput, EngineError, NotFound
from engine.provenance import pid_alive
from engine.store import Database, get_doc, new_doc, remove_doc

from .records import default_user

WORKERS_FILE, WORKERS_TABLE, LAUNCHES_TABLE = "jobs/workers", "workers", "launches"
#: Seconds between two heartbeats of a worker.
BEAT_INTERVAL = 3.0
#: A worker whose last beat is older than this [s] is presumed dead.
STALE_AFTER = 12.0
#: Seconds a launch without a heartbeat is shown (``starting`` or ``died``).
LAUNCH_SHOWN = 120.0
#: Folder of the launched workers' logs, inside the workspace.
LOG_FOLDER = "logs"
#: What to say when a job waits and no worker is alive (names the real command).
NO_WORKER = "no worker running — start one with `cell worker`"

LaunchState = Literal["starting", "running", "stopped", "died"]


def _host() -> str:
    return socket.gethostname()


@dataclass(frozen=True)
class WorkerStatus:
    """One worker as its heartbeat shows it.

    Attributes
    ----------
    id : str
        Lease owner name (``host:pid:xxxx``).
    host : str
    pid : int
    kinds : tuple of str
        Job kinds it runs.
    started_at, beat_at : float
        POSIX s of its start and of its last heartbeat.
    job : str or None
        The job it runs now.
    stop_requested : bool
    alive : bool
        Beat within :data:`STALE_AFTER` s and, on this host, its process exists.
    """

    id: str
    host: str
    pid: int
    kinds: tuple[str, ...]
    started_at: float
    beat_at: float
    job: str | None
    stop_requested: bool
    alive: bool

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (``--json``)."""
        return {"id": self.id, "host": self.host, "pid": self.pid, "kinds": list(self.kinds),
                "started_at": self.started_at, "beat_at": self.beat_at, "job": self.job,
                "stop_requested": self.stop_requested, "alive": self.alive}


def _alive(doc: dict[str, Any], now: float, stale_after: float) -> bool:
    if now - float(doc.get("beat_at", 0.0)) > stale_after:
        return False
    return doc.get("host") != _host() or pid_alive(int(doc.get("pid", 0)))


def beat(db: Database, owner: str, *, kinds: Sequence[str], started_at: float, now: float,
         job: str | None) -> bool:
    """Write the heartbeat of worker ``owner``; returns whether a stop was requested."""
    with db.transaction() as tx:
        table = tx.table(WORKERS_FILE, WORKERS_TABLE)
        old = get_doc(table, owner)
        stop = bool(old is not None and old.get("stop_requested"))
        doc = {"id": owner, "host": _host(), "pid": os.getpid(), "kinds": sorted(kinds),
               "started_at": started_at, "beat_at": now, "job": job,
               "stop_requested": stop}
        remove_doc(table, owner)
        table.insert(new_doc(doc, owner))
    return stop


def forget(db: Database, owner: str) -> None:
    """Remove the heartbeat of worker ``owner`` (this process: it stopped) and mark its
    launch, if it was launched, as ended."""
    key = f"{_host()}:{os.getpid()}"
    with db.transaction() as tx:
        remove_doc(tx.table(WORKERS_FILE, WORKERS_TABLE), owner)
        launches = tx.table(WORKERS_FILE, LAUNCHES_TABLE)
        launch = get_doc(launches, key)
        if launch is not None:
            remove_doc(launches, key)
            launches.insert(new_doc({**launch, "ended": True}, key))


def list_workers(db: Database, *, now: float | None = None,
                 stale_after: float = STALE_AFTER) -> list[WorkerStatus]:
    """Every worker with a heartbeat document, alive first, then by start time."""
    t = time.time() if now is None else now
    with db.snapshot() as tx:
        docs = [dict(d) for d in tx.table(WORKERS_FILE, WORKERS_TABLE).all()]
    out = [WorkerStatus(str(d["id"]), str(d.get("host", "")), int(d.get("pid", 0)),
                        tuple(d.get("kinds", ())), float(d.get("started_at", 0.0)),
                        float(d.get("beat_at", 0.0)), d.get("job"),
                        bool(d.get("stop_requested")), _alive(d, t, stale_after))
           for d in docs]
    return sorted(out, key=lambda w: (not w.alive, w.started_at, w.id))


def alive_workers(db: Database, kind: str | None = None) -> list[WorkerStatus]:
    """The workers alive now (that run ``kind``, when given)."""
    return [w for w in list_workers(db) if w.alive and (kind is None or kind in w.kinds)]


def request_stop(db: Database, worker: str) -> WorkerStatus:
    """Ask worker ``worker`` (its id, a unique prefix, or its pid) to stop gracefully: it
    picks no new job and its running job gets its grace time, then goes back to the queue.

    Raises
    ------
    NotFound
        No worker has such an id or pid.
    BadInput
        The prefix names several workers.
    """
    with db.transaction() as tx:
        table = tx.table(WORKERS_FILE, WORKERS_TABLE)
        docs = [dict(d) for d in table.all()]
        hits = [d for d in docs if d["id"] == worker or str(d.get("pid")) == worker]
        hits = hits or [d for d in docs if worker and str(d["id"]).startswith(worker)]
        if not hits:
            raise NotFound(f"no worker {worker!r}; `cell jobs status` lists the workers")
        if len(hits) > 1:
            raise BadInput(f"worker {worker!r} is ambiguous ({len(hits)} workers match); give "
                           "its full id from `cell jobs status`")
        doc = {**hits[0], "stop_requested": True}
        remove_doc(table, doc["id"])
        table.insert(new_doc(doc, doc["id"]))
    return next(w for w in list_workers(db) if w.id == doc["id"])


class Heartbeat:
    """The heartbeat thread of one worker (see the module docstring).

    Parameters
    ----------
    db : Database
    owner : str
        Worker id.
    kinds : sequence of str
    on_stop : callable
        Called (once) when a beat reads a stop request.
    interval : float
        Seconds between beats.
    """

    def __init__(self, db: Database, owner: str, kinds: Sequence[str],
                 on_stop: Callable[[], None], interval: float = BEAT_INTERVAL) -> None:
        self.db, self.owner, self.kinds = db, owner, tuple(kinds)
        self.on_stop, self.interval = on_stop, float(interval)
        self.job: str | None = None
        self.started_at = time.time()
        self._done = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Beat now and then every ``interval`` seconds until :meth:`stop`."""
        self.beat()
        self._thread = threading.Thread(target=self._loop, name=f"beat-{self.owner}",
                                        daemon=True)
        self._thread.start()

    def beat(self) -> None:
        """One heartbeat (a failed write is retried at the next)."""
        try:
            stop = beat(self.db, self.owner, kinds=self.kinds, started_at=self.started_at,
                        now=time.time(), job=self.job)
        except (EngineError, OSError):
            return
        if stop:
            self.on_stop()

    def _loop(self) -> None:
        while not self._done.wait(self.interval):
            self.beat()

    def stop(self) -> None:
        """Stop beating and remove the heartbeat document."""
        self._done.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        with contextlib.suppress(EngineError, OSError):
            forget(self.db, self.owner)


@dataclass(frozen=True)
class WorkerLaunch:
    """A worker started detached (:func:`launch_worker`).

    Attributes
    ----------
    pid : int
    host : str
    log : str
        Its log file.
    at : float
        POSIX s of the launch.
    by : str
        ``user@host`` who launched it.
    state : {"starting", "running", "stopped", "died"}
        ``running`` once it beats, ``stopped`` once it stopped as asked, ``died`` when its
        process is gone otherwise.
    reason : str
        The last line of its log when it died.
    """

    pid: int
    host: str
    log: str
    at: float
    by: str
    state: LaunchState
    reason: str = ""


def _last_line(path: Path) -> str:
    try:
        lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip()]
    except OSError:
        return "no log"
    return lines[-1][:200] if lines else "no output"


def launch_worker(db: Database, command: Sequence[str], root: Path, *,
                  by: str | None = None) -> WorkerLaunch:
    """Start ``command --home ROOT`` (a ``cell worker``) detached and record the launch.

    Parameters
    ----------
    db : Database
        The workspace's store.
    command : sequence of str
        Prefix that runs ``cell worker`` (e.g. ``[python, -c, RUN_CLI, "worker"]``).
    root : Path
        The workspace folder (``--home``; the log goes to ``ROOT/logs``).
    by : str, optional
        Who launched it (default ``user@host``).

    Raises
    ------
    BadInput
        An empty command, or one that cannot be started (the reason).
    """
    if not command:
        raise BadInput("Expected the command that runs `cell worker`, got []")
    log_dir = root / LOG_FOLDER
    log_dir.mkdir(parents=True, exist_ok=True)
    at = time.time()
    tmp_log = log_dir / f"cell-worker-{int(at * 1000)}.log"
    try:
        with tmp_log.open("a", encoding="utf-8") as out:
            proc = subprocess.Popen([*command, "--home", str(root)], stdin=subprocess.DEVNULL,
                                    stdout=out, stderr=subprocess.STDOUT,
                                    start_new_session=True, cwd=str(root))
    except OSError as exc:
        raise BadInput(f"could not start `cell worker` ({command[0]!r}): "
                       f"{exc.strerror or exc}") from None
    threading.Thread(target=proc.wait, name=f"reap-worker-{proc.pid}", daemon=True).start()
    host, who = _host(), by or default_user()
    doc: dict[str, Any] = {"pid": proc.pid, "host": host, "log": str(tmp_log), "at": at,
                           "by": who}
    key = f"{host}:{proc.pid}"
    with db.transaction() as tx:
        table = tx.table(WORKERS_FILE, LAUNCHES_TABLE)
        for old in [dict(d) for d in table.all()]:
            if at - float(old.get("at", 0.0)) > LAUNCH_SHOWN:
                remove_doc(table, f"{old['host']}:{old['pid']}")
        remove_doc(table, key)
        table.insert(new_doc(doc, key))
    return WorkerLaunch(proc.pid, host, str(tmp_log), at, who, "starting")


def recent_launches(db: Database, *, now: float | None = None) -> list[WorkerLaunch]:
    """Launches of the last :data:`LAUNCH_SHOWN` seconds, newest first, with their state."""
    t = time.time() if now is None else now
    with db.snapshot() as tx:
        docs = [dict(d) for d in tx.table(WORKERS_FILE, LAUNCHES_TABLE).all()]
    beating = {(w.host, w.pid) for w in list_workers(db, now=t) if w.alive}
    out = []
    for d in docs:
        if t - float(d.get("at", 0.0)) > LAUNCH_SHOWN:
            continue
        pid, host = int(d["pid"]), str(d["host"])
        state: LaunchState
        reason = ""
        if d.get("ended"):
            state = "stopped"
        elif (host, pid) in beating:
            state = "running"
        elif host != _host() or pid_alive(pid):
            state = "starting"
        else:
            state, reason = "died", _last_line(Path(d["log"]))
        out.append(WorkerLaunch(pid, host, str(d["log"]), float(d["at"]), str(d["by"]),
                                state, reason))
    return sorted(out, key=lambda w: -w.at)


def worker_line(db: Database) -> str:
    """One line on the workers: ``2 workers alive (pids 12, 13)``, or :data:`NO_WORKER`
    (with a launch that is starting or died, when there is one)."""
    alive = [w for w in list_workers(db) if w.alive]
    if alive:
        pids = ", ".join(str(w.pid) for w in alive)
        noun = "worker" if len(alive) == 1 else "workers"
        stopping = sum(w.stop_requested for w in alive)
        return (f"{len(alive)} {noun} alive (pid {pids})"
                + (f", {stopping} stopping" if stopping else ""))
    for launch in recent_launches(db):
        if launch.state == "starting":
            return f"worker pid {launch.pid} starting"
        if launch.state == "died":
            return f"{NO_WORKER} (the one started at pid {launch.pid} died: {launch.reason})"
    return NO_WORKER
