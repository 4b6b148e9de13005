"""Job queue semantics with a manual clock: submit, pick, lease, heartbeat, expiry -> requeue,
exactly-once completion fenced by the attempt number, cancel, progress throttling."""

from __future__ import annotations

from pathlib import Path

import pytest

from engine.clock import ManualClock
from engine.errors import BadInput, NotFound
from engine.jobs import (
    MAX_PROGRESS,
    Job,
    JobCancelled,
    JobContext,
    JobQueue,
    LeaseLost,
    progress_record,
)
from engine.store import Database


@pytest.fixture()
def clock() -> ManualClock:
    return ManualClock(1_800_000_000.0)


@pytest.fixture()
def queue(tmp_path: Path, clock: ManualClock) -> JobQueue:
    return JobQueue(Database(tmp_path / "store"), clock=clock.now)


def test_submit_list_show_params(queue: JobQueue) -> None:
    job = queue.submit("layout", {"starts": 3}, label="a.yaml", submitted_by="op@cell")
    assert job.state == "queued" and job.attempt == 0 and not job.has_result
    assert [j.id for j in queue.list_jobs()] == [job.id]
    assert queue.list_jobs(["running"]) == []
    assert queue.get(job.id[:12]) == job  # a unique prefix is enough
    assert queue.params(job.id) == {"starts": 3}
    assert Job.from_dict(job.to_dict()) == job
    assert [e["event"] for e in queue.events(job.id)] == ["submitted"]
    with pytest.raises(NotFound):
        queue.get("nope")
    with pytest.raises(BadInput):
        queue.submit("layout", {"x": float("nan")})


def test_pick_is_fifo_and_filters_kinds(queue: JobQueue, clock: ManualClock) -> None:
    a = queue.submit("layout", {})
    clock.advance(1)
    b = queue.submit("search", {})
    clock.advance(1)
    c = queue.submit("layout", {})
    first = queue.pick("w1", kinds=["layout"])
    second = queue.pick("w1", kinds=["layout"])
    assert first is not None and second is not None
    assert (first.job_id, second.job_id) == (a.id, c.id)
    assert queue.pick("w1", kinds=["layout"]) is None
    assert queue.get(b.id).state == "queued"
    assert queue.get(a.id).state == "running" and queue.get(a.id).lease_owner == "w1"


def test_heartbeat_extends_the_lease(queue: JobQueue, clock: ManualClock) -> None:
    job = queue.submit("layout", {})
    claim = queue.pick("w1", lease=10.0)
    assert claim is not None
    for _ in range(5):
        clock.advance(8.0)
        assert queue.heartbeat(claim) is False
        assert queue.requeue_expired() == []
    assert queue.get(job.id).lease_expires == pytest.approx(clock.now() + 10.0)


def test_expired_lease_is_requeued_and_picked_again(queue: JobQueue,
                                                    clock: ManualClock) -> None:
    job = queue.submit("layout", {})
    assert queue.has_work()
    dead = queue.pick("w1", lease=5.0)
    assert dead is not None and not queue.has_work()
    clock.advance(5.1)
    assert queue.has_work()  # an expired lease is work, too
    claim = queue.pick("w2", lease=5.0)
    assert claim is not None and claim.job_id == job.id and claim.attempt == 2
    info = queue.get(job.id)
    assert [a["outcome"] for a in info.attempts] == ["lease_expired", None]
    assert [a["worker"] for a in info.attempts] == ["w1", "w2"]


def test_zombie_cannot_overwrite_a_newer_attempt(queue: JobQueue, clock: ManualClock) -> None:
    """Regression pin for fencing: the old attempt's heartbeat, progress and result are
    refused once the job was re-queued, and the job finishes exactly once."""
    job = queue.submit("layout", {})
    zombie = queue.pick("w1", lease=5.0)
    clock.advance(6.0)
    fresh = queue.pick("w2", lease=5.0)
    assert zombie is not None and fresh is not None
    for write in (lambda: queue.heartbeat(zombie),
                  lambda: queue.report(zombie, progress_record(clock.now(), iteration=1)),
                  lambda: queue.finish(zombie, "succeeded", result={"by": "zombie"})):
        with pytest.raises(LeaseLost):
            write()
    done = queue.finish(fresh, "succeeded", result={"by": "fresh"}, summary={"ok": True})
    assert done.state == "succeeded" and done.summary == {"ok": True}
    with pytest.raises(LeaseLost):
        queue.finish(fresh, "failed", error="twice")
    with pytest.raises(LeaseLost):
        queue.finish(zombie, "succeeded", result={"by": "zombie"})
    assert queue.result(job.id) == {"by": "fresh"}
    finished = [e for e in queue.events(job.id) if e["event"] == "finished"]
    assert len(finished) == 1 and finished[0]["attempt"] == 2


def test_late_heartbeat_before_anyone_picks_is_accepted(queue: JobQueue,
                                                        clock: ManualClock) -> None:
    queue.submit("layout", {})
    claim = queue.pick("w1", lease=5.0)
    assert claim is not None
    clock.advance(7.0)  # expired, but nobody re-queued it yet: still the holder
    queue.heartbeat(claim)
    assert queue.requeue_expired() == []


def test_too_many_lost_attempts_fail_the_job(queue: JobQueue, clock: ManualClock) -> None:
    job = queue.submit("layout", {}, max_attempts=2)
    for _ in range(2):
        assert queue.pick("w", lease=1.0) is not None
        clock.advance(2.0)
    assert queue.requeue_expired() == [job.id]
    info = queue.get(job.id)
    assert info.state == "failed" and "2 times" in (info.error or "")
    assert queue.pick("w") is None


def test_release_requeues_without_counting_a_loss(queue: JobQueue) -> None:
    job = queue.submit("layout", {}, max_attempts=1)
    claim = queue.pick("w1")
    assert claim is not None
    queue.release(claim)
    assert queue.get(job.id).state == "queued"
    again = queue.pick("w2")
    assert again is not None and again.attempt == 2
    with pytest.raises(LeaseLost):
        queue.heartbeat(claim)


def test_cancel_queued_and_running(queue: JobQueue, clock: ManualClock) -> None:
    first = queue.submit("layout", {})
    clock.advance(1.0)
    second = queue.submit("layout", {})
    claim = queue.pick("w")
    assert claim is not None and claim.job_id == first.id
    assert queue.cancel(second.id).state == "cancelled"  # queued: ends at once
    assert queue.pick("w") is None
    job = queue.cancel(first.id)  # running: only a request
    assert job.state == "running" and job.cancel_requested
    with pytest.raises(NotFound):
        queue.result(second.id)


def test_cancel_seen_by_heartbeat_and_progress(queue: JobQueue, clock: ManualClock) -> None:
    job = queue.submit("layout", {})
    claim = queue.pick("w")
    assert claim is not None
    ctx = JobContext(queue, claim, min_interval=0.2)
    ctx.report(iteration=1, objective=2.0)
    queue.cancel(job.id)
    assert queue.heartbeat(claim) is True
    clock.advance(0.3)
    with pytest.raises(JobCancelled):
        ctx.report(iteration=2, objective=1.0)
    queue.finish(claim, "cancelled", error="cancelled by the operator")
    assert queue.get(job.id).state == "cancelled"
    assert queue.cancel(job.id).state == "cancelled"  # finished: unchanged


def test_expired_lease_of_a_cancelled_job_cancels_it(queue: JobQueue,
                                                     clock: ManualClock) -> None:
    job = queue.submit("layout", {})
    assert queue.pick("w", lease=1.0) is not None
    queue.cancel(job.id)
    clock.advance(2.0)
    queue.requeue_expired()
    assert queue.get(job.id).state == "cancelled"


def test_progress_is_throttled_and_merged(queue: JobQueue, clock: ManualClock) -> None:
    job = queue.submit("layout", {})
    claim = queue.pick("w")
    assert claim is not None
    ctx = JobContext(queue, claim, min_interval=0.2)
    for k in range(100):  # 100 reports in 1 s of manual time -> about 5 writes
        ctx.report(iteration=k, objective=1.0 / (k + 1), violation=0.0,
                   message="start 1/1" if k == 50 else None)
        clock.advance(0.01)
    ctx.flush()
    history = queue.progress_history(job.id)
    assert 5 <= len(history) <= 7 and len(history) == ctx.writes
    assert history[-1]["iteration"] == 99
    assert any(r["message"] == "start 1/1" for r in history)  # merged into a later write
    latest = queue.get(job.id).progress
    assert latest is not None and latest["iteration"] == 99 and latest["attempt"] == 1


def test_progress_history_is_bounded(queue: JobQueue, clock: ManualClock,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    import engine.jobs.queue as q

    monkeypatch.setattr(q, "MAX_PROGRESS", 5)
    job = queue.submit("layout", {})
    claim = queue.pick("w")
    assert claim is not None
    for k in range(8):
        queue.report(claim, progress_record(clock.now(), iteration=k))
    assert [r["iteration"] for r in queue.progress_history(job.id)] == [3, 4, 5, 6, 7]
    assert MAX_PROGRESS >= 100


def test_progress_record_cleans_values() -> None:
    rec = progress_record(1.0, iteration=3, objective=float("inf"), violation=1e-3,
                          fraction=1.5)
    assert rec == {"t": 1.0, "iteration": 3, "objective": None, "violation": 1e-3,
                   "message": None, "fraction": 1.0}


def test_prune_removes_only_old_finished_jobs(queue: JobQueue, clock: ManualClock) -> None:
    old = queue.submit("layout", {})
    claim = queue.pick("w")
    assert claim is not None
    queue.finish(claim, "succeeded", result={"x": 1})
    waiting = queue.submit("layout", {})
    clock.advance(100.0)
    recent = queue.submit("layout", {})
    queue.cancel(recent.id)
    assert queue.prune(50.0) == [old.id]
    assert {j.id for j in queue.list_jobs()} == {waiting.id, recent.id}
    assert queue.progress_history(waiting.id) == []
    with pytest.raises(NotFound):
        queue.get(old.id)
