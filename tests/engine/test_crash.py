"""Writers killed with SIGKILL at random moments: the store always opens, nothing acknowledged
is lost, and the next writer cleans up after the dead ones."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from engine.store import SkillStore

WORKER = Path(__file__).with_name("_store_worker.py")
N_KILLS = 100
N_PARALLEL = 4


def _read_acks(ack_files: list[Path]) -> list[tuple[str, int, int, int]]:
    out = []
    for f in ack_files:
        if not f.exists():
            continue
        for line in f.read_text().splitlines(keepends=True):
            parts = line.split()
            if line.endswith("\n") and len(parts) == 5:  # a torn last line is not an ack
                out.append((parts[0], int(parts[1]), int(parts[2]), int(parts[3])))
    return out


def _check_store(path: Path, acks: list[tuple[str, int, int, int]]) -> None:
    store = SkillStore(path)
    assert store.check() == [], store.check()
    names = store.names()
    for name in names:
        store.get(name)
    for name, version, worker, counter in acks:
        payload = store.get(name, version).payload  # current, history or trash
        assert payload["q"][:2] == [float(worker), float(counter)], (name, version)


def _start(path: Path, worker: int, ack: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, str(WORKER), "crash", str(path), str(worker),
                             str(ack)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _size(path: Path) -> int:
    return path.stat().st_size if path.exists() else 0


def test_sigkilled_writers_lose_no_acknowledged_write(tmp_path: Path) -> None:
    rng = np.random.default_rng(20261214)
    path = tmp_path / "store"
    ack_files = [tmp_path / f"acks_{w}.txt" for w in range(N_PARALLEL)]
    kills = 0
    procs = {w: _start(path, w, ack_files[w]) for w in range(N_PARALLEL)}
    # A writer is killed a random 0-40 ms after its first acknowledged write, i.e. at a random
    # point of a later write (each takes a few ms), never while it is still starting up.
    size_at_start = {w: 0 for w in procs}
    writing_since: dict[int, float] = {}
    delays = {w: float(rng.uniform(0.0, 0.04)) for w in procs}
    deadline = time.monotonic() + 120.0
    while kills < N_KILLS:
        assert time.monotonic() < deadline, f"only {kills} kills in time"
        for w, proc in list(procs.items()):
            if proc.poll() is not None:
                _, err = proc.communicate()
                raise AssertionError(f"writer {w} died by itself: {err.decode()[-2000:]}")
            if w not in writing_since:
                if _size(ack_files[w]) > size_at_start[w]:
                    writing_since[w] = time.monotonic()
                continue
            if time.monotonic() - writing_since[w] < delays[w]:
                continue
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            kills += 1
            if kills % 25 == 0:
                _check_store(path, _read_acks(ack_files))
            size_at_start[w] = _size(ack_files[w])
            del writing_since[w]
            delays[w] = float(rng.uniform(0.0, 0.04))
            procs[w] = _start(path, w, ack_files[w])
        time.sleep(0.001)
    for proc in procs.values():
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    acks = _read_acks(ack_files)
    assert len(acks) > N_KILLS
    _check_store(path, acks)
    # Kills are not damage: a recovery finds nothing to repair and loses nothing.
    done = SkillStore(path).recover()
    assert done.repaired == [] and done.lost == [], done
    _check_store(path, acks)
    # The next writer removes temporary files the killed writers left behind.
    store = SkillStore(path)
    with store.db.transaction():
        pass
    assert list(path.rglob(".tmp-*")) == []
