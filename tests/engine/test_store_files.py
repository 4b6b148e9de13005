"""Damaged store files: a clear error naming the file, nothing replaced, recovery from what
survives (see also test_store_repair.py for every file kind and damage)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from engine.errors import StoreCorrupt
from engine.store import Skill, SkillStore
from engine.store.files import (
    atomic_write,
    backup_path,
    decode_tables,
    encode_tables,
    remove_orphans,
)
from engine.store.records import current_file, history_file


def _jp(name: str, q: float) -> Skill:
    return Skill(name, "joint_pose", {"q": [q]})


@pytest.fixture
def store(tmp_path: Path) -> SkillStore:
    s = SkillStore(tmp_path / "store")
    s.put(_jp("a", 1.0))
    s.put(_jp("b", 2.0))
    s.put(_jp("a", 3.0), expected_version=1)
    return s


def _index(store: SkillStore, name: str = "a") -> Path:
    """The file holding the current entry of ``name``."""
    return store.db.file_path(current_file("skills", name))


@pytest.mark.parametrize("damage", [
    lambda raw: raw[: len(raw) // 2],               # truncated mid-write
    lambda raw: b"",                                # empty
    lambda raw: raw + b"}garbage",                  # tail of an older, longer file
    lambda raw: b"\x00" * len(raw),                 # NUL bytes after a power loss
    lambda raw: b"[1, 2, 3]",                       # valid JSON, wrong layout
    lambda raw: b'{"skills": {"a": 5}}',            # documents that are not objects
    lambda raw: raw.replace(b'"version":2', b'"version":NaN'),
])
def test_damaged_index_is_reported_never_replaced(store: SkillStore, damage: object) -> None:
    raw = _index(store).read_bytes()
    bad = damage(raw)  # type: ignore[operator]
    _index(store).write_bytes(bad)
    fresh = SkillStore(store.path)
    with pytest.raises(StoreCorrupt) as exc:
        fresh.names()
    assert str(_index(store)) in str(exc.value)
    assert "cell skills store recover" in str(exc.value)
    with pytest.raises(StoreCorrupt):
        fresh.put(_jp("a", 0.0), expected_version=2)
    with pytest.raises(StoreCorrupt):
        fresh.get("a")
    assert _index(store).read_bytes() == bad          # never replaced by an empty store
    assert {p for p, _ in fresh.check()} == {_index(store)}
    assert fresh.recover().repaired == [_index(store)]
    # Rebuilt from the history: the newest acknowledged write (a at version 2) is kept.
    assert fresh.names() == ["a", "b"]
    assert fresh.get("a").version == 2 and fresh.get("a").payload == {"q": [3.0]}
    assert list(_index(store).parent.glob("*.json.corrupt-*"))
    assert fresh.check() == []
    assert fresh.put(_jp("c", 0.0)).version == 1
    assert fresh.put(_jp("a", 5.0), expected_version=2).version == 3


def test_wrong_document_schema_is_store_corrupt(store: SkillStore) -> None:
    data = json.loads(_index(store, "b").read_bytes())
    del data["skills"]["b"]["version"]
    _index(store, "b").write_bytes(json.dumps(data).encode())
    with pytest.raises(StoreCorrupt, match="'b'.*layout"):
        SkillStore(store.path).get("b")
    assert SkillStore(store.path).get("a").version == 2


def test_unknown_kind_in_file_is_store_corrupt(store: SkillStore) -> None:
    data = json.loads(_index(store, "b").read_bytes())
    data["skills"]["b"]["body"]["kind"] = "hologram"
    _index(store, "b").write_bytes(json.dumps(data).encode())
    with pytest.raises(StoreCorrupt, match="unknown kind 'hologram'"):
        SkillStore(store.path).get("b")


def test_newer_format_is_refused(store: SkillStore) -> None:
    raw = _index(store).read_bytes().replace(b'"_format":1', b'"_format":99', 1)
    _index(store).write_bytes(raw)
    with pytest.raises(StoreCorrupt, match="format 99"):
        SkillStore(store.path).names()


def test_missing_index_with_backup_is_not_an_empty_store(store: SkillStore) -> None:
    _index(store).unlink()
    fresh = SkillStore(store.path)
    with pytest.raises(StoreCorrupt, match="missing"):
        fresh.put(_jp("z", 0.0))
    assert fresh.recover().repaired == [_index(store)]
    assert fresh.names() == ["a", "b"]
    assert fresh.get("a").version == 2


def test_damaged_history_file_recovers(store: SkillStore) -> None:
    store.put(_jp("a", 4.0), expected_version=2)
    hist = store.db.file_path(history_file("skills", "a"))
    hist.write_bytes(b'{"_write_id":"x"')
    with pytest.raises(StoreCorrupt, match=str(hist.name)):
        SkillStore(store.path).history("a")
    with pytest.raises(StoreCorrupt):
        SkillStore(store.path).put(_jp("a", 9.0), expected_version=3)
    assert SkillStore(store.path).recover().repaired == [hist]
    # The last good copy (versions 1, 2) and the current version 3 from the shard.
    assert [h.version for h in store.history("a")] == [1, 2]
    assert store.get("a").version == 3


def test_shard_without_backup_is_rebuilt_from_the_history(tmp_path: Path) -> None:
    s = SkillStore(tmp_path / "s")
    s.put(_jp("a", 1.0))
    assert not backup_path(_index(s)).exists()
    _index(s).write_bytes(b"{")
    assert s.recover().repaired == [_index(s)]
    assert s.get("a").version == 1 and s.get("a").payload == {"q": [1.0]}


def test_tampered_or_missing_blob(store: SkillStore) -> None:
    blob = store.path / "skills.blobs" / f"{store.table.get('b').blobs['payload']['sha256']}.json"
    blob.write_bytes(b'{"q":[2.5]}')
    with pytest.raises(StoreCorrupt, match="damaged"):
        store.get("b")
    blob.unlink()
    with pytest.raises(StoreCorrupt, match="missing"):
        store.get("b")
    assert store.get("a").payload == {"q": [3.0]}


def test_atomic_write_keeps_last_good_copy(tmp_path: Path) -> None:
    path = tmp_path / "t.json"
    atomic_write(path, encode_tables({"t": {"1": {"v": 1}}}))
    assert not backup_path(path).exists()
    atomic_write(path, encode_tables({"t": {"1": {"v": 2}}}))
    assert decode_tables(backup_path(path).read_bytes(), path) == {"t": {"1": {"v": 1}}}
    assert decode_tables(path.read_bytes(), path) == {"t": {"1": {"v": 2}}}
    assert os.stat(path).st_mode & 0o777 == 0o644
    assert not list(tmp_path.glob(".tmp-*"))


def test_orphan_temp_files_are_removed(tmp_path: Path) -> None:
    (tmp_path / ".tmp-abc.json").write_text("{")
    (tmp_path / "keep.json").write_text("{}")
    assert remove_orphans(tmp_path) == 1
    assert [p.name for p in tmp_path.iterdir()] == ["keep.json"]


def test_failed_commit_changes_nothing(store: SkillStore) -> None:
    before = _index(store).read_bytes()
    with pytest.raises(RuntimeError, match="boom"), store.db.transaction() as tx:
        tx.table("skills", "skills").truncate()
        raise RuntimeError("boom")
    assert _index(store).read_bytes() == before
    assert store.names() == ["a", "b"]
    with pytest.raises(RuntimeError, match="read-only"), store.db.snapshot() as snap:
        snap.table("skills", "skills").truncate()
