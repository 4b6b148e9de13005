"""Several real processes writing one store: no lost update, gapless versions, StoreBusy."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from engine.errors import StoreBusy
from engine.store import Skill, SkillStore
from engine.store.records import current_file

WORKER = Path(__file__).with_name("_store_worker.py")
N_WORKERS = 4
ROUNDS = 100


def _all_versions(store: SkillStore, name: str) -> dict[int, dict[str, object]]:
    versions = {s.version: store.get(name, s.version).payload for s in store.history(name)}
    current = store.get(name)
    versions[current.version] = current.payload
    return versions


def test_four_processes_overwriting_lose_nothing(tmp_path: Path) -> None:
    path = tmp_path / "store"
    go = tmp_path / "go"
    procs = [subprocess.Popen([sys.executable, str(WORKER), "race", str(path), str(w),
                               str(ROUNDS), str(go)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for w in range(N_WORKERS)]
    for p in procs:  # start together, so that the shared skill is contended
        assert p.stdout is not None and p.stdout.readline().strip() == "ready"
    go.touch()
    # A reader polls the files while the writers run: every read parses.
    reader = SkillStore(path)
    reads = 0
    while any(p.poll() is None for p in procs):
        if path.exists():
            for name in reader.names():
                reader.get(name)
            reads += 1
        time.sleep(0.01)
    reports = []
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
        reports.append(json.loads(out.splitlines()[-1]))
    assert all(not r["errors"] for r in reports), [r["errors"] for r in reports]
    assert reads > 0

    store = SkillStore(path)
    assert store.check() == []
    acks = [a for r in reports for a in r["acks"]]
    assert len(acks) == N_WORKERS * ROUNDS
    by_name: dict[str, list[dict[str, object]]] = {}
    for a in acks:
        by_name.setdefault(str(a["name"]), []).append(a)
    assert set(store.names()) == {"shared", *(f"own_{w}" for w in range(N_WORKERS))}
    for name, name_acks in by_name.items():
        versions = _all_versions(store, name)
        # Gapless: versions 1..N, one per acknowledged write, none invented.
        assert sorted(versions) == list(range(1, len(name_acks) + 1)), name
        acked_versions = sorted(int(str(a["version"])) for a in name_acks)
        assert acked_versions == list(range(1, len(name_acks) + 1)), name
        # Every acknowledged write is the current entry or in its history, unchanged.
        for a in name_acks:
            assert versions[int(str(a["version"]))] == a["payload"]
    # Losing a race is a Conflict, retried: the shared skill saw contention.
    assert sum(r["conflicts"] for r in reports) > 0


def test_lock_held_elsewhere_is_store_busy(tmp_path: Path) -> None:
    path = tmp_path / "store"
    SkillStore(path).put(Skill("a", "joint_pose", {"q": [0.0]}))
    holder = subprocess.Popen([sys.executable, str(WORKER), "hold", str(path), "20"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None
        assert holder.stdout.readline().strip() == "locked"
        store = SkillStore(path, lock_timeout=0.2)
        shard = store.db.file_path(current_file("skills", "b"))
        before = shard.read_bytes() if shard.exists() else None
        with pytest.raises(StoreBusy, match="busy"):
            store.put(Skill("b", "joint_pose", {"q": [1.0]}))
        # Reads do not need the lock.
        assert store.get("a").payload == {"q": [0.0]}
        assert (shard.read_bytes() if shard.exists() else None) == before
    finally:
        holder.kill()
        holder.wait()
    # The OS released the killed holder's lock.
    assert SkillStore(path, lock_timeout=5).put(Skill("b", "joint_pose", {"q": [1.0]})).version \
        == 1
