"""Writer processes for the store's concurrency and crash tests (run as a script).

    python _store_worker.py race STORE WORKER ROUNDS GO  # waits for file GO, then prints a
                                                         # JSON report on stdout
    python _store_worker.py crash STORE WORKER ACKFILE   # writes until killed
    python _store_worker.py hold STORE SECONDS           # holds the store lock
"""

from __future__ import annotations

import json
import os
import sys
import time

from engine.errors import Conflict, NotFound
from engine.store import Skill, SkillStore


def _payload(worker: int, i: int, attempt: int) -> dict[str, list[float]]:
    return {"q": [float(worker), float(i), float(attempt), 0.125]}


def race(path: str, worker: int, rounds: int, go: str) -> None:
    """``rounds`` acknowledged writes, alternating the shared skill and this worker's own one;
    each lost race (Conflict) is retried after re-reading. All workers start together: each
    prints ``ready`` and waits for the file ``go``."""
    store = SkillStore(path, lock_timeout=60.0)
    print("ready", flush=True)
    while not os.path.exists(go):
        time.sleep(0.001)
    acks: list[dict[str, object]] = []
    conflicts = 0
    other_errors: list[str] = []
    for i in range(rounds):
        name = "shared" if i % 2 == 0 else f"own_{worker}"
        attempt = 0
        while True:
            try:
                expected = store.get(name).version
            except NotFound:
                expected = None
            payload = _payload(worker, i, attempt)
            try:
                stored = store.put(Skill(name, "joint_pose", payload), expected)
            except Conflict:
                conflicts += 1
                attempt += 1
                continue
            except Exception as exc:  # noqa: BLE001 - reported to the test, which fails
                other_errors.append(repr(exc))
                break
            acks.append({"name": name, "version": stored.version, "payload": payload})
            break
    print(json.dumps({"acks": acks, "conflicts": conflicts, "errors": other_errors}))


def crash(path: str, worker: int, ack_file: str) -> None:
    """Write for ever (overwrites, new skills, deletes and undeletes); after every
    acknowledged write append ``name version counter`` to ``ack_file``."""
    store = SkillStore(path, lock_timeout=60.0)
    counter = 0
    with open(ack_file, "a", encoding="utf-8") as acks:
        while True:
            counter += 1
            name = f"w{worker}_{counter % 3}"
            payload = {"q": [float(worker), float(counter), float(os.getpid())]}
            try:
                expected = store.get(name).version
            except NotFound:
                expected = None
            try:
                stored = store.put(Skill(name, "joint_pose", payload), expected)
            except NotFound:
                continue
            acks.write(f"{name} {stored.version} {worker} {counter} {os.getpid()}\n")
            acks.flush()
            if counter % 7 == 0:
                store.delete(name)
                store.undelete(name)


def hold(path: str, seconds: float) -> None:
    """Take the store lock, say so on stdout, and keep it."""
    store = SkillStore(path)
    with store.db.transaction():
        print("locked", flush=True)
        time.sleep(seconds)


if __name__ == "__main__":
    mode = sys.argv[1]
    if mode == "race":
        race(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5])
    elif mode == "crash":
        crash(sys.argv[2], int(sys.argv[3]), sys.argv[4])
    elif mode == "hold":
        hold(sys.argv[2], float(sys.argv[3]))
    else:
        raise SystemExit(f"unknown mode {mode}")
