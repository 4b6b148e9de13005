"""Accepting a fixture layout: the cell's hexapod layout is a versioned document in the store.

The operator accepts the layout a job found (the Jobs screen's ``a``, ``cell layout accept
JOB``): :func:`accept_job` stores the job's layout solution as a new version of the entry
``"accepted"`` of the versioned table ``"layouts"`` (:class:`engine.store.VersionedTable`),
with who accepted it and when (``written_by``/``written_at``) and which job it came from.
Earlier versions stay in its history. The operator's ``cell.yaml`` is never touched: the cell
server builds the hexapods from :func:`accepted` when there is one (through
``sim.cell.config.with_solution``), else from ``cell.yaml``'s ``hexapods.solution``.

Only one valid layout can be accepted: a solution mapping
(``sim.layout.solution.LayoutSolution.to_dict``) with status ``optimal`` and every margin
within :data:`FEASIBILITY_TOL`. A batch or a search holds no single layout; a multi-start
holds its best start's (:func:`job_solution`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from engine.errors import BadInput, NotFound
from engine.jobs import JobQueue
from engine.provenance import write_stamp
from engine.store import Record, SkillStore, VersionedTable

from .layout_jobs import LAYOUT, LAYOUT_MULTISTART

__all__ = ["FEASIBILITY_TOL", "KEY", "TABLE", "AcceptedLayout", "accept", "accept_job",
           "accepted", "check_layout", "current", "history", "job_solution"]

#: Versioned table of accepted layouts, and the key of the cell's layout in it.
TABLE, KEY = "layouts", "accepted"
#: Largest margin violation (m or rad) of a layout that can be accepted.
FEASIBILITY_TOL = 1e-8
_BLOB = "solution"


@dataclass(frozen=True)
class AcceptedLayout:
    """One accepted version of the cell's layout.

    Attributes
    ----------
    version : int
        1, 2, ... (every accept is a new version).
    job, kind, label : str
        The job it came from ("" when accepted from elsewhere), its kind and label.
    accepted_by, accepted_at : str
        ``user@host`` and UTC ISO 8601 time of the accept.
    solution : dict
        The layout solution mapping.
    """

    version: int
    job: str
    kind: str
    label: str
    accepted_by: str
    accepted_at: str
    solution: dict[str, Any]


def _table(store: SkillStore, stamp: Callable[[], tuple[str, str]] = write_stamp
           ) -> VersionedTable:
    return VersionedTable(store.db, TABLE, stamp, noun="layout")


def job_solution(kind: str, result: dict[str, Any]) -> dict[str, Any] | None:
    """The layout solution a job of ``kind`` produced (the one accepting it would store), None
    when its result is not one layout (a batch, a search, a multi-start without a valid
    start)."""
    if kind == LAYOUT:
        return result
    if kind == LAYOUT_MULTISTART:
        solution = result.get("solution")
        return solution if isinstance(solution, dict) else None
    return None


def check_layout(solution: Any) -> None:
    """Raise :class:`BadInput` unless ``solution`` is a valid layout (see the module docstring).
    """
    if not isinstance(solution, dict) or not isinstance(solution.get("hexapods"), list):
        raise BadInput(f"Expected a layout solution (a mapping with hexapods), got "
                       f"{type(solution).__name__}")
    status, violation = solution.get("status"), solution.get("max_violation")
    if status != "optimal" or not isinstance(violation, int | float) \
            or not violation <= FEASIBILITY_TOL:
        raise BadInput(f"Expected a valid layout (status optimal, violation <= "
                       f"{FEASIBILITY_TOL:g}), got status {status!r}, violation {violation!r}; "
                       "accept a layout job that found a valid layout")


def accept(store: SkillStore, solution: dict[str, Any], *, job: str = "", kind: str = "",
           label: str = "", stamp: Callable[[], tuple[str, str]] = write_stamp
           ) -> AcceptedLayout:
    """Store ``solution`` as the cell's new layout version.

    Raises
    ------
    BadInput
        When it is not a valid layout (:func:`check_layout`).
    """
    check_layout(solution)
    body = {"job": job, "kind": kind, "label": label, "status": solution["status"],
            "objective": solution.get("objective")}
    rec = _table(store, stamp).put(KEY, body, {_BLOB: solution}, overwrite=True)
    return _accepted(rec, solution)


def accept_job(store: SkillStore, job_id: str, *,
               stamp: Callable[[], tuple[str, str]] = write_stamp) -> AcceptedLayout:
    """Accept the layout job ``job_id`` found (a unique prefix is enough).

    Raises
    ------
    NotFound
        No such job, or it has no result (not succeeded).
    BadInput
        Its result holds no single layout, or not a valid one.
    """
    queue = JobQueue(store.db)
    job = queue.get(job_id)
    solution = job_solution(job.kind, queue.result(job.id))
    if solution is None:
        raise BadInput(f"job {job.id} ({job.kind}) holds no single layout to accept; accept a "
                       f"{LAYOUT} job or a {LAYOUT_MULTISTART} job with a valid start")
    return accept(store, solution, job=job.id, kind=job.kind, label=job.label, stamp=stamp)


def _accepted(rec: Record, solution: dict[str, Any]) -> AcceptedLayout:
    return AcceptedLayout(rec.version, str(rec.body.get("job", "")),
                          str(rec.body.get("kind", "")), str(rec.body.get("label", "")),
                          rec.written_by, rec.written_at, solution)


def current(store: SkillStore) -> AcceptedLayout | None:
    """The cell's accepted layout, None when none was ever accepted."""
    table = _table(store)
    with store.db.snapshot() as tx:
        rec = table.find(tx, KEY)
        if rec is None:
            return None
        return _accepted(rec, table.read_blob(rec, _BLOB, tx))


def accepted(store: SkillStore) -> tuple[int, dict[str, Any]] | None:
    """``(version, solution mapping)`` of the cell's accepted layout, None when there is none
    (the cell then uses ``cell.yaml``'s ``hexapods.solution``)."""
    layout = current(store)
    return None if layout is None else (layout.version, layout.solution)


def history(store: SkillStore) -> list[AcceptedLayout]:
    """Every accepted version, oldest first (the current one last)."""
    table = _table(store)
    try:
        old = table.history(KEY)
    except NotFound:
        return []
    layouts = [_accepted(rec, table.read_blob(rec, _BLOB)) for rec in old]
    now = current(store)
    return layouts + ([] if now is None else [now])
