"""Accepting a layout (engine.operations.layouts): a versioned document in the store with who,
when and which job, the history kept, only single valid layouts accepted."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from engine.errors import BadInput, NotFound
from engine.jobs import JobQueue
from engine.operations.layouts import (
    accept,
    accept_job,
    accepted,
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
