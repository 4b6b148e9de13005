"""Stored versions as values (:class:`Record`) and the file layout of a versioned table.

See :mod:`engine.store.versioned` for the layout: current entries spread over
:data:`N_SHARDS` files by a hash of the key, one history file per key.
"""

from __future__ import annotations

import copy
import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from engine.errors import StoreCorrupt

_DOC_KEYS = {"version", "body", "blobs", "written_by", "written_at"}


@dataclass(frozen=True)
class Record:
    """One version of an entry.

    Attributes
    ----------
    key : str
        Unique key (e.g. the skill name).
    version : int
        1, 2, ... for stored entries.
    body : dict
        Small JSON metadata stored inline.
    blobs : dict
        Name -> blob reference ``{"sha256", "bytes"}`` of the large values.
    written_by, written_at : str
        ``user@host`` and UTC ISO 8601 time of the write that created this version.
    restored_from : int or None
        Version this one was restored from, if any.
    deleted_by, deleted_at : str
        Set for trash rows only.
    """

    key: str
    version: int
    body: dict[str, Any]
    blobs: dict[str, dict[str, Any]] = field(default_factory=dict)
    written_by: str = ""
    written_at: str = ""
    restored_from: int | None = None
    deleted_by: str = ""
    deleted_at: str = ""

    def to_doc(self) -> dict[str, Any]:
        """Stored document of this record (without the key, which is the document id)."""
        return {"version": self.version, "body": self.body, "blobs": self.blobs,
                "written_by": self.written_by, "written_at": self.written_at,
                "restored_from": self.restored_from}


def record_from_doc(key: str, doc: Mapping[str, Any], where: str) -> Record:
    if not doc.keys() >= _DOC_KEYS or not isinstance(doc["version"], int) \
            or not isinstance(doc["body"], dict) or not isinstance(doc["blobs"], dict):
        missing = sorted(_DOC_KEYS - doc.keys())
        raise StoreCorrupt(f"entry {key!r} in {where} does not have the expected layout "
                           f"(missing {missing or 'nothing'}, or wrong types); run "
                           "`cell skills store recover` or fix the file by hand")
    return Record(key=key, version=doc["version"], body=copy.deepcopy(doc["body"]),
                  blobs=copy.deepcopy(doc["blobs"]), written_by=str(doc["written_by"]),
                  written_at=str(doc["written_at"]), restored_from=doc.get("restored_from"),
                  deleted_by=str(doc.get("deleted_by", "")),
                  deleted_at=str(doc.get("deleted_at", "")))


#: Number of files the current entries of a table are spread over (by a hash of the key), so
#: that a write rewrites a small file and a reader re-parses only the file that changed.
#: Part of the file format: changing it would hide existing entries.
N_SHARDS = 32


def shard_of(key: str) -> int:
    """Shard (0 .. N_SHARDS - 1) holding the current entry of ``key``."""
    return int(hashlib.sha1(key.encode("utf-8")).hexdigest()[:8], 16) % N_SHARDS


def shard_file(table: str, shard: int) -> str:
    """Table-file name of one shard of current entries."""
    return f"{table}.current/{shard:02d}"


def current_file(table: str, key: str) -> str:
    """Table-file name holding the current entry of ``key``."""
    return shard_file(table, shard_of(key))


def history_file(table: str, key: str) -> str:
    """Table-file name holding the history of ``key``."""
    return f"{table}.history/{hashlib.sha1(key.encode('utf-8')).hexdigest()[:20]}"
