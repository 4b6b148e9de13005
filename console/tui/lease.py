"""Who controls the cell: a control lease in the store with a heartbeat.

One console controls the cell at a time; the others watch read-only. The controller renews
its lease every few seconds (:meth:`ControlLease.heartbeat`); a lease whose heartbeat is older
than its ``ttl`` has lapsed (the controller's SSH connection dropped, its process died) and any
console may take it. Taking a live lease from another console is explicit
(:meth:`ControlLease.acquire` with ``take=True``, after the operator confirmed).

The lease is one document ``cell`` in the store file ``console/lease.json``, written under the
store's cross-process lock, so two consoles can never both believe they control the cell.
"""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass

from engine.provenance import current_host, current_user
from engine.store import Database, get_doc, new_doc, remove_doc

_FILE = "console/lease"
_TABLE = "lease"
_KEY = "cell"


@dataclass(frozen=True)
class Holder:
    """The console holding the lease.

    Attributes
    ----------
    id : str
        Console session id.
    user, host : str
    pid : int
    since : float
        Unix time the lease was taken [s].
    heartbeat : float
        Unix time of the last renewal [s].
    ttl : float
        Seconds without a heartbeat after which the lease lapses.
    """

    id: str
    user: str
    host: str
    pid: int
    since: float
    heartbeat: float
    ttl: float

    def alive(self, now: float) -> bool:
        """Whether the lease is still held at Unix time ``now``."""
        return now - self.heartbeat <= self.ttl

    def describe(self) -> str:
        """``user@host (pid N) since HH:MM:SS``."""
        since = time.strftime("%H:%M:%S", time.localtime(self.since))
        return f"{self.user}@{self.host} (pid {self.pid}) since {since}"


class ControlLease:
    """The control lease of one console session (see the module docstring).

    Parameters
    ----------
    db : Database
        The workspace's store database.
    ttl : float
        Lease lifetime without heartbeat [s].
    clock : callable
        Unix time source (tests pass a fake one).
    """

    def __init__(self, db: Database, *, ttl: float = 15.0,
                 clock: Callable[[], float] = time.time, user: str | None = None) -> None:
        self.db = db
        self.ttl = float(ttl)
        self.clock = clock
        self.id = uuid.uuid4().hex[:12]
        self.user = user or current_user()

    def _doc(self, now: float) -> dict[str, object]:
        return {"id": self.id, "user": self.user, "host": current_host(), "pid": os.getpid(),
                "since": now, "heartbeat": now, "ttl": self.ttl}

    def holder(self) -> Holder | None:
        """The live holder (None when nobody holds a live lease)."""
        with self.db.snapshot() as tx:
            if not tx.file_exists(_FILE):
                return None
            doc = get_doc(tx.table(_FILE, _TABLE), _KEY)
        if doc is None:
            return None
        h = Holder(id=str(doc["id"]), user=str(doc["user"]), host=str(doc["host"]),
                   pid=int(doc["pid"]), since=float(doc["since"]),
                   heartbeat=float(doc["heartbeat"]), ttl=float(doc["ttl"]))
        return h if h.alive(self.clock()) else None

    def held(self) -> bool:
        """Whether this console holds a live lease."""
        h = self.holder()
        return h is not None and h.id == self.id

    def acquire(self, *, take: bool = False) -> Holder | None:
        """Take the lease when it is free, lapsed or ours (or, with ``take``, from another
        console). Returns the other live holder when the lease was not taken, else None."""
        now = self.clock()
        with self.db.transaction() as tx:
            table = tx.table(_FILE, _TABLE)
            doc = get_doc(table, _KEY)
            if doc is not None and doc["id"] != self.id and not take and \
                    now - float(doc["heartbeat"]) <= float(doc["ttl"]):
                return Holder(id=str(doc["id"]), user=str(doc["user"]), host=str(doc["host"]),
                              pid=int(doc["pid"]), since=float(doc["since"]),
                              heartbeat=float(doc["heartbeat"]), ttl=float(doc["ttl"]))
            new = self._doc(now)
            if doc is not None and doc["id"] == self.id:
                new["since"] = doc["since"]
            remove_doc(table, _KEY)
            table.insert(new_doc(new, _KEY))
        return None

    def heartbeat(self) -> bool:
        """Renew the lease; False when another console took it meanwhile (we now watch)."""
        now = self.clock()
        with self.db.transaction() as tx:
            table = tx.table(_FILE, _TABLE)
            doc = get_doc(table, _KEY)
            if doc is None or doc["id"] != self.id:
                return False
            table.update({"heartbeat": now}, doc_ids=[_KEY])  # type: ignore[list-item]
        return True

    def release(self) -> None:
        """Give the lease up (on exit)."""
        with self.db.transaction() as tx:
            table = tx.table(_FILE, _TABLE)
            doc = get_doc(table, _KEY)
            if doc is not None and doc["id"] == self.id:
                remove_doc(table, _KEY)
