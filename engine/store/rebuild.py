"""The state of one versioned table rebuilt from all its files (:mod:`engine.store.repair`).

:func:`survey_table` reads every file of a :class:`~engine.store.versioned.VersionedTable` --
the 32 shards, the history files, the trash, and the last good copy of every damaged one --
and returns a :class:`TableSurvey`: the problems found (a file that does not parse, documents
of the wrong layout or in the wrong file, files that disagree with each other) and ``truth``,
the content every file must have so that every version found anywhere is kept:

* every version of a key found in any source is kept (sources ranked shard, history, trash,
  backup; a backup is read only for a damaged file, an intact file's backup is older);
* versions purged by emptying the trash never come back;
* a key is current at its newest version unless that is deleted. Three files witness a
  delete: the shard (entry gone), the trash (a row) and the history's ``meta.deleted``
  (written after the shard by a delete, before it by an undelete). Where an intact shard
  disagrees, the two others decide which file was rolled back;
* each key keeps its high-water mark: the highest number any file records for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from .database import Database
from .files import TableData
from .records import (
    HISTORY_META_TABLE,
    HISTORY_TABLE,
    N_SHARDS,
    history_stem,
    layout_problem,
    shard_of,
    versions_table,
)
from .salvage import RECOVER_HINT as _RECOVER
from .salvage import FoundFile, load_backup, load_found


class Problem(NamedTuple):
    """One problem of a store file: the file and a one-line description."""

    path: Path
    message: str



def _int(value: Any) -> int:
    return value if isinstance(value, int) and not isinstance(value, bool) else 0


@dataclass
class TableSurvey:
    """Everything found about one versioned table and the state rebuilt from it
    (``problems``, ``damaged`` files, ``truth``: the content of every file)."""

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
    files: dict[Path, FoundFile] = field(default_factory=dict)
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


def survey_table(db: Database, name: str) -> TableSurvey:
    """Read every file of the versioned table ``name`` and rebuild its state (module
    docstring)."""
    t = TableSurvey(db, name)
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


def _resolve(t: TableSurvey, pending: list[tuple[str, list[dict[str, Any]], int]]) -> None:
    """Add history rows of the old layout (no key) to the key whose history file holds them."""
    by_stem = {history_stem(k): k for k in t.records} | {history_stem(k): k for k in t.marks}
    for stem, rows, rank in pending:
        key = by_stem.get(stem)
        if key is None:
            continue                     # rows of an old layout whose key is known nowhere
        for doc in rows:
            t.add(key, doc, rank)


def _survey_shard(t: TableSurvey, shard: int) -> None:
    path = t.path(f"{t.name}.current/{shard:02d}")
    f = t.files[path] = load_found(path)
    if f.problem:
        t.problem(path, f.problem)
    _unexpected_tables(t, path, f, {t.name, versions_table(t.name)})
    for rank in (0, 3):
        if rank == 3 and path not in t.damaged:
            break                        # an intact file's backup is older: not a source
        data = f.data if rank == 0 else load_backup(path)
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


def _survey_history(t: TableSurvey, stem: str
                    ) -> list[tuple[str, list[dict[str, Any]], int]]:
    """Rows of one history file; rows without a key (old layout) are returned for later."""
    path = t.path(f"{t.name}.history/{stem}")
    f = t.files[path] = load_found(path)
    if f.problem:
        t.problem(path, f.problem)
    _unexpected_tables(t, path, f, {HISTORY_TABLE, HISTORY_META_TABLE})
    pending = _history_rows(t, path, stem, f.data, 1)
    if path in t.damaged:
        pending += _history_rows(t, path, stem, load_backup(path), 3)
    return pending


def _unexpected_tables(t: TableSurvey, path: Path, f: FoundFile, expected: set[str]) -> None:
    extra = sorted(set(f.data) - expected)
    if extra and not f.problem:
        t.problem(path, f"{path} holds table(s) {extra}, expected only {sorted(expected)} "
                        f"(the file was replaced?); {_RECOVER}")


def _history_rows(t: TableSurvey, path: Path, stem: str, data: TableData, rank: int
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


def _check_histories(t: TableSurvey) -> list[tuple[str, list[dict[str, Any]], int]]:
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
        pending += _history_rows(t, path, stem, load_backup(path), 3)
    return pending


def _survey_trash(t: TableSurvey) -> None:
    path = t.path(f"{t.name}.trash")
    f = t.files[path] = load_found(path)
    if f.problem:
        t.problem(path, f.problem)
    _unexpected_tables(t, path, f, {"trash"})
    sources = [(2, f.data)] + ([(3, load_backup(path))] if path in t.damaged else [])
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


def _decide(t: TableSurvey) -> None:
    """The rebuilt content of every file of the table (``t.truth``), and the problems found
    by comparing the files with each other."""
    trash_path = t.path(f"{t.name}.trash")
    trash_damaged = trash_path in t.damaged
    shards: dict[int, TableData] = {s: {} for s in range(N_SHARDS)}
    trash: dict[str, dict[str, Any]] = {}
    trashed = {(k, d["version"]) for _, k, d in t.trash_rows}
    next_id = max((i for i, _, _ in t.trash_rows), default=0) + 1
    old_trash: dict[str, dict[str, Any]] | None = None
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
            # The trash row is gone: take it from the trash's last good copy if it is there.
            if old_trash is None:
                old_trash = load_backup(trash_path).get("trash", {})
            row = next((d for d in old_trash.values() if d.get("key") == key
                        and d.get("version") == latest and layout_problem(d) is None), None)
            trash[str(next_id)] = row or {**versions[latest], "key": key, "deleted_by": "",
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


def _complete_from(t: TableSurvey, key: str, versions: dict[int, Any]) -> int:
    """First version from which a rebuilt history holds every version (not purged)."""
    start = max(versions, default=1)
    while start - 1 >= 1 and (start - 1 in versions or t.gone(key, start - 1)):
        start -= 1
    return start
