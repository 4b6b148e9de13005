"""A folder of TinyDB files guarded by one cross-process lock.

A :class:`Database` is a folder. Each *table file* ``<folder>/<file>.json`` is a TinyDB database
(one or more TinyDB tables) stored through :class:`AtomicJSONStorage`; large immutable values
live in content-addressed *blobs* (``<blob folder>/<sha256>.json``) so table files stay small and
fast to rewrite. All access goes through a :class:`Transaction`:

* ``with db.transaction() as tx:`` takes the folder's lock (``<folder>/store.lock``, a
  ``filelock.FileLock``; timeout -> :class:`~engine.errors.StoreBusy`), reads every file fresh
  (through the exact parse cache), buffers every write in memory and, when the block ends without
  an exception, commits: blobs first, then table files in the order of their *last* write in
  the transaction (so a file written again at the end of an operation, such as the index of
  current entries, goes last), each with :func:`~engine.store.files.atomic_write`. An exception
  discards the buffered writes (and the parse cache, in case a document was edited in place).
* ``with db.snapshot() as tx:`` reads without the lock (files are replaced atomically, so a
  reader never sees a torn file); writing in a snapshot raises :class:`RuntimeError`.
* Every committed transaction that wrote something bumps the folder's *change stamp*
  (:meth:`Database.change_stamp`, a counter in ``<folder>/store.stamp``): one small read tells
  a watcher (the cell server, which publishes store changes to its subscribers) whether
  anything changed, in any process.

Inside a transaction ``tx.table(file, name)`` returns a TinyDB :class:`~tinydb.table.Table`
(``cache_size=0``, no stale query cache). Keyed tables (``keyed=True``, the default) use the
string key as TinyDB document id: ``table.get(doc_id=key)`` is a dict look-up and
``table.insert(Document(doc, doc_id=key))`` adds a document (helpers :func:`get_doc`,
:func:`new_doc`, :func:`remove_doc`). Prefer ``remove`` + ``insert`` to ``Table.update``, which
edits the parsed documents in place. Integer-id tables (``keyed=False``) behave like plain
TinyDB tables.

This is the generic API later issues use for component frames (a
:class:`~engine.store.versioned.VersionedTable`), jobs (a keyed table ``jobs``) and run
journals (one integer-id table file per run, e.g. ``journal/<run id>``, so appends stay cheap).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, cast

from filelock import FileLock, Timeout
from tinydb import TinyDB
from tinydb.storages import Storage
from tinydb.table import Document, Table

from engine.errors import StoreBusy, StoreCorrupt

from .files import (
    TMP_PREFIX,
    JsonFileCache,
    TableData,
    atomic_write,
    backup_path,
    encode_tables,
    fsync_dir,
    remove_orphans,
)

#: Name of the lock file inside the database folder.
LOCK_NAME = "store.lock"
#: Name of the change-stamp file inside the database folder.
STAMP_NAME = "store.stamp"
_FILE_RE = re.compile(r"^[A-Za-z0-9_.-]+(/[A-Za-z0-9_.-]+)*$")
_SHA_RE = re.compile(r"^[0-9a-f]{64}$")


class KeyedTable(Table):
    """A TinyDB table whose document ids are strings (the entry's key, e.g. a skill name)."""

    document_id_class = str  # type: ignore[assignment]


def get_doc(table: Table, doc_id: str | int) -> Document | None:
    """Document ``doc_id`` of a table (string ids for keyed tables), or None."""
    return table.get(doc_id=cast(Any, doc_id))


def new_doc(doc: Mapping[str, Any], doc_id: str | int) -> Document:
    """A TinyDB document with an explicit id, for ``Table.insert``."""
    return Document(doc, doc_id=cast(Any, doc_id))


def remove_doc(table: Table, doc_id: str | int) -> None:
    """Remove document ``doc_id`` if present."""
    table.remove(doc_ids=[cast(Any, doc_id)])


class _KeyedTinyDB(TinyDB):
    table_class = KeyedTable


class AtomicJSONStorage(Storage):
    """TinyDB storage of one table file inside a :class:`Transaction`.

    ``read`` returns the transaction's pending data or the (cached, exact) content on disk;
    ``write`` stages the data in the transaction, which writes it atomically on commit.
    """

    def __init__(self, tx: Transaction, path: Path) -> None:
        self._tx = tx
        self._path = path

    def read(self) -> dict[str, dict[str, Any]] | None:
        data = self._tx._read_tables(self._path)
        return None if data is None else dict(data)

    def write(self, data: dict[str, dict[str, Any]]) -> None:
        self._tx._stage_tables(self._path, data)

    def close(self) -> None:
        pass


def encode_blob(value: Any) -> bytes:
    """Canonical JSON bytes of a blob value (compact, no NaN)."""
    return json.dumps(value, separators=(",", ":"), ensure_ascii=False,
                      allow_nan=False).encode("utf-8")


def blob_intact(path: Path, sha: str) -> bool:
    """Whether the blob file ``path`` exists and its content has the SHA-256 ``sha``."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest() == sha
    except FileNotFoundError:
        return False


class Transaction:
    """One unit of work on a :class:`Database` (see the module docstring)."""

    def __init__(self, db: Database, *, writable: bool) -> None:
        self._db = db
        self._writable = writable
        self._tables: dict[Path, TableData] = {}
        self._blobs: dict[Path, bytes] = {}
        self._deletes: list[Path] = []
        self._no_backup: set[Path] = set()
        self._after: list[Callable[[], None]] = []

    @property
    def writable(self) -> bool:
        """True inside :meth:`Database.transaction` (lock held)."""
        return self._writable

    def table(self, file: str, name: str, *, keyed: bool = True) -> Table:
        """TinyDB table ``name`` of the table file ``<folder>/<file>.json``.

        Parameters
        ----------
        file : str
            Relative file name without ``.json``; letters, digits, ``_ . -`` and ``/``.
        name : str
            TinyDB table inside the file.
        keyed : bool
            String document ids (:class:`KeyedTable`) or TinyDB's integer ids.
        """
        path = self._db.file_path(file)
        storage = AtomicJSONStorage(self, path)
        db_class = _KeyedTinyDB if keyed else TinyDB
        db = db_class(storage=lambda: storage)
        return db.table(name, cache_size=0)

    def keys(self, file: str, name: str) -> list[str]:
        """Document ids of TinyDB table ``name`` in ``file``, without building documents."""
        data = self._read_tables(self._db.file_path(file))
        return [] if data is None else list(data.get(name, {}))

    def file_exists(self, file: str) -> bool:
        """Whether the table file exists (on disk or staged in this transaction)."""
        path = self._db.file_path(file)
        return path in self._tables or path.exists()

    def write_blob(self, folder: str, value: Any, *, max_bytes: int | None = None
                   ) -> dict[str, Any]:
        """Stage an immutable JSON value; returns its reference ``{"sha256": .., "bytes": ..}``."""
        self._require_writable()
        data = encode_blob(value)
        if max_bytes is not None and len(data) > max_bytes:
            raise ValueError(f"{len(data)} bytes > {max_bytes}")
        sha = hashlib.sha256(data).hexdigest()
        path = self._db.blob_path(folder, sha)
        if not blob_intact(path, sha):   # missing, or damaged: the same content repairs it
            self._blobs[path] = data
        return {"sha256": sha, "bytes": len(data)}

    def read_blob(self, folder: str, ref: dict[str, Any]) -> Any:
        """Value of a blob reference; the content is checked against its hash."""
        sha = ref.get("sha256") if isinstance(ref, dict) else None
        if not isinstance(sha, str) or not _SHA_RE.match(sha):
            raise StoreCorrupt(f"bad blob reference {ref!r} in {self._db.root}")
        path = self._db.blob_path(folder, sha)
        raw = self._blobs.get(path)
        if raw is None:
            try:
                raw = path.read_bytes()
            except FileNotFoundError:
                raise StoreCorrupt(f"blob {path} is missing; the entry that refers to it "
                                   "cannot be read; writing the same content again repairs "
                                   "it, or restore another version (`cell skills history "
                                   "NAME`)") from None
            if hashlib.sha256(raw).hexdigest() != sha:
                raise StoreCorrupt(f"blob {path} is damaged (its hash does not match); "
                                   "writing the same content again repairs it, or restore "
                                   "another version (`cell skills history NAME`)")
        return json.loads(raw)

    def replace_tables(self, path: Path, tables: TableData) -> None:
        """Stage the whole content of the table file ``path`` (inside the database folder)
        without keeping the file it replaces as the last good copy: a repair writes over a
        damaged file and keeps the backup it has (:mod:`engine.store.repair`)."""
        self._require_writable()
        path.relative_to(self._db.root)
        self._stage_tables(path, tables)
        self._no_backup.add(path)

    def write_through(self, file: str) -> None:
        """Commit what is staged for the table file ``file`` now, before the rest of the
        transaction (which stays staged). Only for writes that are right whether or not the
        rest commits, such as copying a version that is already committed into a second file.
        """
        self._require_writable()
        path = self._db.file_path(file)
        tables = self._tables.pop(path, None)
        if tables is None:
            return
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(path, encode_tables(tables))
        self._db._cache.remember(path, tables)
        self._db._bump_stamp()

    def delete_file(self, file: str) -> None:
        """Remove a table file and its backup at commit (used when emptying a trash)."""
        self._require_writable()
        self._deletes.append(self._db.file_path(file))

    def after_commit(self, action: Callable[[], None]) -> None:
        """Run ``action`` after a successful commit, still holding the lock."""
        self._require_writable()
        self._after.append(action)

    # -- used by AtomicJSONStorage --------------------------------------------------------
    def _read_tables(self, path: Path) -> TableData | None:
        if path in self._tables:
            return self._tables[path]
        data = self._db._cache.load(path)
        if data is None and backup_path(path).exists():
            raise StoreCorrupt(f"store file {path} is missing but its last good copy "
                               f"{backup_path(path).name} exists; nothing was changed; run "
                               "`cell skills store recover` to restore it")
        return data

    def _stage_tables(self, path: Path, data: TableData) -> None:
        self._require_writable()
        self._db._cache.forget(path)
        self._tables.pop(path, None)
        self._tables[path] = data

    def _require_writable(self) -> None:
        if not self._writable:
            raise RuntimeError("write inside a read-only snapshot; use Database.transaction()")

    def _commit(self) -> None:
        folders: set[Path] = set()
        for path, data in self._blobs.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(path, data, backup=False, sync_dir=False)
            folders.add(path.parent)
        for folder in folders:
            fsync_dir(folder)
        for path, tables in self._tables.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(path, encode_tables(tables), backup=path not in self._no_backup)
            self._db._cache.remember(path, tables)
        for path in self._deletes:
            for p in (path, backup_path(path)):
                if p.exists():
                    p.unlink()
            self._db._cache.forget(path)
        if self._tables or self._blobs or self._deletes:
            self._db._bump_stamp()
        for action in self._after:
            action()


class Database:
    """A folder of crash-safe TinyDB table files and blobs with one cross-process lock.

    Parameters
    ----------
    root : Path
        Folder of the database; created on the first write.
    lock_timeout : float
        Seconds to wait for the lock before :class:`~engine.errors.StoreBusy`.
    """

    def __init__(self, root: str | os.PathLike[str], *, lock_timeout: float = 10.0) -> None:
        self.root = Path(root).expanduser().absolute()
        self.lock_timeout = lock_timeout
        self._cache = JsonFileCache()
        self._cleaned: set[Path] = set()
        self._stamp_path = self.root / STAMP_NAME

    def file_path(self, file: str) -> Path:
        """Path of the table file ``file`` (relative name without ``.json``)."""
        if not _FILE_RE.match(file) or ".." in file.split("/"):
            raise ValueError(f"bad table file name {file!r}")
        return self.root / f"{file}.json"

    def blob_path(self, folder: str, sha: str) -> Path:
        """Path of the blob with hash ``sha`` in the blob folder ``folder``."""
        if not _FILE_RE.match(folder):
            raise ValueError(f"bad blob folder name {folder!r}")
        return self.root / folder / f"{sha}.json"

    @contextmanager
    def transaction(self) -> Iterator[Transaction]:
        """Exclusive read-modify-write transaction (see the module docstring)."""
        self.root.mkdir(parents=True, exist_ok=True)
        lock = FileLock(str(self.root / LOCK_NAME), timeout=self.lock_timeout)
        try:
            lock.acquire()
        except Timeout:
            raise StoreBusy(f"the store {self.root} is busy: another process held its lock "
                            f"for {self.lock_timeout:g} s; retry, or find the process that "
                            f"holds {self.root / LOCK_NAME}") from None
        try:
            self._clean_once()
            tx = Transaction(self, writable=True)
            try:
                yield tx
                tx._commit()
            except BaseException:
                self._cache = JsonFileCache()
                raise
        finally:
            lock.release()

    def change_stamp(self) -> int:
        """A number that grows whenever a transaction that wrote something commits (in any
        process); 0 before the first. One small read, no lock: cheap to poll."""
        try:
            return int(self._stamp_path.read_bytes() or b"0")
        except (FileNotFoundError, ValueError):
            return 0

    def _bump_stamp(self) -> None:
        """Advance the change stamp (under the lock, after a commit). Replaced atomically but
        not synced: a crash may lose a bump, never a write."""
        data = str(self.change_stamp() + 1).encode()
        fd, tmp = tempfile.mkstemp(dir=self.root, prefix=TMP_PREFIX, suffix=".stamp")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, self._stamp_path)
        except BaseException:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
            raise

    @contextmanager
    def snapshot(self) -> Iterator[Transaction]:
        """Read-only access without the lock."""
        yield Transaction(self, writable=False)

    def _clean_once(self) -> None:
        for folder in [self.root, *(p for p in self.root.iterdir() if p.is_dir())]:
            if folder not in self._cleaned:
                remove_orphans(folder)
                self._cleaned.add(folder)

    def table_files(self) -> list[Path]:
        """Every table file of the database (recursively), sorted."""
        if not self.root.exists():
            return []
        return sorted(p for p in self.root.rglob("*.json")
                      if not p.name.startswith(".") and not _SHA_RE.match(p.stem))
