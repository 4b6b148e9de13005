"""Crash-safe JSON files: atomic replacement, a last-good backup and a parse cache.

Every file the store writes goes through :func:`atomic_write`: the bytes are written to a
temporary file in the same folder, flushed and ``fsync``-ed, the current file is hard-linked to
``<name>.bak`` (the last good copy), the temporary file atomically replaces the current one
(``os.replace``) and the folder is ``fsync``-ed so the rename survives a power loss. A reader
therefore sees either the old or the new file, never a torn one, and a process killed at any
moment leaves at worst an orphan ``.tmp-*`` file, which the next writer deletes.

Table files are JSON objects whose first two keys are a random write id and the file format
version: ``{"_write_id": "<32 hex>", "_format": 1, "<table>": {"<doc id>": {...}}, ...}``.
The write id makes the parse cache (:class:`JsonFileCache`) exact: a cached parse is reused only
when inode, size, modification time *and* the write id at the head of the file are unchanged,
so a reader never serves a stale copy of a file another process replaced.
"""

from __future__ import annotations

import contextlib
import gc
import json
import os
import secrets
from pathlib import Path
from typing import Any

from engine.errors import StoreCorrupt

#: Layout version of table files written by this module.
FORMAT_VERSION = 1
#: Prefix of temporary files; orphans are removed by :func:`remove_orphans`.
TMP_PREFIX = ".tmp-"
#: Permissions asked for written files; the user's umask takes its bits away (umask 002 and a
#: group-owned, setgid workspace: the operators of the group share the store).
FILE_MODE = 0o666
#: Suffix of the last-good copy kept next to every table file.
BACKUP_SUFFIX = ".bak"
_HEAD_BYTES = 64
_RECOVER_HINT = "run `cell skills store recover` to rebuild it from what survives"

TableData = dict[str, dict[str, Any]]


def backup_path(path: Path) -> Path:
    """Path of the last-good copy of ``path`` (``<name>.bak`` in the same folder)."""
    return path.with_name(path.name + BACKUP_SUFFIX)


def fsync_dir(folder: Path) -> None:
    """``fsync`` a folder so that renames inside it are durable (no-op where unsupported)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _keep_backup(path: Path) -> None:
    """Make ``<path>.bak`` the current content of ``path`` (hard link; copy if links fail)."""
    if not path.exists():
        return
    bak = backup_path(path)
    tmp = path.with_name(f"{TMP_PREFIX}{secrets.token_hex(6)}{BACKUP_SUFFIX}")
    try:
        os.link(path, tmp)
    except OSError:
        tmp.write_bytes(path.read_bytes())
    os.replace(tmp, bak)


def atomic_write(path: Path, data: bytes, *, backup: bool = True, sync_dir: bool = True) -> None:
    """Replace ``path`` with ``data`` atomically and durably.

    Parameters
    ----------
    path : Path
        File to write; its folder must exist.
    data : bytes
        New content.
    backup : bool
        Keep the previous content as ``<name>.bak`` (the last good copy).
    sync_dir : bool
        ``fsync`` the folder after the rename (callers writing many files into one folder may
        do it once themselves with :func:`fsync_dir`).
    """
    fd, tmp = _new_temporary(path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        if backup:
            _keep_backup(path)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    if sync_dir:
        fsync_dir(path.parent)


def _new_temporary(folder: Path) -> tuple[int, Path]:
    """A new temporary file in ``folder`` (mode :data:`FILE_MODE` less the umask, unlike
    ``mkstemp``'s 0600), open for writing."""
    while True:
        tmp = folder / f"{TMP_PREFIX}{secrets.token_hex(8)}.json"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, FILE_MODE), tmp
        except FileExistsError:
            continue


def remove_orphans(folder: Path) -> int:
    """Delete temporary files left by killed writers; call only while holding the store lock.

    Returns
    -------
    int
        Number of files removed.
    """
    removed = 0
    with contextlib.suppress(FileNotFoundError):
        for entry in os.scandir(folder):
            if entry.name.startswith(TMP_PREFIX) and entry.is_file():
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(entry.path)
                    removed += 1
    return removed


def _reject_constant(token: str) -> float:
    raise ValueError(f"{token} is not a finite number")


def encode_tables(tables: TableData) -> bytes:
    """Serialise table data with a fresh write id and the format version at the head."""
    body = json.dumps(tables, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    head = f'{{"_write_id":"{secrets.token_hex(16)}","_format":{FORMAT_VERSION}'
    rest = body[1:] if body == "{}" else "," + body[1:]
    return (head + rest).encode("utf-8")


def decode_tables(raw: bytes, path: Path) -> TableData:
    """Parse a table file; raise :class:`StoreCorrupt` naming the file when it is damaged."""
    if not raw.strip():
        raise StoreCorrupt(f"store file {path} is empty (truncated?); nothing was changed; "
                           f"{_RECOVER_HINT}")
    gc_was_enabled = gc.isenabled()
    gc.disable()  # parsing builds many small objects; collections in between only cost time
    try:
        data = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant)
    except (UnicodeDecodeError, ValueError) as exc:
        raise StoreCorrupt(f"store file {path} does not parse ({exc}); nothing was changed; "
                           f"{_RECOVER_HINT}") from None
    finally:
        if gc_was_enabled:
            gc.enable()
    if not isinstance(data, dict):
        raise StoreCorrupt(f"store file {path} holds a JSON {type(data).__name__}, expected an "
                           f"object of tables; {_RECOVER_HINT}")
    data.pop("_write_id", None)
    fmt = data.pop("_format", FORMAT_VERSION)
    if not isinstance(fmt, int) or fmt > FORMAT_VERSION:
        raise StoreCorrupt(f"store file {path} has format {fmt!r}, this program reads format "
                           f"<= {FORMAT_VERSION}; upgrade adaptive-cell")
    for table, docs in data.items():
        if not isinstance(docs, dict) or not all(isinstance(d, dict) for d in docs.values()):
            raise StoreCorrupt(f"store file {path}: table {table!r} is not an object of "
                               f"documents; {_RECOVER_HINT}")
    return data


class JsonFileCache:
    """Parsed table files, re-parsed whenever the file on disk changed.

    The cache belongs to one store object (no global state). Entries are keyed by
    ``(st_ino, st_size, st_mtime_ns, first bytes)``; the first bytes hold the random write id,
    so a replaced file is always detected even when the other fields happen to repeat.
    Returned data is shared: callers must not mutate it (copy the top level before handing it
    to TinyDB, which replaces whole tables but never edits documents in place on insert/remove).
    """

    def __init__(self) -> None:
        self._entries: dict[Path, tuple[tuple[int, int, int, bytes], TableData]] = {}

    def load(self, path: Path) -> TableData | None:
        """Parsed content of ``path``, or None when the file does not exist."""
        try:
            f = open(path, "rb")  # noqa: SIM115 - closed below, fstat needs the handle
        except FileNotFoundError:
            return None
        with f:
            st = os.fstat(f.fileno())
            head = f.read(_HEAD_BYTES)
            key = (st.st_ino, st.st_size, st.st_mtime_ns, head)
            hit = self._entries.get(path)
            if hit is not None and hit[0] == key:
                return hit[1]
            raw = head + f.read()
        data = decode_tables(raw, path)
        self._entries[path] = (key, data)
        return data

    def remember(self, path: Path, data: TableData) -> None:
        """Record ``data`` as the content just written to ``path`` (avoids a re-parse)."""
        try:
            with open(path, "rb") as f:
                st = os.fstat(f.fileno())
                head = f.read(_HEAD_BYTES)
        except FileNotFoundError:
            self._entries.pop(path, None)
            return
        self._entries[path] = ((st.st_ino, st.st_size, st.st_mtime_ns, head), data)

    def forget(self, path: Path) -> None:
        """Drop the entry of ``path``."""
        self._entries.pop(path, None)
