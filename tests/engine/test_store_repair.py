"""Store repair never rolls back or reuses a version (issue 16 §3).

Every store file kind is damaged in every way (truncated, garbage, swapped with another file of
its kind, deleted, valid JSON of the wrong layout, replaced by its own older copy); then
``check`` must report it (where the damage is detectable at all), ``recover`` must bring back
every acknowledged write that survives anywhere, and the next write of every name must get a
number never given before. Real TinyDB files throughout.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine.behaviours.journal import RunJournal, journal_file, read_journal
from engine.errors import NotFound, StoreCorrupt
from engine.store import Skill, SkillStore
from engine.store.database import encode_blob
from engine.store.files import backup_path
from engine.store.records import current_file, history_file, shard_of
from engine.store.salvage import salvage_tables

# Three names in three different shards (so that swapping two shards moves real entries).
NAMES = ("a", "b", "c")
assert len({shard_of(n) for n in NAMES}) == 3


@dataclass
class Model:
    """What the store must hold: every acknowledged write, the current and deleted names."""

    acks: list[tuple[str, int, dict[str, Any]]] = field(default_factory=list)
    current: dict[str, int] = field(default_factory=dict)
    deleted: dict[str, int] = field(default_factory=dict)

    def top(self, name: str) -> int:
        return max((v for n, v, _ in self.acks if n == name), default=0)


def _put(store: SkillStore, model: Model, name: str, q: float) -> None:
    payload = {"q": [q, float(len(model.acks))]}
    s = store.put(Skill(name, "joint_pose", payload), model.current.get(name))
    assert s.version == model.top(name) + 1, "versions are consecutive without damage"
    model.acks.append((name, s.version, payload))
    model.current[name] = s.version
    model.deleted.pop(name, None)


def _delete(store: SkillStore, model: Model, name: str) -> None:
    store.delete(name)
    model.deleted[name] = model.current.pop(name)


def _undelete(store: SkillStore, model: Model, name: str) -> None:
    assert store.undelete(name).version == model.deleted[name]
    model.current[name] = model.deleted.pop(name)


def _restore(store: SkillStore, model: Model, name: str, version: int) -> None:
    s = store.restore(name, version)
    payload = next(p for n, v, p in model.acks if n == name and v == version)
    model.acks.append((name, s.version, payload))
    model.current[name] = s.version


def _journal(store: SkillStore, run: str, n_flushes: int) -> list[dict[str, Any]]:
    clock = iter(np.arange(0.0, 100.0, 0.25).tolist())
    journal = RunJournal(store.db, run, lambda: next(clock))
    for i in range(n_flushes):
        journal.record("state_entered", state=f"s{i}", entry=1)
        journal.record("transition", state=f"s{i}", outcome="done", to=f"s{i + 1}")
        journal.flush()
    return read_journal(store.db, run)


def _build(path: Path) -> tuple[SkillStore, Model]:
    """A store after a fixed sequence of acknowledged writes whose last one overwrites ``a``
    (the case of the issue: damage to that shard used to roll ``a`` back a version)."""
    store, model = SkillStore(path), Model()
    _put(store, model, "a", 1.0)
    _put(store, model, "b", 2.0)
    _put(store, model, "a", 3.0)
    _put(store, model, "c", 4.0)
    _delete(store, model, "c")
    _put(store, model, "b", 5.0)
    _restore(store, model, "a", 1)
    _delete(store, model, "b")
    _put(store, model, "a", 6.0)
    return store, model


# -- file kinds and damages ----------------------------------------------------------------
def _file(store: SkillStore, kind: str, other: bool = False) -> Path:
    """The file of ``kind`` the last writes touched (``other``: another file of that kind)."""
    db = store.db
    name = "c" if other else "a"
    if kind == "shard":
        return db.file_path(current_file("skills", name))
    if kind == "history":
        return db.file_path(history_file("skills", name))
    if kind == "trash":
        return db.file_path("skills.trash")
    if kind == "blob":
        rec = store.table.get("a") if not other else store.table.trash()[0]
        return store.path / "skills.blobs" / f"{rec.blobs['payload']['sha256']}.json"
    if kind == "backup":
        return backup_path(db.file_path(current_file("skills", name)))
    if kind == "journal":
        return db.file_path(journal_file("run-2" if other else "run-1"))
    raise AssertionError(kind)


def _wrong_layout(kind: str, raw: bytes) -> bytes:
    """Valid JSON that the store did not write: a wrong document layout or other content."""
    if kind == "journal":
        return b'{"_format":1,"events":[1,2]}'
    if kind == "blob":
        return json.dumps({"q": [9.5, 9.5]}, separators=(",", ":")).encode()
    data = json.loads(raw)
    for table, docs in data.items():
        if not table.startswith("_") and docs:
            first = next(iter(docs))
            docs[first] = {"version": "two", "body": []}
            break
    return json.dumps(data).encode()


def _damage(store: SkillStore, kind: str, how: str) -> None:
    path = _file(store, kind)
    raw = path.read_bytes()
    rng = np.random.default_rng(16)
    if how == "truncate":
        path.write_bytes(raw[: len(raw) * 2 // 3])
    elif how == "garbage":
        path.write_bytes(rng.integers(0, 256, len(raw), dtype=np.uint8).tobytes())
    elif how == "swap":
        other = _file(store, kind, other=True)
        tmp = path.with_name("swap.tmp")
        shutil.move(path, tmp)
        shutil.move(other, path)
        shutil.move(tmp, other)
    elif how == "delete":
        path.unlink()
    elif how == "wrong":
        path.write_bytes(_wrong_layout(kind, raw))
    elif how == "stale":
        shutil.copyfile(backup_path(path), path)
    else:
        raise AssertionError(how)


KINDS = ("shard", "history", "trash", "blob", "backup", "journal")
DAMAGES = ("truncate", "garbage", "swap", "delete", "wrong", "stale")
#: Not applicable: the trash is a single file; a blob has no older copy; a backup has none of
#: its own; two run journals swapped (or one replaced by its older copy) look like valid
#: journals of the other run.
SKIP = {("trash", "swap"), ("blob", "stale"), ("backup", "stale"), ("journal", "swap"),
        ("journal", "stale")}
#: Damage that check cannot see because the store is still whole: a backup is only read by a
#: recovery; a history file replaced by its older copy lacks only the current version, which
#: the shard holds (exactly what a writer killed between the two files leaves).
UNSEEN = {("backup", d) for d in DAMAGES} | {("history", "stale")}
#: The blob is the only copy of its content: check reports it, recover reports it lost (a
#: swapped blob is moved back to its name: nothing lost).
LOSES_CONTENT = {("blob", d) for d in ("truncate", "garbage", "delete", "wrong")}
CASES = [(k, d) for k in KINDS for d in DAMAGES if (k, d) not in SKIP]


def _listing(store: SkillStore) -> tuple[dict[str, int], list[tuple[str, int]]]:
    """Current names with their versions, and the trash (name, version), as the store shows
    them."""
    return ({i.name: i.version for i in store.entries()},
            sorted((i.name, i.version) for i in store.trash()))


def _assert_whole(store: SkillStore, model: Model, before: tuple[Any, Any],
                  lost_blob: str | None = None, *, trash_lost: bool = False) -> None:
    """Every acknowledged write is readable with its payload, the current entries and the
    trash are as before the damage, and the next write of every name gets a number never
    given before.

    ``trash_lost``: the trash itself was damaged: a row of a version that was deleted and then
    written again may be gone (the version stays readable), and an older copy may bring back
    the row of a delete that was undone (nothing is lost); every deleted name is still in the
    trash."""
    fresh = SkillStore(store.path)
    assert fresh.names() == sorted(model.current)
    current, trash = _listing(fresh)
    assert current == before[0]
    if trash_lost:      # every deleted name is still in the trash
        assert {n for n, _ in trash} - set(current) == {n for n, _ in before[1]} - set(current)
    else:
        assert trash == before[1]
    for name, version, payload in model.acks:
        if hashlib.sha256(encode_blob(payload)).hexdigest() == lost_blob:
            with pytest.raises(StoreCorrupt, match="blob"):
                fresh.get(name, version)
            continue
        assert fresh.get(name, version).payload == payload, (name, version)
    for name in NAMES:
        top = model.top(name)
        s = fresh.put(Skill(name, "joint_pose", {"q": [-1.0, top]}), model.current.get(name))
        assert s.version == top + 1, f"{name}: version {s.version} after {top}"


@pytest.mark.parametrize(("kind", "how"), CASES, ids=[f"{k}-{d}" for k, d in CASES])
def test_damage_check_recover_keeps_every_acknowledged_write(tmp_path: Path, kind: str,
                                                             how: str) -> None:
    store, model = _build(tmp_path / "store")
    events = {run: _journal(store, run, 3) for run in ("run-1", "run-2")}
    assert store.check() == []
    before = _listing(store)
    lost_blob = _file(store, "blob").stem if (kind, how) in LOSES_CONTENT else None
    damaged = _file(store, kind)
    raw_damaged = b""
    _damage(store, kind, how)
    if damaged.exists():
        raw_damaged = damaged.read_bytes()

    problems = SkillStore(store.path).check()
    if (kind, how) in UNSEEN:
        assert all(p.path != damaged for p in problems)
    else:
        assert problems, "check missed the damage"
        assert damaged in {p.path for p in problems}, problems
        assert all("\n" not in p.message and ("store recover" in p.message
                                               or "teach it again" in p.message)
                   for p in problems)

    done = SkillStore(store.path).recover()
    if lost_blob is not None:
        assert len(done.lost) == 1 and lost_blob[:12] in done.lost[0]
    else:
        assert done.lost == []
    if (kind, how) not in UNSEEN and how != "delete":
        assert list(damaged.parent.glob(damaged.name + ".corrupt-*"))   # kept for inspection
    after = SkillStore(store.path).check()
    if lost_blob is None:
        assert after == []
    else:
        assert [p.path.stem for p in after] == [lost_blob]

    # Journals: a damaged one keeps every complete event (its last good copy holds all but
    # the last flush; a truncated file adds the complete events before the cut).
    for run, written in events.items():
        got = read_journal(store.db, run)
        if kind == "journal" and run == "run-1":
            salvaged = len(salvage_tables(raw_damaged).get("events", {})) \
                if how == "truncate" else 0
            assert salvaged <= 4 or got == written[:salvaged]
            assert got == written[:max(4, salvaged)]
        else:
            assert got == written
    _assert_whole(store, model, before, lost_blob)
    if lost_blob is not None:       # the same content written again repairs the blob
        version = model.current["a"]
        payload = next(p for n, v, p in model.acks if (n, v) == ("a", version))
        fresh = SkillStore(store.path)
        fresh.put(Skill("a", "joint_pose", payload), version + 1)
        assert fresh.check() == []
        assert fresh.get("a", version).payload == payload


def test_issue_16_overwrite_then_damaged_shard_keeps_v2_and_never_reuses_2(
        tmp_path: Path) -> None:
    """The reported case: v2 acknowledged, its shard damaged, recover used to give v1 back
    and the next write made another v2."""
    store = SkillStore(tmp_path / "store")
    store.put(Skill("a", "joint_pose", {"q": [1.0]}))
    store.put(Skill("a", "joint_pose", {"q": [2.0]}), expected_version=1)
    shard = store.db.file_path(current_file("skills", "a"))
    shard.write_bytes(b"\x00" * shard.stat().st_size)
    assert [p.path for p in store.check()] == [shard]
    assert store.recover().repaired == [shard]
    assert store.get("a").version == 2 and store.get("a").payload == {"q": [2.0]}
    assert store.put(Skill("a", "joint_pose", {"q": [3.0]}), 2).version == 3


def test_identical_content_repairs_a_damaged_blob(tmp_path: Path) -> None:
    store = SkillStore(tmp_path / "store")
    s = store.put(Skill("a", "joint_pose", {"q": [1.0]}))
    blob = store.path / "skills.blobs" / f"{store.table.get('a').blobs['payload']['sha256']}.json"
    blob.write_bytes(b"garbage")
    assert [p.path for p in store.check()] == [blob]
    with pytest.raises(StoreCorrupt, match="damaged"):
        store.get("a")
    store.put(Skill("a", "joint_pose", {"q": [1.0]}), s.version)    # re-teach the same
    assert store.check() == []
    assert store.get("a", 1).payload == {"q": [1.0]}


def test_versions_are_never_reused_after_the_trash_is_emptied(tmp_path: Path) -> None:
    store = SkillStore(tmp_path / "store")
    store.put(Skill("a", "joint_pose", {"q": [1.0]}))
    store.put(Skill("a", "joint_pose", {"q": [2.0]}), 1)
    store.delete("a")
    store.empty_trash()
    with pytest.raises(NotFound):
        store.get("a", 2)
    assert store.put(Skill("a", "joint_pose", {"q": [3.0]})).version == 3
    # Damage either file that holds the mark: the other one keeps it.
    for path in (store.db.file_path(current_file("skills", "a")),
                 store.db.file_path(history_file("skills", "a"))):
        store.delete("a")
        store.empty_trash()
        path.write_bytes(b"{")
        store.recover()
        assert store.check() == []
        top = max([3] + [i.version for i in store.history("a")] if "a" in store else [3])
        rec = store.put(Skill("a", "joint_pose", {"q": [4.0]}), overwrite=True)
        assert rec.version > top
    with pytest.raises(NotFound):   # purged versions stay purged through recoveries
        store.get("a", 2)


def test_a_newer_format_file_is_never_rewritten(tmp_path: Path) -> None:
    store = SkillStore(tmp_path / "store")
    store.put(Skill("a", "joint_pose", {"q": [1.0]}))
    shard = store.db.file_path(current_file("skills", "a"))
    raw = shard.read_bytes().replace(b'"_format":1', b'"_format":99', 1)
    shard.write_bytes(raw)
    with pytest.raises(StoreCorrupt, match="newer format"):
        store.recover()
    assert shard.read_bytes() == raw


# -- random write sequences ----------------------------------------------------------------
OPS = st.lists(st.tuples(st.sampled_from(["put", "put", "put", "delete", "undelete",
                                          "restore"]),
                         st.sampled_from(NAMES), st.integers(1, 5)), min_size=1, max_size=12)


def _apply(store: SkillStore, model: Model, ops: list[tuple[str, str, int]]) -> None:
    for i, (op, name, n) in enumerate(ops):
        if op == "put":
            _put(store, model, name, float(i))
        elif op == "delete" and name in model.current:
            _delete(store, model, name)
        elif op == "undelete" and name in model.deleted:
            _undelete(store, model, name)
        elif op == "restore" and name in model.current and model.current[name] > 1:
            _restore(store, model, name, 1 + n % (model.current[name] - 1))


_DAMAGE_OF: dict[str, Callable[[bytes], bytes]] = {
    "truncate": lambda raw: raw[: len(raw) // 2],
    "garbage": lambda raw: b"\xff\x00garbage" * 3,
    "wrong": lambda raw: b'{"_format":1,"skills":{"a":{"version":0}}}',
}


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(ops=OPS, kind=st.sampled_from(["shard", "history", "trash"]),
       how=st.sampled_from(["truncate", "garbage", "wrong", "delete", "stale"]))
def test_random_writes_then_damage_lose_nothing(tmp_path_factory: pytest.TempPathFactory,
                                                ops: list[tuple[str, str, int]], kind: str,
                                                how: str) -> None:
    path = tmp_path_factory.mktemp("store") / "store"
    store, model = SkillStore(path), Model()
    ops = [("put", "a", 1), *ops]
    _apply(store, model, ops)
    name = ops[-1][1] if model.top(ops[-1][1]) else "a"     # the name written last
    target = {"shard": store.db.file_path(current_file("skills", name)),
              "history": store.db.file_path(history_file("skills", name)),
              "trash": store.db.file_path("skills.trash")}[kind]
    if not target.exists() or (how == "stale" and not backup_path(target).exists()):
        return
    before = _listing(store)
    trash_lost = kind == "trash"
    if how == "delete":
        target.unlink()
    elif how == "stale":
        shutil.copyfile(backup_path(target), target)
    else:
        target.write_bytes(_DAMAGE_OF[how](target.read_bytes()))
    SkillStore(path).check()
    assert SkillStore(path).recover().lost == []
    assert SkillStore(path).check() == []
    _assert_whole(store, model, before, trash_lost=trash_lost)


def test_a_truncated_run_journal_keeps_every_complete_event(tmp_path: Path) -> None:
    store = SkillStore(tmp_path / "store")
    written = _journal(store, "run-1", 3)
    path = store.db.file_path(journal_file("run-1"))
    raw = path.read_bytes()
    cut = raw.index(b'"6":')          # events 1..5 are complete, the last one is cut
    path.write_bytes(raw[: cut + 20])
    with pytest.raises(StoreCorrupt, match="recover"):
        read_journal(store.db, "run-1")
    assert [p.path for p in store.check()] == [path]
    assert store.recover().repaired == [path]
    assert read_journal(store.db, "run-1") == written[:5]


def test_a_store_of_the_first_layout_checks_clean_and_upgrades(tmp_path: Path) -> None:
    """Stores written before the high-water marks (history of replaced versions only, rows
    without keys, no marks, no meta) are healthy: check passes, recover loses nothing and
    brings them to the new layout, numbering continues."""
    store, model = _build(tmp_path / "store")
    before = _listing(store)
    for path in sorted(store.path.rglob("*.json")):
        if path.parent.name.endswith(".blobs"):
            continue
        data = json.loads(path.read_bytes())
        data.pop("skills.versions", None)
        meta = data.pop("meta", None)
        rows = data.get("history", {})
        if meta is not None:
            current = model.current.get(meta["key"]["key"])
            data["history"] = {v: {k: x for k, x in d.items() if k != "key"}
                               for v, d in rows.items() if current is None or int(v) < current}
        path.write_text(json.dumps(data))
        backup_path(path).unlink(missing_ok=True)
    assert SkillStore(store.path).check() == []
    done = SkillStore(store.path).recover()
    assert done.repaired == [] and done.lost == [] and done.updated
    assert SkillStore(store.path).check() == []
    _assert_whole(store, model, before)
