"""Check and repair of a store folder (``cell skills store check`` and ``recover``).

:func:`check_store` reports every problem of a :class:`~engine.store.database.Database`
folder, one line each: table files that do not parse, that are missing while their last good
copy exists or whose documents do not have the expected layout; entries of a versioned table in
the wrong shard, history rows in the wrong history file, a shard that lacks or holds an older
version than its history (rolled back or replaced), blobs whose content does not match their
hash or that are missing.

:func:`recover_store` rebuilds the state from *everything that survives*, so that no write that
is still anywhere is dropped and no version number is handed out twice:

* a damaged file is first copied to ``<name>.corrupt-<n>`` (for inspection) and its complete
  leading documents are salvaged (:func:`~engine.store.salvage.salvage_tables`);
* a plain table file (run journals, the run index, jobs, ...) becomes its last good copy
  (``.bak``) overlaid with what was salvaged, so a journal keeps every complete event;
* a versioned table (:mod:`engine.store.versioned`: skills, frames, layouts) is rebuilt from
  all its files and their backups at once: every version found in a shard, a history file, the
  trash or a backup is kept; a key is current at its newest version unless that version is in
  the trash (or the trash itself is damaged and the shard, intact, lacks it); every key keeps
  its high-water mark (the highest of every number any file records for it);
* a blob whose content belongs to another hash (swapped files) is moved to its own name; a
  blob whose content is lost is reported (writing the same content again repairs it).

Rebuilt files are written under the store lock without replacing their ``.bak`` copies, so a
second recovery after an interrupted one still finds them.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from engine.errors import StoreCorrupt

from .database import Database, Transaction, blob_intact
from .files import FORMAT_VERSION, TableData, backup_path, decode_tables
from .records import (
    HISTORY_META_TABLE,
    HISTORY_TABLE,
    N_SHARDS,
    history_stem,
    layout_problem,
    shard_of,
    versions_table,
)
from .salvage import salvage_tables

_RECOVER = "run `cell skills store recover`"


class Problem(NamedTuple):
    """One problem found by :func:`check_store`: the file and a one-line description."""

    path: Path
    message: str


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover_store` did.

    Attributes
    ----------
    repaired : list of Path
        Damaged or missing files that were rebuilt.
    updated : list of Path
        Intact files rewritten to agree with the rest (a history that lacked its current
        version after a killed write, a trash row that was lost, an old layout).
    set_aside : list of Path
        Copies of the damaged files (``<name>.corrupt-<n>``).
    lost : list of str
        What survives nowhere (blob contents, versions), one line each.
    """

    repaired: list[Path] = field(default_factory=list)
    updated: list[Path] = field(default_factory=list)
    set_aside: list[Path] = field(default_factory=list)
    lost: list[str] = field(default_factory=list)


@dataclass
class _File:
    """A table file as found: its documents (parsed, or salvaged when damaged)."""

    path: Path
    exists: bool
    data: TableData
    problem: str | None = None
    newer: bool = False


def _load(path: Path) -> _File:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        bak = backup_path(path)
        problem = (f"store file {path} is missing but its last good copy {bak.name} exists; "
                   f"{_RECOVER}") if bak.exists() else None
        return _File(path, False, {}, problem)
    try:
        return _File(path, True, decode_tables(raw, path))
    except StoreCorrupt as exc:
        return _File(path, True, salvage_tables(raw), str(exc), newer=_is_newer(raw))


def _is_newer(raw: bytes) -> bool:
    try:
        fmt = json.loads(raw).get("_format")
    except (ValueError, AttributeError, UnicodeDecodeError):
        return False
    return isinstance(fmt, int) and fmt > FORMAT_VERSION


def _load_backup(path: Path) -> TableData:
    bak = backup_path(path)
    try:
        raw = bak.read_bytes()
    except FileNotFoundError:
        return {}
    try:
        return decode_tables(raw, bak)
    except StoreCorrupt:
        return salvage_tables(raw)


def _int(value: Any) -> int:
    return value if isinstance(value, int) and not isinstance(value, bool) else 0


# -- a versioned table ------------------------------------------------------------------------
@dataclass
class _Versioned:
    """Everything found about one versioned table and the state rebuilt from it."""

    db: Database
    name: str
    problems: list[Problem] = field(default_factory=list)
    damaged: set[Path] = field(default_factory=set)
    #: key -> version -> (rank, document); rank 0 shard, 1 history, 2 trash, 3 a backup.
    records: dict[str, dict[int, tuple[int, dict[str, Any]]]] = field(default_factory=dict)
    marks: dict[str, int] = field(default_factory=dict)
    purged: dict[str, int] = field(default_factory=dict)
    purged_set: dict[str, set[int]] = field(default_factory=dict)
    live_in_shard: dict[str, int] = field(default_factory=dict)
    #: The high-water marks the (intact) shard files themselves hold.
    shard_marks: dict[str, int] = field(default_factory=dict)
    #: Meta document and versions of the rows of every (intact) history file, by stem.
    hist_meta: dict[str, dict[str, Any]] = field(default_factory=dict)
    hist_rows: dict[str, set[int]] = field(default_factory=dict)
    #: The version each intact history file says was deleted last (its ``meta``).
    deleted_mark: dict[str, int] = field(default_factory=dict)
    trash_rows: list[tuple[int, str, dict[str, Any]]] = field(default_factory=list)
    files: dict[Path, _File] = field(default_factory=dict)
    #: Rebuilt content of every file of the table.
    truth: dict[Path, TableData] = field(default_factory=dict)

    def path(self, file: str) -> Path:
        return self.db.file_path(file)

    def problem(self, path: Path, message: str) -> None:
        self.problems.append(Problem(path, message))
        self.damaged.add(path)

    def add(self, key: str, doc: dict[str, Any], rank: int) -> None:
        version = doc["version"]
        have = self.records.setdefault(key, {}).get(version)
        if have is None or rank < have[0]:
            self.records[key][version] = (rank, {k: v for k, v in doc.items()
                                                 if k not in ("key", "deleted_by",
                                                              "deleted_at", "renamed_to")})
        self.mark(key, version)

    def gone(self, key: str, version: int) -> bool:
        """Whether ``version`` of ``key`` was purged by emptying the trash."""
        return version <= self.purged.get(key, 0) or version in self.purged_set.get(key, ())

    def purge(self, key: str, doc: dict[str, Any]) -> None:
        """Note the versions a mark document says were purged by emptying the trash."""
        through = _int(doc.get("purged_through"))
        if through:
            self.purged[key] = max(self.purged.get(key, 0), through)
            self.mark(key, through)
        extra = doc.get("purged", [])
        if isinstance(extra, list) and extra:
            self.purged_set.setdefault(key, set()).update(_int(v) for v in extra)

    def mark(self, key: str, version: int) -> None:
        self.marks[key] = max(self.marks.get(key, 0), version)


def _survey(db: Database, name: str) -> _Versioned:
    t = _Versioned(db, name)
    for shard in range(N_SHARDS):
        _survey_shard(t, shard)
    hist_dir = db.root / f"{name}.history"
    stems = {p.name[:-len(".json")] for p in hist_dir.glob("*.json")} if hist_dir.exists() \
        else set()
    stems |= {p.name[:-len(".json.bak")] for p in hist_dir.glob("*.json.bak")} \
        if hist_dir.exists() else set()
    pending = [p for stem in sorted(stems) for p in _survey_history(t, stem)]
    _survey_trash(t)
    _resolve(t, pending)
    _resolve(t, _check_histories(t))
    _decide(t)
    return t


def _resolve(t: _Versioned, pending: list[tuple[str, list[dict[str, Any]], int]]) -> None:
    """Add history rows of the old layout (no key) to the key whose history file holds them."""
    by_stem = {history_stem(k): k for k in t.records} | {history_stem(k): k for k in t.marks}
    for stem, rows, rank in pending:
        key = by_stem.get(stem)
        if key is None:
            continue                     # rows of an old layout whose key is known nowhere
        for doc in rows:
            t.add(key, doc, rank)


def _survey_shard(t: _Versioned, shard: int) -> None:
    path = t.path(f"{t.name}.current/{shard:02d}")
    f = t.files[path] = _load(path)
    if f.problem:
        t.problem(path, f.problem)
    _unexpected_tables(t, path, f, {t.name, versions_table(t.name)})
    for rank in (0, 3):
        if rank == 3 and path not in t.damaged:
            break                        # an intact file's backup is older: not a source
        data = f.data if rank == 0 else _load_backup(path)
        for key, doc in data.get(t.name, {}).items():
            problem = layout_problem(doc)
            if problem is not None:
                if rank == 0:
                    t.problem(path, f"{t.name} entry {key!r} in {path} does not have the "
                                    f"expected layout ({problem}); {_RECOVER}")
                continue
            if rank == 0 and shard_of(key) != shard:
                t.problem(path, f"{t.name} entry {key!r} is in {path.name} but belongs in "
                                f"{shard_of(key):02d}.json (files swapped?); {_RECOVER}")
            elif rank == 0:
                t.live_in_shard[key] = doc["version"]
            t.add(key, doc, rank)
        for key, doc in data.get(versions_table(t.name), {}).items():
            if isinstance(doc.get("last"), int):
                t.mark(key, doc["last"])
                t.purge(key, doc)
                if rank == 0 and shard_of(key) != shard:
                    t.problem(path, f"the version mark of {t.name} entry {key!r} is in "
                                    f"{path.name} but belongs in {shard_of(key):02d}.json "
                                    f"(files swapped?); {_RECOVER}")
                elif rank == 0:
                    t.shard_marks[key] = doc["last"]
            elif rank == 0:
                t.problem(path, f"the version mark of {key!r} in {path} is not a number; "
                                f"{_RECOVER}")


def _survey_history(t: _Versioned, stem: str
                    ) -> list[tuple[str, list[dict[str, Any]], int]]:
    """Rows of one history file; rows without a key (old layout) are returned for later."""
    path = t.path(f"{t.name}.history/{stem}")
    f = t.files[path] = _load(path)
    if f.problem:
        t.problem(path, f.problem)
    _unexpected_tables(t, path, f, {HISTORY_TABLE, HISTORY_META_TABLE})
    pending = _history_rows(t, path, stem, f.data, 1)
    if path in t.damaged:
        pending += _history_rows(t, path, stem, _load_backup(path), 3)
    return pending


def _unexpected_tables(t: _Versioned, path: Path, f: _File, expected: set[str]) -> None:
    extra = sorted(set(f.data) - expected)
    if extra and not f.problem:
        t.problem(path, f"{path} holds table(s) {extra}, expected only {sorted(expected)} "
                        f"(the file was replaced?); {_RECOVER}")


def _history_rows(t: _Versioned, path: Path, stem: str, data: TableData, rank: int
                  ) -> list[tuple[str, list[dict[str, Any]], int]]:
    pending = []
    if True:
        meta = data.get(HISTORY_META_TABLE, {}).get("key", {})
        meta_key = meta.get("key") if isinstance(meta.get("key"), str) else None
        if meta_key is not None:
            if history_stem(meta_key) != stem and rank == 1:
                t.problem(path, f"{path} holds the history of {t.name} entry {meta_key!r}, "
                                f"whose history file is {history_stem(meta_key)}.json (files "
                                f"swapped?); {_RECOVER}")
            if rank == 1:
                t.hist_meta[stem] = meta
            if isinstance(meta.get("deleted"), int) and rank == 1:
                t.deleted_mark[meta_key] = meta["deleted"]
            t.mark(meta_key, _int(meta.get("last")))
            t.purge(meta_key, meta)
        keyless = []
        for doc_id, doc in data.get(HISTORY_TABLE, {}).items():
            problem = layout_problem(doc)
            if problem is None and str(doc["version"]) != doc_id:
                problem = f"row {doc_id} holds version {doc['version']}"
            key = doc.get("key", meta_key)
            if problem is None and key is not None and not isinstance(key, str):
                problem = f"row {doc_id} has a key of type {type(key).__name__}"
            if problem is not None:
                if rank == 1:
                    t.problem(path, f"a row of {path} does not have the expected layout "
                                    f"({problem}); {_RECOVER}")
                continue
            if key is None:
                keyless.append(doc)
                continue
            if rank == 1:
                t.hist_rows.setdefault(stem, set()).add(doc["version"])
            if history_stem(key) != stem and rank == 1 and meta_key is None:
                t.problem(path, f"{path} holds rows of {t.name} entry {key!r}, whose history "
                                f"file is {history_stem(key)}.json (files swapped?); "
                                f"{_RECOVER}")
            t.add(key, doc, rank)
        if keyless:
            pending.append((stem, keyless, rank))
            if rank == 1:
                t.hist_rows.setdefault(stem, set()).update(d["version"] for d in keyless)
    return pending


def _check_histories(t: _Versioned) -> list[tuple[str, list[dict[str, Any]], int]]:
    """Flag history files that lack versions they must hold; their backups become sources."""
    pending = []
    for key, mark in sorted(t.shard_marks.items()):     # keys written by this layout
        stem = history_stem(key)
        path = t.path(f"{t.name}.history/{stem}")
        if path in t.damaged or not path.exists():
            continue
        meta = t.hist_meta.get(stem)
        if meta is None:
            t.problem(path, f"{path} lacks the version mark of {t.name} entry {key!r} (its "
                            f"shard says version {mark}; the file was replaced?); {_RECOVER}")
        else:
            rows = t.hist_rows.get(stem, set())
            latest = max(t.records.get(key, {0: None}))
            start = _int(meta.get("complete_from")) or latest
            # A version the trash (or the shard) holds is safe: a writer killed between the
            # shard and the history, then a delete, leaves it there.
            elsewhere = {v for v, (rank, _) in t.records.get(key, {}).items() if rank in (0, 2)}
            missing = [v for v in range(start, latest)
                       if v not in rows and v not in elsewhere and not t.gone(key, v)]
            if not missing:
                continue
            t.problem(path, f"{path} lacks version(s) {missing} of {t.name} entry {key!r} "
                            f"(the file was rolled back or replaced?); {_RECOVER}")
        pending += _history_rows(t, path, stem, _load_backup(path), 3)
    return pending


def _survey_trash(t: _Versioned) -> None:
    path = t.path(f"{t.name}.trash")
    f = t.files[path] = _load(path)
    if f.problem:
        t.problem(path, f.problem)
    _unexpected_tables(t, path, f, {"trash"})
    sources = [(2, f.data)] + ([(3, _load_backup(path))] if path in t.damaged else [])
    seen: set[tuple[str, int, str]] = set()
    for rank, data in sources:
        for doc_id, doc in data.get("trash", {}).items():
            key = doc.get("key")
            problem = layout_problem(doc)
            if problem is None and not isinstance(key, str):
                problem = "no key"
            if problem is not None or not doc_id.isdigit():
                if rank == 2:
                    t.problem(path, f"trash row {doc_id} of {path} does not have the expected "
                                    f"layout ({problem or 'bad id'}); {_RECOVER}")
                continue
            ident = (str(key), doc["version"], str(doc.get("deleted_at", "")))
            if ident in seen:
                continue
            seen.add(ident)
            t.add(str(key), doc, rank)
            t.trash_rows.append((int(doc_id) if rank == 2 else 0, str(key), doc))


def _decide(t: _Versioned) -> None:
    """The rebuilt content of every file of the table (``t.truth``), and the problems found
    by comparing the files with each other."""
    trash_path = t.path(f"{t.name}.trash")
    trash_damaged = trash_path in t.damaged
    shards: dict[int, TableData] = {s: {} for s in range(N_SHARDS)}
    trash: dict[str, dict[str, Any]] = {}
    trashed = {(k, d["version"]) for _, k, d in t.trash_rows}
    next_id = max((i for i, _, _ in t.trash_rows), default=0) + 1
    for key in sorted(set(t.records) | set(t.marks)):
        versions = {v: d for v, (_, d) in t.records.get(key, {}).items()
                    if not t.gone(key, v)}
        shard = shard_of(key)
        shard_path = t.path(f"{t.name}.current/{shard:02d}")
        mark = max([t.marks.get(key, 0), t.purged.get(key, 0), *versions])
        purge: dict[str, Any] = {"purged_through": t.purged[key]} if t.purged.get(key) else {}
        if t.purged_set.get(key):
            purge["purged"] = sorted(t.purged_set[key])
        shards[shard].setdefault(versions_table(t.name), {})[key] = {**purge, "last": mark}
        hist_path = t.path(f"{t.name}.history/{history_stem(key)}")
        t.truth[hist_path] = {
            HISTORY_TABLE: {str(v): {**d, "key": key} for v, d in sorted(versions.items())},
            HISTORY_META_TABLE: {"key": {"purged_through": 0, **purge, "key": key,
                                         "complete_from": _complete_from(t, key, versions),
                                         "last": mark,
                                         "deleted": t.deleted_mark.get(key)}}}
        if not versions:
            continue
        latest = max(versions)
        in_trash = (key, latest) in trashed
        cur = t.live_in_shard.get(key)
        said_deleted = t.deleted_mark.get(key) == latest
        live = not in_trash and not said_deleted
        if shard_path not in t.damaged and cur == latest and said_deleted:
            # Shard, history and trash vote: the one that disagrees was rolled back.
            if in_trash:
                t.problem(shard_path, f"{shard_path} holds version {cur} of {t.name} entry "
                                      f"{key!r} although its history and the trash say it was "
                                      f"deleted (file rolled back or replaced?); {_RECOVER}")
            else:
                t.problem(hist_path, f"{hist_path} says version {cur} of {t.name} entry "
                                     f"{key!r} was deleted although it is current and not in "
                                     f"the trash (file rolled back or replaced?); {_RECOVER}")
                live = True
        elif shard_path not in t.damaged:
            # Deleted by the account of the history (which a delete writes last and an
            # undelete first), or for a history of the first layout of the shard's mark.
            deleted = said_deleted if history_stem(key) in t.hist_meta \
                else t.shard_marks.get(key, 0) >= latest
            if cur is None and not in_trash and not trash_damaged and deleted:
                # The shard gave out this version and removed it: a delete whose trash row
                # is gone (the trash was rolled back or replaced).
                t.problem(trash_path, f"{t.name} entry {key!r} version {latest} was deleted "
                                      f"but {trash_path} lacks it (file rolled back or "
                                      f"replaced?); {_RECOVER}")
                live = False
            elif cur is None and not in_trash and not trash_damaged:
                t.problem(shard_path, f"{t.name} entry {key!r} version {latest} is missing "
                                      f"from {shard_path} although its history holds it and "
                                      f"it is not in the trash (file rolled back or replaced?)"
                                      f"; {_RECOVER}")
            elif cur is None:
                live = False
            elif cur < latest:
                t.problem(shard_path, f"{shard_path} holds version {cur} of {t.name} entry "
                                      f"{key!r} but version {latest} exists (file rolled back "
                                      f"or replaced?); {_RECOVER}")
            elif cur == latest:
                live = True
        t.truth[hist_path][HISTORY_META_TABLE]["key"]["deleted"] = None if live else latest
        if live:
            shards[shard].setdefault(t.name, {})[key] = versions[latest]
        elif not in_trash:
            trash[str(next_id)] = {**versions[latest], "key": key, "deleted_by": "",
                                   "deleted_at": ""}
            next_id += 1
    kept = {}
    for row_id, key, doc in sorted(t.trash_rows, key=lambda r: (r[0] == 0, r[0])):
        live = key in shards[shard_of(key)].get(t.name, {}) and \
            shards[shard_of(key)][t.name][key]["version"] == doc["version"]
        if t.gone(key, doc["version"]) or live:
            continue
        kept[str(row_id if row_id else next_id)] = doc
        if not row_id:
            next_id += 1
    t.truth[trash_path] = {"trash": {**kept, **trash}}
    for shard, data in shards.items():
        t.truth[t.path(f"{t.name}.current/{shard:02d}")] = {
            t.name: data.get(t.name, {}), versions_table(t.name): data.get(
                versions_table(t.name), {})}


def _complete_from(t: _Versioned, key: str, versions: dict[int, Any]) -> int:
    """First version from which a rebuilt history holds every version (not purged)."""
    start = max(versions, default=1)
    while start - 1 >= 1 and (start - 1 in versions or t.gone(key, start - 1)):
        start -= 1
    return start


# -- the whole folder --------------------------------------------------------------------------
def versioned_tables(db: Database) -> list[str]:
    """Names of the versioned tables in the folder (``T`` of ``T.current/``, ``T.history/``,
    ``T.trash.json``)."""
    if not db.root.exists():
        return []
    names = set()
    for p in db.root.iterdir():
        for suffix in (".current", ".history", ".trash.json", ".trash.json.bak"):
            if p.name.endswith(suffix) and len(p.name) > len(suffix):
                names.add(p.name[: -len(suffix)])
    return sorted(names)


@dataclass
class _Survey:
    """Everything :func:`check_store` finds and :func:`recover_store` needs."""

    problems: list[Problem]
    damaged: set[Path]
    files: dict[Path, _File]
    truth: dict[Path, TableData]
    blob_fixes: list[tuple[Path, bytes]]      # (broken blob file, content of another blob)
    lost: list[str]


def _survey_store(db: Database) -> _Survey:
    problems: list[Problem] = []
    damaged: set[Path] = set()
    files: dict[Path, _File] = {}
    truth: dict[Path, TableData] = {}
    owned: set[Path] = set()
    tables = [_survey(db, name) for name in versioned_tables(db)]
    for t in tables:
        problems += t.problems
        damaged |= t.damaged
        files |= t.files
        truth |= t.truth
        owned |= set(t.files) | set(t.truth)
    for path in _plain_files(db, tables):
        if path in owned:
            continue
        f = files[path] = _load(path)
        if f.problem:
            problems.append(Problem(path, f.problem))
            damaged.add(path)
            # The last good copy overlaid with every complete document that survives.
            merged: TableData = {}
            for data in (_load_backup(path), f.data):
                for table, docs in data.items():
                    merged.setdefault(table, {}).update(docs)
            truth[path] = merged
    fixes, lost = _survey_blobs(db, tables, problems, damaged)
    return _Survey(problems, damaged, files, truth, fixes, lost)


def _plain_files(db: Database, tables: list[_Versioned]) -> list[Path]:
    """Table files outside the versioned tables, and missing ones whose backup exists."""
    blob_dirs = {db.root / f"{t.name}.blobs" for t in tables}
    paths = set(db.table_files())
    if db.root.exists():
        paths |= {p.with_name(p.name[: -len(".bak")]) for p in db.root.rglob("*.json.bak")}
    return sorted(p for p in paths if p.parent not in blob_dirs
                  and not p.name.startswith("."))


def _survey_blobs(db: Database, tables: list[_Versioned], problems: list[Problem],
                  damaged: set[Path]) -> tuple[list[tuple[Path, bytes]], list[str]]:
    """Check every blob file and every blob the rebuilt state refers to."""
    fixes: list[tuple[Path, bytes]] = []
    lost: list[str] = []
    for t in tables:
        folder = db.root / f"{t.name}.blobs"
        users: dict[str, list[str]] = {}
        for key, versions in t.records.items():
            for version, (_, doc) in versions.items():
                if not t.gone(key, version):
                    for ref in doc["blobs"].values():
                        users.setdefault(ref["sha256"], []).append(f"{key!r} version {version}")
        found: dict[str, bytes] = {}
        broken: list[Path] = []
        for path in sorted(folder.glob("*.json")) if folder.exists() else []:
            raw = path.read_bytes()
            sha = hashlib.sha256(raw).hexdigest()
            if sha != path.stem:
                broken.append(path)
                found.setdefault(sha, raw)
        for path in broken:
            who = users.get(path.stem)
            what = f" (content of {t.name} entry {', '.join(who[:3])})" if who else ""
            problems.append(Problem(path, f"blob {path} is damaged: its content does not match "
                                          f"its hash{what}; {_RECOVER}"))
            damaged.add(path)
        for sha, raw in found.items():
            if sha in users and not blob_intact(folder / f"{sha}.json", sha):
                fixes.append((folder / f"{sha}.json", raw))
        fixed = {p for p, _ in fixes}
        for sha, who in sorted(users.items()):
            path = folder / f"{sha}.json"
            if path in fixed or blob_intact(path, sha):
                continue
            fix = _lost_hint(t.name, who[0])
            if not path.exists():
                problems.append(Problem(path, f"blob {path} of {t.name} entry {who[0]} is "
                                              f"missing and survives nowhere; {fix}"))
            lost.append(f"the content of {t.name} entry {', '.join(who[:3])} (blob "
                        f"{sha[:12]}) survives nowhere; {fix}")
    return fixes, lost


def _lost_hint(table: str, who: str) -> str:
    """What to do about an entry whose blob is lost (``who``: ``'name' version N``)."""
    if table != "skills":
        return "write the same content again to repair it, or restore another version"
    name = who.rsplit(" version ", 1)[0].strip("'\"")
    return (f"teach it again from the same data (the same content repairs it), or make "
            f"another version current: `cell skills history {name}` lists them, `cell skills "
            f"restore {name} VERSION`")


def check_store(db: Database) -> list[Problem]:
    """Every problem of the store folder, one line each (empty when it is healthy).

    Holds the store lock while it reads (a shard and its history read between the two
    files of another process's write would look inconsistent).
    """
    with db.transaction():
        return _survey_store(db).problems


def recover_store(db: Database) -> Recovery:
    """Rebuild every damaged file from everything that survives (see the module docstring).

    Runs under the store lock. A file of a newer format than this program reads is never
    touched: :class:`StoreCorrupt` says to upgrade.

    Returns
    -------
    Recovery
        The files repaired, updated and set aside, and what is lost.
    """
    out = Recovery()
    with db.transaction() as tx:
        survey = _survey_store(db)
        newer = [f.path for f in survey.files.values() if f.newer]
        if newer:
            raise StoreCorrupt(f"store file {newer[0]} has a newer format than this program "
                               "reads; nothing was changed; upgrade adaptive-cell")
        for path in sorted(survey.damaged):
            if path.exists():
                out.set_aside.append(_set_aside(path))
        for path, tables in sorted(survey.truth.items()):
            f = survey.files.get(path)
            current = f.data if f is not None and f.problem is None else None
            if path not in survey.damaged and _same(current, tables):
                continue
            if path not in survey.damaged and current is None and not any(tables.values()):
                continue
            tx.replace_tables(path, tables)
            (out.repaired if path in survey.damaged else out.updated).append(path)
        for path, raw in survey.blob_fixes:
            _write_blob(tx, path, raw)
            out.repaired.append(path)
        for path in sorted(survey.damaged):
            if path.parent.name.endswith(".blobs") and path not in out.repaired:
                os.unlink(path)          # its copy is kept aside; a rewrite repairs it
        out.lost.extend(survey.lost)
    return out


def _same(current: TableData | None, tables: TableData) -> bool:
    if current is None:
        return False
    names = set(current) | set(tables)
    return all(current.get(n, {}) == tables.get(n, {}) for n in names)


def _set_aside(path: Path) -> Path:
    n = 1
    while path.with_name(f"{path.name}.corrupt-{n}").exists():
        n += 1
    aside = path.with_name(f"{path.name}.corrupt-{n}")
    shutil.copyfile(path, aside)
    return aside


def _write_blob(tx: Transaction, path: Path, raw: bytes) -> None:
    """Stage the content of a misplaced blob under its own name."""
    ref = tx.write_blob(path.parent.name, json.loads(raw))
    if ref["sha256"] != path.stem:      # not canonical JSON: keep the bytes as they are
        raise StoreCorrupt(f"blob content for {path} is not in canonical form; nothing was "
                           "changed; restore the folder from a backup")
