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

from engine.errors import StoreCorrupt

from .database import Database, Transaction, blob_intact
from .files import TableData
from .rebuild import Problem, TableSurvey, survey_table
from .salvage import RECOVER_HINT as _RECOVER
from .salvage import FoundFile, load_backup, load_found

__all__ = ["Problem", "Recovery", "check_store", "recover_store", "versioned_tables"]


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
    files: dict[Path, FoundFile]
    truth: dict[Path, TableData]
    blob_fixes: list[tuple[Path, bytes]]      # (broken blob file, content of another blob)
    lost: list[str]


def _survey_store(db: Database) -> _Survey:
    problems: list[Problem] = []
    damaged: set[Path] = set()
    files: dict[Path, FoundFile] = {}
    truth: dict[Path, TableData] = {}
    owned: set[Path] = set()
    tables = [survey_table(db, name) for name in versioned_tables(db)]
    for t in tables:
        problems += t.problems
        damaged |= t.damaged
        files |= t.files
        truth |= t.truth
        owned |= set(t.files) | set(t.truth)
    for path in _plain_files(db, tables):
        if path in owned:
            continue
        f = files[path] = load_found(path)
        if f.problem:
            problems.append(Problem(path, f.problem))
            damaged.add(path)
            # The last good copy overlaid with every complete document that survives.
            merged: TableData = {}
            for data in (load_backup(path), f.data):
                for table, docs in data.items():
                    merged.setdefault(table, {}).update(docs)
            truth[path] = merged
    fixes, lost = _survey_blobs(db, tables, problems, damaged)
    return _Survey(problems, damaged, files, truth, fixes, lost)


def _plain_files(db: Database, tables: list[TableSurvey]) -> list[Path]:
    """Table files outside the versioned tables, and missing ones whose backup exists."""
    blob_dirs = {db.root / f"{t.name}.blobs" for t in tables}
    paths = set(db.table_files())
    if db.root.exists():
        paths |= {p.with_name(p.name[: -len(".bak")]) for p in db.root.rglob("*.json.bak")}
    return sorted(p for p in paths if p.parent not in blob_dirs
                  and not p.name.startswith("."))


def _survey_blobs(db: Database, tables: list[TableSurvey], problems: list[Problem],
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
