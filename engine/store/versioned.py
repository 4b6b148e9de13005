"""Keyed, versioned entries with history and trash, on top of :class:`~engine.store.Database`.

A :class:`VersionedTable` named ``T`` keeps, inside the database folder:

* ``T.current/NN.json`` (NN = 00..31, chosen by a hash of the key) — the current entries, one
  TinyDB document per key (the key is the document id):
  ``{"version": int, "body": {...}, "blobs": {"<name>": {"sha256", "bytes"}},
  "written_by": "user@host", "written_at": "<UTC ISO 8601>", "restored_from": int | null}``;
* ``T.history/<sha1(key)[:20]>.json`` — every version of one key, the current one included
  (document id = the version; each row holds its ``key``), so the hot file stays small however
  often an entry is overwritten, and a table ``meta`` with the key's highest version and the
  versions up to which the trash was emptied (the file outlives an emptied trash);
* ``T.trash.json`` — deleted entries (integer ids), with ``deleted_by`` / ``deleted_at``;
* ``T.blobs/<sha256>.json`` — large values (skill payloads, demonstrations), immutable and
  content-addressed, written before the document that refers to them.

Versions of a key start at 1 and increase by one with every write, across deletes and emptied
trashes: re-creating a deleted key continues after its last version, so ``(key, version)`` is
unique for ever. The highest version given to a key (its *high-water mark*) is kept in two files
written by every write of the key: the ``T.versions`` table of its shard file and the ``meta``
table of its history file (plus every version row), so damaging any one file cannot lose it
and a recovery (:mod:`engine.store.repair`) never hands out a number twice. All writers hold
the database's lock, so the mark is read and raised atomically. A write
states the version it replaces (``expected_version``; None = the key must not exist yet) and a
mismatch raises :class:`~engine.errors.Conflict` naming who wrote the current version and when.
Order of a commit: blobs, then for a write the current entry before its history row (the shard
is the commit point; a process killed between the two leaves a history that lacks the current
version, which the next write of the key adds), for a delete the trash row before the current
entry (a killed delete leaves a trash row that duplicates the current entry, ignored on read).
So a history row newer than the current entry never comes from a crash: :mod:`engine.store.
repair` reads it as a rolled-back shard.
Spreading the current entries over :data:`N_SHARDS` files keeps every write small and lets a
reader re-parse only the shard another process replaced (TinyDB rewrites whole files).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any, cast

from tinydb.table import Document, Table

from engine.errors import Conflict, NotFound, StoreCorrupt, excerpt

from .database import Database, Transaction, get_doc, new_doc, remove_doc
from .records import (
    HISTORY_META_TABLE,
    HISTORY_TABLE,
    N_SHARDS,
    Record,
    current_file,
    history_file,
    record_from_doc,
    shard_file,
    versions_table,
)


class VersionedTable:
    """Versioned entries of one kind in a :class:`Database` (see the module docstring).

    Parameters
    ----------
    db : Database
        Database folder.
    name : str
        Table name (file stem), e.g. ``"skills"`` or ``"frames"``.
    stamp : callable
        Returns ``(user@host, UTC ISO 8601 time)`` for a write; injectable for tests.
    noun : str
        Word used in messages ("skill", "frame").
    """

    def __init__(self, db: Database, name: str, stamp: Callable[[], tuple[str, str]], *,
                 noun: str = "entry") -> None:
        self.db = db
        self.name = name
        self.noun = noun
        self._stamp = stamp

    # -- tables ---------------------------------------------------------------------------
    def _current(self, tx: Transaction, key: str) -> Table:
        return tx.table(current_file(self.name, key), self.name)

    def _all_current(self, tx: Transaction) -> list[tuple[str, Document]]:
        """``(key, document)`` of every current entry (all shards)."""
        out: list[tuple[str, Document]] = []
        for shard in range(N_SHARDS):
            table = tx.table(shard_file(self.name, shard), self.name)
            out.extend((str(d.doc_id), d) for d in table)
        return out

    def _history(self, tx: Transaction, key: str) -> Table:
        return tx.table(history_file(self.name, key), HISTORY_TABLE, keyed=False)

    def _history_meta(self, tx: Transaction, key: str) -> Table:
        return tx.table(history_file(self.name, key), HISTORY_META_TABLE)

    def _versions(self, tx: Transaction, key: str) -> Table:
        return tx.table(current_file(self.name, key), versions_table(self.name))

    def _trash(self, tx: Transaction) -> Table:
        return tx.table(f"{self.name}.trash", "trash", keyed=False)

    @property
    def blob_folder(self) -> str:
        """Blob folder of this table."""
        return f"{self.name}.blobs"

    # -- reads ----------------------------------------------------------------------------
    def find(self, tx: Transaction, key: str) -> Record | None:
        """Current record of ``key`` or None."""
        doc = get_doc(self._current(tx, key), key)
        return None if doc is None else record_from_doc(key, doc, current_file(self.name, key))

    def get(self, key: str, tx: Transaction | None = None) -> Record:
        """Current record of ``key``; :class:`NotFound` when there is none."""
        if tx is None:
            with self.db.snapshot() as snap:
                return self.get(key, snap)
        rec = self.find(tx, key)
        if rec is None:
            raise NotFound(self._not_found(tx, key))
        return rec

    def keys(self) -> list[str]:
        """Sorted keys of the current entries."""
        with self.db.snapshot() as tx:
            return sorted(key for shard in range(N_SHARDS)
                          for key in tx.keys(shard_file(self.name, shard), self.name))

    def records(self) -> list[Record]:
        """Current records, sorted by key."""
        with self.db.snapshot() as tx:
            out = [record_from_doc(key, d, current_file(self.name, key))
                   for key, d in self._all_current(tx)]
        return sorted(out, key=lambda r: r.key)

    def history(self, key: str) -> list[Record]:
        """Replaced versions of ``key``, oldest first (neither the current version nor, for a
        deleted key, the version in the trash is included)."""
        with self.db.snapshot() as tx:
            cur = self.find(tx, key)
            where = history_file(self.name, key)
            rows = [record_from_doc(key, d, where) for d in self._history(tx, key)]
            if cur is None:
                trashed = [int(d["version"]) for d in self._trash(tx) if d.get("key") == key]
                head = max(trashed, default=None)
            else:
                head = cur.version
            if not rows and cur is None:
                raise NotFound(self._not_found(tx, key))
        if head is not None:
            rows = [r for r in rows if r.version < head]
        return sorted(rows, key=lambda r: r.version)

    def trash(self) -> list[Record]:
        """Deleted records, most recently deleted last (a row that duplicates the current
        entry, left by a writer killed between two files, is not listed)."""
        with self.db.snapshot() as tx:
            rows = [(int(d.doc_id), d) for d in self._trash(tx)]
            out = []
            for _, d in sorted(rows, key=lambda r: r[0]):
                if "key" not in d:
                    raise StoreCorrupt(f"a row of {self.name}.trash.json has no key")
                rec = record_from_doc(str(d["key"]), d, f"{self.name}.trash.json")
                cur = self.find(tx, rec.key)
                if cur is None or cur.version != rec.version:
                    out.append(rec)
            return out

    def read_blob(self, rec: Record, name: str, tx: Transaction | None = None) -> Any:
        """Value of the blob ``name`` of a record (KeyError when the record has none)."""
        ref = rec.blobs[name]
        if tx is None:
            with self.db.snapshot() as snap:
                return snap.read_blob(self.blob_folder, ref)
        return tx.read_blob(self.blob_folder, ref)

    # -- writes ---------------------------------------------------------------------------
    def put(self, key: str, body: dict[str, Any], blobs: Mapping[str, Any] | None = None, *,
            expected_version: int | None = None, overwrite: bool = False,
            max_blob_bytes: int | None = None, restored_from: int | None = None,
            check: Callable[[Transaction], None] | None = None) -> Record:
        """Write a new version of ``key``.

        Parameters
        ----------
        key : str
            Entry key (validated by the caller).
        body : dict
            Inline metadata (JSON).
        blobs : mapping, optional
            Name -> large JSON value; stored as content-addressed blobs.
        expected_version : int or None
            Version being replaced; None means the key must not exist yet.
        overwrite : bool
            Replace whatever is current (ignores ``expected_version``).
        max_blob_bytes : int, optional
            Size limit of each encoded blob (ValueError when exceeded).
        restored_from : int, optional
            Recorded on the new version when it restores an old one.
        check : callable, optional
            Called with the open transaction before anything is staged (extra validation).

        Returns
        -------
        Record
            The stored version.

        Raises
        ------
        Conflict
            When the current version is not ``expected_version``.
        """
        with self.db.transaction() as tx:
            if check is not None:
                check(tx)
            cur = self.find(tx, key)
            if not overwrite:
                self._check_expected(tx, key, cur, expected_version)
            refs = {n: tx.write_blob(self.blob_folder, v, max_bytes=max_blob_bytes)
                    for n, v in (blobs or {}).items()}
            return self._write(tx, key, cur, body, refs, restored_from)

    def put_many(self, items: Sequence[tuple[str, dict[str, Any], Mapping[str, Any]]], *,
                 overwrite: bool = False, max_blob_bytes: int | None = None) -> list[Record]:
        """Write several new entries (``(key, body, blobs)``) in one transaction: all or none.

        Without ``overwrite`` every key must be new (:class:`Conflict` otherwise); with it,
        existing keys get a new version.
        """
        with self.db.transaction() as tx:
            out = []
            for key, body, blobs in items:
                cur = self.find(tx, key)
                if not overwrite:
                    self._check_expected(tx, key, cur, None)
                refs = {n: tx.write_blob(self.blob_folder, v, max_bytes=max_blob_bytes)
                        for n, v in blobs.items()}
                out.append(self._write(tx, key, cur, body, refs, None))
            return out

    def _write(self, tx: Transaction, key: str, cur: Record | None, body: dict[str, Any],
               refs: dict[str, dict[str, Any]], restored_from: int | None) -> Record:
        version = self._last_version(tx, key, cur) + 1
        by, at = self._stamp()
        rec = Record(key=key, version=version, body=body, blobs=refs, written_by=by,
                     written_at=at, restored_from=restored_from)
        if cur is not None and get_doc(self._history(tx, key), cur.version) is None:
            # A writer was killed between the shard and the history of the current version:
            # copy it into the history *before* the shard replaces it (its only copy).
            self._add_history(tx, key, cur)
            tx.write_through(history_file(self.name, key))
        # The shard (the commit point) first, then the history row: see the module docstring.
        current = self._current(tx, key)
        if cur is not None:
            remove_doc(current, key)
        current.insert(new_doc(rec.to_doc(), key))
        self._raise_mark(tx, key, version)
        self._add_history(tx, key, rec)
        return rec

    def _note_deleted(self, tx: Transaction, key: str, version: int | None) -> None:
        """Record in the history ``meta`` of ``key`` that ``version`` was deleted (None: it
        is current again). A delete writes it after the shard, an undelete before, so a shard
        that holds a version its history calls deleted was rolled back (never a crash)."""
        meta = self._history_meta(tx, key)
        old: dict[str, Any] = dict(get_doc(meta, "key") or {})
        if not old:
            return                       # a history of the first layout: nothing to note
        remove_doc(meta, "key")
        meta.insert(new_doc({**old, "deleted": version}, "key"))

    def _add_history(self, tx: Transaction, key: str, rec: Record) -> None:
        """Add ``rec`` to the history of ``key`` and raise the mark in its ``meta``."""
        self._history(tx, key).insert(new_doc({**rec.to_doc(), "key": key}, rec.version))
        meta = self._history_meta(tx, key)
        old: dict[str, Any] = dict(get_doc(meta, "key") or {})
        remove_doc(meta, "key")
        # From ``complete_from`` on the file holds every version (older rows of the first
        # layout may have gaps), which lets a check see a history that lost rows.
        meta.insert(new_doc({"key": key, "purged_through": 0, "complete_from": rec.version,
                             **old, "last": max(rec.version, int(old.get("last", 0))),
                             "deleted": None}, "key"))

    def _raise_mark(self, tx: Transaction, key: str, version: int,
                    purged: Mapping[str, Any] | None = None) -> None:
        """Record ``version`` as the highest given to ``key`` in its shard file (and, after
        emptying the trash, the purged versions: ``purged_through``, ``purged``)."""
        marks = self._versions(tx, key)
        doc: dict[str, Any] = dict(get_doc(marks, key) or {})
        if int(doc.get("last", 0)) < version or purged:
            remove_doc(marks, key)
            marks.insert(new_doc({**doc, **(purged or {}),
                                  "last": max(version, int(doc.get("last", 0)))}, key))

    def _last_version(self, tx: Transaction, key: str, cur: Record | None) -> int:
        """Highest version ever given to ``key`` (its high-water mark; 0 for a new key)."""
        versions = [0 if cur is None else cur.version]
        mark = get_doc(self._versions(tx, key), key)
        if mark is not None:
            versions.append(int(mark.get("last", 0)))
        meta = get_doc(self._history_meta(tx, key), "key")
        if meta is not None:
            versions.append(int(meta.get("last", 0)))
            versions.append(int(meta.get("purged_through", 0)))
        versions += [int(k) for k in tx.keys(history_file(self.name, key), HISTORY_TABLE)]
        if cur is None:
            versions += [int(d["version"]) for d in self._trash(tx) if d.get("key") == key]
        return max(versions)

    def _check_expected(self, tx: Transaction, key: str, cur: Record | None,
                        expected: int | None) -> None:
        if cur is None and expected is None:
            return
        if cur is not None and cur.version == expected:
            return
        if cur is None:
            raise Conflict(f"{self.noun} {excerpt(key)} was expected at version {expected} "
                           f"but does not exist{self._deleted_note(tx, key)}; reload and retry",
                           name=key, expected=expected)
        what = ("already exists" if expected is None
                else f"is at version {cur.version}, not {expected} as expected")
        hint = ("pass expected_version (or --overwrite) to replace it" if expected is None
                else "reload it and retry, or overwrite on purpose")
        raise Conflict(f"{self.noun} {excerpt(key)} {what} (version {cur.version} written by "
                       f"{cur.written_by or 'unknown'} at {cur.written_at or 'unknown time'}); "
                       f"{hint}", name=key, expected=expected, current=cur.version,
                       written_by=cur.written_by, written_at=cur.written_at)

    def restore(self, key: str, version: int) -> Record:
        """Make a copy of an old version the new current version (the current one goes to
        history); works for deleted keys too."""
        with self.db.transaction() as tx:
            cur = self.find(tx, key)
            if cur is not None and cur.version == version:
                raise Conflict(f"{self.noun} {excerpt(key)} version {version} is already the "
                               "current version; nothing to restore", name=key, expected=version,
                               current=version)
            doc = get_doc(self._history(tx, key), version)
            if doc is None:
                found = [int(d.doc_id) for d in self._history(tx, key)
                         if cur is None or int(d.doc_id) < cur.version]
                raise NotFound(f"{self.noun} {excerpt(key)} has no version {version} in its "
                               f"history (versions there: {sorted(found) or 'none'})")
            old = record_from_doc(key, doc, history_file(self.name, key))
            return self._write(tx, key, cur, old.body, old.blobs, version)

    def delete(self, key: str, *, expected_version: int | None = None) -> Record:
        """Move the current entry to the trash; returns the deleted record."""
        with self.db.transaction() as tx:
            cur = self.find(tx, key)
            if cur is None:
                raise NotFound(self._not_found(tx, key))
            if expected_version is not None:
                self._check_expected(tx, key, cur, expected_version)
            by, at = self._stamp()
            self._trash(tx).insert({**cur.to_doc(), "key": key, "deleted_by": by,
                                    "deleted_at": at})
            remove_doc(self._current(tx, key), key)
            self._note_deleted(tx, key, cur.version)
            return replace(cur, deleted_by=by, deleted_at=at)

    def rename(self, old: str, new: str, *, expected_version: int | None = None) -> Record:
        """Give the current entry ``old`` the key ``new`` (which must not exist) in one
        transaction: ``new`` gets a new version with the same body and blobs, and ``old``
        goes to the trash (so the rename can be undone with undelete)."""
        with self.db.transaction() as tx:
            cur = self.find(tx, old)
            if cur is None:
                raise NotFound(self._not_found(tx, old))
            if expected_version is not None:
                self._check_expected(tx, old, cur, expected_version)
            self._check_expected(tx, new, self.find(tx, new), None)
            body = {**cur.body, "renamed_from": {"key": old, "version": cur.version}}
            rec = self._write(tx, new, None, body, cur.blobs, None)
            by, at = self._stamp()
            self._trash(tx).insert({**cur.to_doc(), "key": old, "deleted_by": by,
                                    "deleted_at": at, "renamed_to": new})
            remove_doc(self._current(tx, old), old)
            self._note_deleted(tx, old, cur.version)
            return rec

    def undelete(self, key: str) -> Record:
        """Bring back the most recently deleted version of ``key``."""
        with self.db.transaction() as tx:
            trash = self._trash(tx)
            rows = sorted((int(d.doc_id), d) for d in trash if d.get("key") == key)
            if not rows:
                raise NotFound(f"{self.noun} {excerpt(key)} is not in the trash")
            cur = self.find(tx, key)
            if cur is not None:
                raise Conflict(f"cannot undelete {self.noun} {excerpt(key)}: a current version "
                               f"{cur.version} exists (written by {cur.written_by} at "
                               f"{cur.written_at}); delete or rename it first",
                               name=key, current=cur.version, written_by=cur.written_by,
                               written_at=cur.written_at)
            doc_id, doc = rows[-1]
            rec = record_from_doc(key, doc, f"{self.name}.trash.json")
            restored = Record(key=key, version=rec.version, body=rec.body, blobs=rec.blobs,
                              written_by=rec.written_by, written_at=rec.written_at,
                              restored_from=rec.restored_from)
            self._note_deleted(tx, key, None)
            self._current(tx, key).insert(new_doc(restored.to_doc(), key))
            self._raise_mark(tx, key, rec.version)
            remove_doc(trash, doc_id)
            return restored

    def empty_trash(self) -> int:
        """Delete the trash for good (with the history of keys that no longer exist, and the
        deleted versions of keys that were created again) and the blobs nothing refers to any
        more. Returns the number of trash rows removed.

        The history file of every key stays, with its high-water mark and the versions that
        were purged (``meta``), so a re-created key continues after its last version and a
        recovery never brings a purged version back."""
        with self.db.transaction() as tx:
            trash = self._trash(tx)
            rows = list(trash)
            current = dict(self._all_current(tx))
            live = set(current)
            for key in sorted({str(d.get("key")) for d in rows}):
                cur = self.find(tx, key) if key in live else None
                gone = {int(d["version"]) for d in rows if d.get("key") == key} - \
                    ({cur.version} if cur is not None else set())
                last = self._last_version(tx, key, cur)
                hist = self._history(tx, key)
                meta = self._history_meta(tx, key)
                old = dict(get_doc(meta, "key") or {})
                if cur is None:
                    hist.truncate()
                    old["purged_through"] = last
                else:
                    hist.remove(doc_ids=[cast(Any, v) for v in gone
                                         if get_doc(hist, v) is not None])
                    old["purged"] = sorted(set(old.get("purged", [])) | gone)
                # The purge is recorded in both files that hold the mark.
                self._raise_mark(tx, key, last, {
                    "purged_through": int(old.get("purged_through", 0)),
                    **({"purged": old["purged"]} if "purged" in old else {})})
                remove_doc(meta, "key")
                meta.insert(new_doc({"purged_through": 0, **old, "key": key, "last": last},
                                    "key"))
            if rows:
                trash.truncate()
            used = {ref["sha256"] for d in current.values() for ref in d["blobs"].values()}
            for key in live:
                for d in self._history(tx, key):
                    used.update(ref["sha256"] for ref in d["blobs"].values())
            folder = self.db.root / self.blob_folder

            def collect_garbage() -> None:
                for path in folder.glob("*.json") if folder.exists() else []:
                    if path.stem not in used:
                        path.unlink()

            tx.after_commit(collect_garbage)
        return len(rows)

    # -- messages -------------------------------------------------------------------------
    def _deleted_note(self, tx: Transaction, key: str) -> str:
        rows = [d for d in self._trash(tx) if d.get("key") == key]
        if not rows:
            return ""
        last = rows[-1]
        return (f" (deleted by {last.get('deleted_by', 'unknown')} at "
                f"{last.get('deleted_at', 'unknown time')})")

    def _not_found(self, tx: Transaction, key: str) -> str:
        note = self._deleted_note(tx, key)
        if note:
            return f"{self.noun} {excerpt(key)} is in the trash{note}; undelete it to bring it back"
        return f"no {self.noun} named {excerpt(key)}"
