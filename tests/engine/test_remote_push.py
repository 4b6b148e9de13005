"""Push: the cell server publishes device state, device and wrist events and store changes to
its subscribers through the real socket (issue 12, part 3; house style habit 16)."""

from __future__ import annotations

import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from _remote_harness import Served, fake, serve, until

from engine.errors import BadInput, InterlockError
from engine.ports import MotionStatus, wait
from engine.remote import (
    EventsUpdate,
    StateUpdate,
    StoreUpdate,
    Update,
    WristUpdate,
)
from engine.remote.push import STATE_RATE
from engine.store import Database


class Inbox:
    """What one subscriber received, with the monotonic time of arrival."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.items: list[tuple[float, Update]] = []
        self.lost: list[str] = []

    def __call__(self, update: Update) -> None:
        with self.lock:
            self.items.append((time.monotonic(), update))

    def of(self, kind: type) -> list[tuple[float, Update]]:
        with self.lock:
            return [(t, u) for t, u in self.items if isinstance(u, kind)]


@pytest.fixture
def served(tmp_path: Path) -> Iterator[Served]:
    db = Database(tmp_path / "store")
    s = serve(tmp_path, mode="realtime", rate=1.0, store_stamp=db.change_stamp,
              store_every=0.05)
    yield s
    s.server.stop()


def test_a_state_change_by_one_client_reaches_another_within_200_ms(served: Served) -> None:
    inbox = Inbox()
    actor = served.client()
    viewer = served.client()
    sub = viewer.subscribe(inbox, topics=("state",))
    try:
        until(lambda: bool(inbox.of(StateUpdate)), 2.0, "the first state")
        first = inbox.of(StateUpdate)[0][1]
        assert isinstance(first, StateUpdate) and not first.reading.arm.gravity_compensation
        actor.arm.set_gravity_compensation(True)
        changed_at = time.monotonic()

        def seen() -> bool:
            return any(u.reading.arm.gravity_compensation for _, u in inbox.of(StateUpdate)
                       if isinstance(u, StateUpdate))

        until(seen, 2.0, "gravity compensation on the viewer's subscription")
        arrived = next(t for t, u in inbox.of(StateUpdate)
                       if isinstance(u, StateUpdate) and u.reading.arm.gravity_compensation)
        assert arrived - changed_at < 0.2
        n = len(inbox.of(StateUpdate))
        time.sleep(0.3)                        # nothing changes: nothing is published
        assert len(inbox.of(StateUpdate)) == n
    finally:
        sub.close()
        actor.close()
        viewer.close()


def test_state_updates_while_the_arm_moves_are_rate_limited(served: Served) -> None:
    inbox = Inbox()
    remote = served.client()
    sub = remote.subscribe(inbox, topics=("state",))
    try:
        q0 = np.asarray(remote.arm.state().q, dtype=float)
        t = np.linspace(0.0, 1.0, 11)
        motion = remote.arm.follow_joint_trajectory(t, q0 + np.outer(t, np.r_[0.3, np.zeros(6)]))
        t0 = time.monotonic()
        assert wait(motion, remote.clock, timeout=10.0) is MotionStatus.SUCCEEDED
        wall = time.monotonic() - t0
        time.sleep(0.1)
        moving = [u for _, u in inbox.of(StateUpdate) if isinstance(u, StateUpdate)]
        assert 5 <= len(moving) <= STATE_RATE * (wall + 0.2) + 2
        assert moving[-1].reading.arm.q[0] == pytest.approx(q0[0] + 0.3, abs=1e-6)
    finally:
        sub.close()
        remote.close()


def test_every_subscriber_sees_every_device_and_wrist_event(served: Served) -> None:
    inboxes = [Inbox(), Inbox()]
    remote = served.client()
    subs = [remote.subscribe(box, topics=("events", "wrist")) for box in inboxes]
    try:
        with pytest.raises(InterlockError):
            remote.rail.release_brakes()        # refused: an event
        for which in ("button_a", "button_b", "switch1"):
            fake(served).press(which)           # the operator's hand on the served cell

        def wrist(box: Inbox) -> list[str]:
            return [e.input for _, u in box.of(WristUpdate) if isinstance(u, WristUpdate)
                    for e in u.events]

        def kinds(box: Inbox) -> list[str]:
            return [e.kind for _, u in box.of(EventsUpdate) if isinstance(u, EventsUpdate)
                    for e in u.events]

        for box in inboxes:
            until(lambda b=box: len(wrist(b)) == 3 and bool(kinds(b)), 2.0, "the events")
        assert wrist(inboxes[0]) == wrist(inboxes[1]) == ["button_a", "button_b", "switch1"]
        assert kinds(inboxes[0]) == kinds(inboxes[1])
        assert remote.wrist.poll()[-1].input == "switch1"   # polling clients see them too
    finally:
        for s in subs:
            s.close()
        remote.close()


_WRITE = """
import sys
from engine.store import Database
with Database(sys.argv[1]).transaction() as tx:
    tx.table("notes", "notes", keyed=False).insert({"by": "another process"})
"""


def test_a_store_write_by_another_process_reaches_the_subscriber(served: Served,
                                                                 tmp_path: Path) -> None:
    inbox = Inbox()
    remote = served.client()
    sub = remote.subscribe(inbox, topics=("store",))
    try:
        until(lambda: bool(inbox.of(StoreUpdate)), 2.0, "the first stamp")
        before = inbox.of(StoreUpdate)[-1][1]
        subprocess.run([sys.executable, "-c", _WRITE, str(tmp_path / "store")], check=True,
                       timeout=60)
        written = time.monotonic()
        until(lambda: len(inbox.of(StoreUpdate)) >= 2, 2.0, "the store change")
        arrived, after = inbox.of(StoreUpdate)[-1]
        assert isinstance(before, StoreUpdate) and isinstance(after, StoreUpdate)
        assert after.stamp != before.stamp
        assert after.stamp == Database(tmp_path / "store").change_stamp()
        assert arrived - written < 0.5
    finally:
        sub.close()
        remote.close()


def test_a_subscriber_that_goes_away_is_dropped_and_the_others_go_on(served: Served) -> None:
    stays, leaves = Inbox(), Inbox()
    remote = served.client()
    keep = remote.subscribe(stays, topics=("events",))
    gone = served.raw()                           # subscribes, then vanishes without a word
    gone.send((1, "subscribe", (("events",),)))
    assert gone.receive()[1] == "ok"
    closing = remote.subscribe(leaves, topics=("events",))
    try:
        until(lambda: served.server.stats()["subscribers"] == 3, 2.0, "three subscribers")
        gone.close()
        closing.close()
        until(lambda: served.server.stats()["subscribers"] == 1, 3.0, "the others dropped")
        with pytest.raises(InterlockError):
            remote.rail.release_brakes()
        until(lambda: bool(stays.of(EventsUpdate)), 2.0, "the event on the one that stayed")
        assert not leaves.of(EventsUpdate) and keep.active and not keep.lost
    finally:
        keep.close()
        remote.close()


def test_a_stopping_server_ends_the_subscription_with_a_reason(served: Served) -> None:
    lost: list[str] = []
    remote = served.client()
    sub = remote.subscribe(Inbox(), ("state",), on_lost=lost.append)
    try:
        served.server.stop()
        until(lambda: bool(lost), 3.0, "on_lost")
        assert "closed the subscription" in lost[0] and sub.lost == lost[0]
        assert not sub.active
    finally:
        sub.close()
        remote.close()


def test_closing_the_client_ends_its_subscriptions(served: Served) -> None:
    remote = served.client()
    sub = remote.subscribe(Inbox(), "events")
    until(lambda: served.server.stats()["subscribers"] == 1, 2.0, "the subscriber")
    remote.close()
    assert not sub.active and sub.lost == ""            # ended on purpose: not "lost"
    until(lambda: served.server.stats()["subscribers"] == 0, 3.0, "the subscriber dropped")


def test_unknown_topics_are_refused(served: Served) -> None:
    with served.client() as remote:
        with pytest.raises(BadInput, match="Expected topics among"):
            remote.subscribe(Inbox(), topics=("weather",))
        raw = served.raw()
        raw.send((1, "subscribe", (("weather",),)))
        _, status, error = raw.receive()
        assert status == "err" and isinstance(error, BadInput)
        raw.close()
