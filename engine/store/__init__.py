"""Crash-safe, multi-process-safe storage of the cell's data (TinyDB files in the workspace).

Layers, bottom up:

* :mod:`engine.store.files` — atomic, durable file replacement with a last-good ``.bak`` copy
  and an exact parse cache;
* :mod:`engine.store.database` — :class:`Database`: a folder of TinyDB table files and
  content-addressed blobs, one cross-process lock, transactions (the generic API for jobs, run
  journals and anything else a later issue stores);
* :mod:`engine.store.versioned` — :class:`VersionedTable`: keyed entries with versions,
  optimistic concurrency, history, restore and trash (skills; calibrated component frames);
  :mod:`engine.store.records` — its :class:`Record` values and file layout;
* :mod:`engine.store.skills` — :class:`SkillStore`; :mod:`engine.store.entries` —
  :class:`Skill`, :class:`SkillInfo`, name rules and the export format;
* :mod:`engine.store.kinds` — payload schemas of the skill kinds and the codec to ``skills``;
* :mod:`engine.store.repair` — :func:`check_store` and :func:`recover_store` (``cell skills
  store check|recover``): every problem of the folder, and a rebuild from everything that
  survives (no acknowledged write dropped, no version number reused);
  :mod:`engine.store.salvage` — the complete documents of a damaged file.

Example of another versioned table (calibrated component frames) on the same database::

    from engine.provenance import write_stamp
    frames = VersionedTable(store.db, "frames", write_stamp, noun="frame")
    frames.put("hexapod_1", {"pose": [0.1, 0, 0, 1, 0, 0, 0], "parent": "table"})
    frames.get("hexapod_1").body["pose"]

of a plain keyed table (jobs), read-modify-write under the lock::

    with store.db.transaction() as tx:
        jobs = tx.table("jobs", "jobs")
        if get_doc(jobs, "job-42") is None:
            jobs.insert(new_doc({"state": "queued"}, "job-42"))

and of a run journal (one integer-id table file per run, appended to)::

    with store.db.transaction() as tx:
        tx.table("journal/run-0001", "events", keyed=False).insert({"t": 0.5, "event": "start"})
"""

from __future__ import annotations

from .database import (
    AtomicJSONStorage,
    Database,
    KeyedTable,
    Transaction,
    get_doc,
    new_doc,
    remove_doc,
)
from .entries import (
    MAX_NAME_LENGTH,
    Skill,
    SkillInfo,
    canonical_name,
    check_name,
    export_document,
    skills_from_export,
)
from .kinds import KINDS, MAX_PAYLOAD_BYTES, Kind, check_payload, object_from_payload
from .repair import Problem, Recovery, check_store, recover_store
from .skills import SkillStore
from .versioned import Record, VersionedTable

__all__ = ["AtomicJSONStorage", "Database", "KINDS", "Kind", "KeyedTable", "MAX_NAME_LENGTH",
           "MAX_PAYLOAD_BYTES", "Problem", "Record", "Recovery", "Skill", "SkillInfo",
           "SkillStore", "Transaction", "VersionedTable", "canonical_name", "check_name",
           "check_payload", "check_store", "export_document", "get_doc", "new_doc",
           "object_from_payload", "recover_store", "remove_doc", "skills_from_export"]
