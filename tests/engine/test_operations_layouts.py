"""Accepting a layout (engine.operations.layouts): a versioned document in the store with who,
when and which job, the history kept, only single valid layouts accepted."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from engine.behaviours import control
from engine.errors import BadInput, NotFound
from engine.jobs import JobQueue, figure, summary_text
from engine.operations.layouts import (
    LayoutFollower,
    accept,
    accept_job,
    accepted,
    applied,
    check_layout,
    current,
    history,
    job_solution,
)
from engine.store import SkillStore, VersionedTable

LAYOUT = {"status": "optimal", "objective": 0.5, "max_violation": 1e-12,
          "hexapods": [{"name": "H1", "base": [0.1, 0.2, 0.0, 0.0, 0.0, 0.3]}],
          "workpieces": [], "margins": {"legs": 0.01}}


@pytest.fixture()
def store(tmp_path: Path) -> SkillStore:
    return SkillStore(tmp_path / "store")


def _stamp(who: str, when: str) -> Any:
    return lambda: (who, when)


def _finish(store: SkillStore, kind: str, result: dict[str, Any], label: str = "p.yaml") -> str:
    queue = JobQueue(store.db)
    job = queue.submit(kind, {"problem": {}}, label=label)
    claim = queue.pick("test-worker")
    assert claim is not None
    queue.finish(claim, "succeeded", result=result)
    return job.id


def test_nothing_is_accepted_in_a_new_workspace(store: SkillStore) -> None:
    assert accepted(store) is None and current(store) is None and history(store) == []


def test_accepting_a_job_stores_a_new_version_and_keeps_the_old(store: SkillStore) -> None:
    first = _finish(store, "layout", LAYOUT, "cell-a.yaml")
    better = {**LAYOUT, "objective": 0.25,
              "hexapods": [{"name": "H1", "base": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]}]}
    second = _finish(store, "layout_multistart", {"status": "optimal", "solution": better},
                     "cell-b.yaml")
    one = accept_job(store, first, stamp=_stamp("ana@cell", "2026-01-02T03:04:05Z"))
    assert (one.version, one.job, one.kind, one.label) == (1, first, "layout", "cell-a.yaml")
    assert (one.accepted_by, one.accepted_at) == ("ana@cell", "2026-01-02T03:04:05Z")
    assert accepted(store) == (1, LAYOUT)
    two = accept_job(store, second, stamp=_stamp("bo@cell", "2026-01-03T00:00:00Z"))
    assert two.version == 2 and accepted(store) == (2, better)
    assert [(v.version, v.job, v.accepted_by, v.solution) for v in history(store)] == [
        (1, first, "ana@cell", LAYOUT), (2, second, "bo@cell", better)]
    # the document is an ordinary versioned entry of the store (what `cell` reads back)
    rec = VersionedTable(store.db, "layouts", _stamp("", "")).get("accepted")
    assert rec.version == 2 and rec.body["job"] == second and rec.body["objective"] == 0.25
    again = accept(store, LAYOUT)                    # accepted from elsewhere: no job
    assert (again.version, again.job, again.kind) == (3, "", "")


def test_only_a_single_valid_layout_is_accepted(store: SkillStore) -> None:
    batch = _finish(store, "layout_batch", {"problems": 1, "results": [LAYOUT]})
    none = _finish(store, "layout_multistart", {"status": "no_valid_start", "solution": None})
    bad = _finish(store, "layout", {**LAYOUT, "status": "infeasible", "max_violation": 0.02})
    for job, words in ((batch, "holds no single layout"), (none, "holds no single layout"),
                       (bad, "status 'infeasible'")):
        with pytest.raises(BadInput, match=words):
            accept_job(store, job)
    with pytest.raises(NotFound):
        accept_job(store, "no-such-job")
    queue = JobQueue(store.db)
    queued = queue.submit("layout", {"problem": {}})
    with pytest.raises(NotFound, match="no result"):
        accept_job(store, queued.id)
    assert accepted(store) is None                   # nothing was written
    with pytest.raises(BadInput, match="with hexapods"):
        check_layout(["not", "a", "layout"])
    with pytest.raises(BadInput, match="violation"):
        check_layout({**LAYOUT, "max_violation": None})


def test_job_solution_of_every_kind() -> None:
    assert job_solution("layout", LAYOUT) is LAYOUT
    assert job_solution("layout_multistart", {"solution": LAYOUT}) is LAYOUT
    assert job_solution("layout_multistart", {"solution": None}) is None
    assert job_solution("layout_batch", {"results": [LAYOUT]}) is None
    assert job_solution("layout_search", {"rows": []}) is None


def test_the_follower_applies_a_new_version_when_idle_and_waits_for_a_run(
        store: SkillStore) -> None:
    """The cell server's side (issue 13), with a rebuild that records what it was given."""
    built: list[dict[str, Any]] = []
    answers = [True]

    def rebuild(solution: dict[str, Any]) -> bool:
        built.append(solution)
        return answers[0]

    follower = LayoutFollower(store, "cell-a", None, rebuild)
    assert [(a.cell, a.version, a.state) for a in applied(store.db)] == [("cell-a", None,
                                                                           "applied")]
    assert follower.check() is None and built == []           # nothing accepted yet
    accept(store, LAYOUT)
    assert follower.check() == "applied" and built == [LAYOUT]
    assert (follower.version, applied(store.db)[0].state) == (1, "applied")
    assert follower.check() is None                           # applied once
    # a run holds the cell: the next version waits for it, then is applied
    run = control.new_run_id()
    control.acquire(store.db, "cell-a", run, "b", {}, lease=60.0)
    accept(store, {**LAYOUT, "objective": 0.4})
    assert follower.check() == "pending" and len(built) == 1
    [rec] = applied(store.db)
    assert (rec.state, rec.target, rec.waiting_for, rec.version) == ("pending", 2,
                                                                     f"run {run}", 1)
    control.release(store.db, "cell-a", run, {"status": "finished"})
    answers[0] = False                                        # a client's motion runs
    assert follower.check() == "pending" and applied(store.db)[0].waiting_for == "a motion"
    answers[0] = True
    assert follower.check() == "applied" and applied(store.db)[0].version == 2


def test_the_follower_reports_a_layout_that_does_not_fit(store: SkillStore) -> None:
    def rebuild(solution: dict[str, Any]) -> bool:
        raise BadInput("hexapods.solution: the layout places hexapods ['H1']")

    follower = LayoutFollower(store, "cell-a", None, rebuild)
    accept(store, LAYOUT)
    assert follower.check() == "failed"
    [rec] = applied(store.db)
    assert (rec.state, rec.version, rec.target) == ("failed", None, 1)
    assert rec.reason.startswith("hexapods.solution: the layout places")
    assert follower.check() is None                           # not retried for that version


def test_figures_keep_three_significant_digits() -> None:
    assert [figure(v) for v in (0.0014815866979187328, 0.0, 1234.5, None, 7, True)] == [
        "0.00148", "0", "1.23e+03", "-", "7", "True"]
    assert summary_text({"status": "optimal", "objective": 0.0014815866979187328,
                         "max_violation": 0.0}) == \
        "status optimal, objective 0.00148, max violation 0"
