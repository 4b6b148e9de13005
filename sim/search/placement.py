"""One placement of a layout search in simulation (thesis 3.2.2), and the search over a task map.

:func:`evaluate_placement` is the task of one placement (run in a pool's worker):

1. ``config`` -- the cell config with the component moved (:func:`placed_cell_config`);
2. the headless run, by the engine (:class:`HeadlessRun`, the composition passes
   :func:`engine.operations.search.evaluate`): build the cell (:func:`sim.cell.make_sim_cell`),
   teach the example skills (``teach: once`` on the current layout, once per worker and kept;
   ``teach: placement`` on this placement's cell), run the sequence, sample the joint
   positions at every control tick (:func:`joint_sampler`);
3. ``torques`` -- the total sum of torques (3.24, 3.25; :func:`sim.search.torque_sum`; the
   simulation reports no external wrench, so ``f_ext = 0``) of the executed trajectory, with
   the robot model kept warm in the worker.

A placement that fails (out of range, cannot reach, interlock, IK failure) is a row with its
reason and a short kind (:func:`sim.search.failure_kind`) for the heat maps. Each row also
carries the task's own CPU time (:func:`time.process_time`) and worker pid, from which the
benchmark derives load-independent parallel figures. :func:`search` evaluates every placement
of a :class:`~sim.search.SearchSpec` over a :class:`~sim.layout.tasks.TaskMap` and summarises
(:func:`sim.search.summarise`).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Callable, Mapping
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from engine.errors import BadInput
from engine.ports import Cell
from sim.layout.tasks import Cache, TaskMap, no_cache

from .metrics import torque_sum
from .report import failure_kind, summarise
from .spec import SearchSpec, placed_config, search_from_dict

__all__ = ["HeadlessRun", "RecordedRun", "evaluate_placement", "failed_row", "joint_sampler",
           "placed_cell_config", "placement_line", "preload", "robot_model", "search",
           "search_job", "search_params", "summarise_search"]

FloatArray = NDArray[np.float64]
#: Cache key of the robot model of (3.25) in a worker process.
ROBOT_MODEL_KEY = "robot_model"


class RecordedRun(Protocol):
    """What a headless run gives back (:class:`engine.operations.search.RecordedRun`)."""

    @property
    def ok(self) -> bool: ...
    @property
    def reason(self) -> str: ...
    @property
    def cycle_time(self) -> float | None: ...
    @property
    def t(self) -> FloatArray: ...
    @property
    def q(self) -> FloatArray: ...


class HeadlessRun(Protocol):
    """Builds a cell, teaches the example skills, runs a sequence and records the joints
    (:func:`engine.operations.search.evaluate`)."""

    def __call__(self, make_cell: Callable[[], Cell], sequence: str, *,
                 params: Mapping[str, Any], sample: Callable[[Cell], Callable[[], ArrayLike]],
                 teach_key: str = "", teach_on: Callable[[], Cell] | None = None
                 ) -> RecordedRun: ...


def robot_model() -> Any:
    """The Panda with the tool changer (:class:`sim.robot.RobotModel`) for (3.25)."""
    from sim.robot import RobotModel

    return RobotModel("tool_changer")


def preload(cache: Cache) -> None:
    """Pool initializer: import the simulation and build the robot model once per process."""
    import sim.cell  # noqa: F401

    cache(ROBOT_MODEL_KEY, robot_model)


def joint_sampler(cell: Cell) -> Callable[[], FloatArray]:
    """The arm's joint positions q (7,) [rad] of ``cell``, read straight from the simulation
    (a :class:`sim.cell.SimCell`; any other cell through its arm port)."""
    from sim.cell import SimCell

    if isinstance(cell, SimCell):
        return cell.joint_positions
    arm = cell.arm
    return lambda: np.asarray(arm.state().q, dtype=np.float64)


def _base_config(spec: SearchSpec) -> dict[str, Any]:
    from sim.cell.config import default_config_dict

    return spec.cell if spec.cell is not None else default_config_dict()


def placed_cell_config(spec: SearchSpec, offset: tuple[float, float]) -> Any:
    """The :class:`sim.cell.config.CellConfig` of the search's cell with its component moved
    by ``offset`` (m, world x/y); raises :class:`~engine.errors.BadInput` when it is out of
    range."""
    from sim.cell.config import parse_config

    base = parse_config(_base_config(spec)).to_dict()
    return parse_config(placed_config(base, spec.component, offset))


def _teach_key(base: dict[str, Any], seed: int) -> str:
    text = json.dumps(base, sort_keys=True, default=str)
    return f"{hashlib.sha1(text.encode()).hexdigest()}-{seed}"


def failed_row(item: dict[str, Any], reason: str) -> dict[str, Any]:
    """The row of a placement without a result (``reason``: why)."""
    return {"index": int(item["index"]), "offset": [float(v) for v in item["offset"]],
            "ok": False, "reason": reason, "failure": failure_kind(reason), "cycle_time": None,
            "torque_sum": None, "torque_integral": None, "samples": 0, "wall": 0.0, "cpu": 0.0,
            "pid": 0}


def evaluate_placement(item: dict[str, Any], *, run: HeadlessRun,
                       cache: Cache = no_cache) -> dict[str, Any]:
    """Task: simulate one placement (see the module docstring).

    Parameters
    ----------
    item : dict
        ``spec`` (:meth:`SearchSpec.to_dict`), ``offset`` [dx, dy] (m), ``index``.
    run : HeadlessRun
        The engine's headless run.
    cache : Cache
        Keeps the robot model warm in this process.

    Returns
    -------
    dict
        ``index``, ``offset``, ``ok``, ``reason`` (``"step or state: message"``, empty when
        ok), ``failure`` (:func:`sim.search.failure_kind`, empty when ok), ``cycle_time`` (s
        of cell time; up to the failure for a failed run), ``torque_sum`` (3.24) and
        ``torque_integral``, ``peak_torque``, ``samples``, ``wall`` (s), ``cpu`` (s of this
        process's CPU time spent on the task; a worker's first task includes teaching with
        ``teach: once``) and ``pid`` (the worker process).
    """
    from sim.cell import make_sim_cell

    wall0, cpu0 = time.perf_counter(), time.process_time()
    spec = search_from_dict(item["spec"])
    offset = (float(item["offset"][0]), float(item["offset"][1]))
    out = {**failed_row(item, ""), "pid": os.getpid()}
    model = cache(ROBOT_MODEL_KEY, robot_model)
    base = _base_config(spec)
    try:
        cfg = placed_cell_config(spec, offset)
    except Exception as exc:  # a placement out of range is a result
        out["reason"] = f"config: {type(exc).__name__}: {exc}"
    else:
        once = spec.teach == "once"
        rec = run(lambda: make_sim_cell(cfg, seed=spec.seed), spec.sequence,
                  params=spec.parameters, sample=joint_sampler,
                  teach_key=_teach_key(base, spec.seed) if once else "",
                  teach_on=(lambda: make_sim_cell(base, seed=spec.seed)) if once else None)
        out.update(reason=rec.reason, cycle_time=rec.cycle_time)
        if rec.cycle_time is not None:
            try:
                out.update(torque_sum(model, rec.t, rec.q))
                out["ok"] = bool(rec.ok)
            except Exception as exc:  # e.g. a trajectory the model rejects
                out["reason"] = f"torques: {type(exc).__name__}: {exc}"
    out["failure"] = "" if out["ok"] else failure_kind(out["reason"])
    out["wall"] = time.perf_counter() - wall0
    out["cpu"] = time.process_time() - cpu0
    return out


def search(spec: SearchSpec, *, evaluate: Callable[[dict[str, Any]], dict[str, Any]],
           map_fn: TaskMap) -> dict[str, Any]:
    """Evaluate every placement of ``spec`` (one ``evaluate`` task each) and summarise.

    Returns
    -------
    dict
        :func:`sim.search.summarise` of the rows (a task that did not return is a failed row
        ``"task: <error>"``) plus ``wall`` (s).
    """
    items = [{"spec": spec.to_dict(), "offset": list(o), "index": i}
             for i, o in enumerate(spec.offsets)]
    wall0 = time.perf_counter()
    rows = [r.value if r.ok else failed_row(it, f"task: {r.error}")
            for r, it in zip(map_fn(evaluate, items), items, strict=True)]
    doc = summarise(spec, rows)
    doc["wall"] = time.perf_counter() - wall0
    return doc


def search_job(params: dict[str, Any], map_fn: TaskMap, progress: Callable[[str], None], *,
               evaluate: Callable[[dict[str, Any]], dict[str, Any]]) -> dict[str, Any]:
    """Run of a ``layout_search`` job: params ``search`` (the mapping), ``cluster``,
    ``workers``."""
    spec = search_from_dict(params["search"])
    progress(f"layout search {spec.name}: {len(spec.offsets)} placements of {spec.component}")
    return search(spec, evaluate=evaluate, map_fn=map_fn)


def search_params(spec: SearchSpec, cluster: str | None, workers: int | None
                  ) -> dict[str, Any]:
    """Parameters ``{search, cluster, workers}`` of a ``layout_search`` job.

    Raises
    ------
    BadInput
        When ``workers < 1``.
    """
    if workers is not None and workers < 1:
        raise BadInput(f"Expected --workers >= 1, got {workers}")
    return {"search": spec.to_dict(), "cluster": cluster, "workers": workers}


def placement_line(row: dict[str, Any]) -> tuple[float | None, str]:
    """``(cycle time, "ok" or the reason)`` of a finished placement, for its progress line."""
    return row.get("cycle_time"), "ok" if row.get("ok") else str(row.get("reason", ""))


def summarise_search(result: dict[str, Any]) -> dict[str, Any]:
    """Placements, successes, the best placement and the improvement of a search result."""
    return {k: result.get(k) for k in ("placements", "succeeded", "best", "improvement")}
