"""The store's change stamp: one small read tells a watcher (the cell server) whether any
process committed a write since it last looked."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from engine.store import Database
from engine.store.repair import recover_store

_WRITE = """
import sys
from engine.store import Database
with Database(sys.argv[1]).transaction() as tx:
    tx.table("notes", "notes", keyed=False).insert({"n": 1})
"""


def test_every_committed_write_bumps_the_stamp_and_nothing_else_does(tmp_path: Path) -> None:
    db = Database(tmp_path / "store")
    assert db.change_stamp() == 0
    stamps = []
    for n in range(3):
        with db.transaction() as tx:
            tx.table("notes", "notes", keyed=False).insert({"n": n})
        stamps.append(db.change_stamp())
    assert stamps == sorted(set(stamps)) and stamps[0] > 0
    with db.transaction() as tx:                        # reads only
        tx.keys("notes", "notes")
    with db.snapshot() as tx:
        tx.table("notes", "notes", keyed=False).all()
    with pytest.raises(RuntimeError), db.transaction() as tx:   # rolled back
        tx.table("notes", "notes", keyed=False).insert({"n": 9})
        raise RuntimeError("abort")
    assert db.change_stamp() == stamps[-1]
    assert not list((tmp_path / "store").glob(".tmp-*"))


def test_a_write_by_another_process_is_seen(tmp_path: Path) -> None:
    watcher = Database(tmp_path / "store")
    before = watcher.change_stamp()
    subprocess.run([sys.executable, "-c", _WRITE, str(tmp_path / "store")], check=True,
                   timeout=60)
    assert watcher.change_stamp() > before


def test_recovering_a_damaged_file_bumps_the_stamp(tmp_path: Path) -> None:
    db = Database(tmp_path / "store")
    for n in range(2):      # the second write keeps the first as the last good copy
        with db.transaction() as tx:
            tx.table("notes", "notes", keyed=False).insert({"n": n})
    before = db.change_stamp()
    db.file_path("notes").write_text("{ not json")
    assert recover_store(db).repaired == [db.file_path("notes")]
    assert db.change_stamp() > before
