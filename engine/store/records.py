"""Stored versions as values (:class:`Record`) and the file layout of a versioned table.

See :mod:`engine.store.versioned` for the layout: current entries spread over
:data:`N_SHARDS` files by a hash of the key, one history file per key.
"""

from __future__ import annotations

import copy
import hashlib
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from engine.errors import StoreCorrupt

_DOC_KEYS = {"version", "body", "blobs", "written_by", "written_at"}
_SHA_RE = re.compile(r"^[0-9a-f]{64}$")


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


def layout_problem(doc: Mapping[str, Any]) -> str | None:
    """What is wrong with the layout of a stored version document, or None when it is fine."""
    missing = sorted(_DOC_KEYS - doc.keys())
    if missing:
        return f"missing {missing}"
    version = doc["version"]
    if not isinstance(version, int) or isinstance(version, bool) or version < 1:
        return f"version {version!r} is not a whole number >= 1"
    if not isinstance(doc["body"], dict):
        return f"body is a {type(doc['body']).__name__}, expected an object"
    blobs = doc["blobs"]
    if not isinstance(blobs, dict) or not all(
            isinstance(r, dict) and isinstance(r.get("sha256"), str)
            and _SHA_RE.match(r["sha256"]) for r in blobs.values()):
        return "blobs is not an object of {sha256, bytes} references"
    return None


def record_from_doc(key: str, doc: Mapping[str, Any], where: str) -> Record:
    """The :class:`Record` of a stored document; :class:`StoreCorrupt` when its layout is
    wrong."""
    problem = layout_problem(doc)
    if problem is not None:
        raise StoreCorrupt(f"entry {key!r} in {where} does not have the expected layout "
                           f"({problem}); run `cell skills store check` to see every damaged "
                           "file, then `cell skills store recover`")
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
    return f"{table}.history/{history_stem(key)}"


def history_stem(key: str) -> str:
    """File stem of the history file of ``key`` (the first 20 hex digits of its SHA-1)."""
    return hashlib.sha1(key.encode("utf-8")).hexdigest()[:20]


def versions_table(table: str) -> str:
    """TinyDB table, inside each shard file, of the highest version ever given to each key of
    the shard (``{"last": int}`` by key; never removed, so a version number is never reused)."""
    return f"{table}.versions"


#: TinyDB table of a history file with its rows (document id = version; each row also holds
#: its ``key``).
HISTORY_TABLE = "history"
#: TinyDB table of a history file with one document ``"key"``: ``{"key": str, "last": int,
#: "purged_through": int}`` -- the key, its highest version and the versions up to which the
#: trash was emptied (those rows are gone for good and never come back in a recovery).
HISTORY_META_TABLE = "meta"
