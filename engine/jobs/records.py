"""How jobs are laid out in the store, and the helpers that read and write their records.

Every job lives in the workspace's :class:`~engine.store.Database`:

* ``jobs/index`` (keyed table ``jobs``): one small document per job (:mod:`engine.jobs.model`
  lists its fields; :func:`new_job_doc` builds it);
* ``jobs/<id>`` (:func:`job_file`): integer-id tables ``progress`` (the records, the oldest
  dropped beyond a bound, :func:`append_progress`) and ``events`` (:func:`add_event`);
* blobs ``job_params/`` and ``job_results/``: parameters and results (content-addressed JSON).

The helpers here take an open :class:`~engine.store.Transaction` (or one of its tables) and
trust their input: validation and the life-cycle rules are in :mod:`engine.jobs.queue` and
:mod:`engine.jobs.leases`.
"""

from __future__ import annotations

import getpass
import os
import secrets
import socket
from collections.abc import Mapping
from datetime import UTC, datetime
from typing import Any

from tinydb.table import Table

from engine.errors import NotFound
from engine.store import Transaction, get_doc, new_doc, remove_doc

INDEX_FILE = "jobs/index"
INDEX_TABLE = "jobs"
PARAMS_FOLDER = "job_params"
RESULTS_FOLDER = "job_results"


def job_file(job_id: str) -> str:
    """Table file of the job's ``progress`` and ``events`` tables."""
    return f"jobs/{job_id}"


def default_user() -> str:
    """``user@host`` of this process (who submitted or which worker)."""
    try:
        user = getpass.getuser()
    except (KeyError, OSError):
        user = str(os.getuid()) if hasattr(os, "getuid") else "unknown"
    return f"{user}@{socket.gethostname()}"


def new_job_id(now: float) -> str:
    """Sortable unique id: ``j<UTC yyyymmdd-HHMMSS>-<6 hex>``."""
    stamp = datetime.fromtimestamp(now, tz=UTC).strftime("%Y%m%d-%H%M%S")
    return f"j{stamp}-{secrets.token_hex(3)}"


def new_job_doc(job_id: str, kind: str, *, label: str, now: float, submitted_by: str,
                params_ref: dict[str, Any], max_attempts: int) -> dict[str, Any]:
    """Document of a freshly submitted (``queued``, never picked) job.

    Parameters
    ----------
    job_id : str
        Unique id (:func:`new_job_id`).
    kind : str
        Name of the job kind the worker runs it with.
    label : str
        Free text shown by ``cell jobs ls``.
    now : float
        Submission time (POSIX s).
    submitted_by : str
        ``user@host`` of the submitter.
    params_ref : dict
        Blob reference (``{"sha256", "bytes"}``) of the parameters in ``job_params/``.
    max_attempts : int
        Attempts that may be lost to expired leases before the job fails.
    """
    return {
        "id": job_id, "kind": kind, "label": label, "state": "queued",
        "submitted_at": now, "submitted_by": submitted_by,
        "params": params_ref, "attempt": 0, "max_attempts": max_attempts,
        "lease_owner": None, "lease_expires": None, "started_at": None,
        "finished_at": None, "cancel_requested": False, "progress": None,
        "error": None, "result": None, "summary": None, "attempts": [],
    }


def index(tx: Transaction) -> Table:
    """The keyed ``jobs`` table of ``jobs/index`` in transaction ``tx``."""
    return tx.table(INDEX_FILE, INDEX_TABLE)


def require(jobs: Table, job_id: str) -> dict[str, Any]:
    """A copy of the document of ``job_id`` (a full id).

    Raises
    ------
    NotFound
        When there is no such job.
    """
    doc = get_doc(jobs, job_id)
    if doc is None:
        raise NotFound(f"no job {job_id!r}; `cell jobs ls` lists the jobs")
    return dict(doc)


def put(jobs: Table, doc: dict[str, Any]) -> None:
    """Replace the stored document of ``doc["id"]`` with ``doc``."""
    remove_doc(jobs, doc["id"])
    jobs.insert(new_doc(doc, doc["id"]))


def add_event(tx: Transaction, job_id: str, now: float, event: str, **info: Any) -> None:
    """Append a life-cycle event ``{"t": now, "event": event, **info}`` to the job's log."""
    tx.table(job_file(job_id), "events", keyed=False).insert({"t": now, "event": event, **info})


def append_progress(tx: Transaction, job_id: str, record: Mapping[str, Any],
                    max_records: int) -> None:
    """Append a progress record to the job's history, dropping the oldest beyond
    ``max_records``."""
    history = tx.table(job_file(job_id), "progress", keyed=False)
    history.insert(dict(record))
    if len(history) > max_records:
        history.remove(doc_ids=[min(r.doc_id for r in history.all())])


def read_table(tx: Transaction, job_id: str, name: str) -> list[dict[str, Any]]:
    """Rows of the job's integer-id table ``name`` (``"progress"`` or ``"events"``), in
    insertion order."""
    return [dict(r) for r in tx.table(job_file(job_id), name, keyed=False).all()]
