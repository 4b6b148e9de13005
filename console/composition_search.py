"""Composition root of the layout search in simulation (thesis 3.2.2) and its job kind.

Each placement of a :class:`sim.search.SearchSpec` is one pool task
(:func:`evaluate_placement`, run in a worker process): build the cell with the component moved
(:func:`sim.search.placed_config` + :func:`sim.cell.make_sim_cell`), take the example
behaviours and skills (:func:`engine.behaviours.examples.install_examples` into a temporary
store: taught once per worker process on the current layout and kept warm, or with
``teach: placement`` taught on that placement's cell), run the sequence headless with
``autonomy="full"`` while recording the joint positions at every control tick (the cell's clock
is wrapped), and return cycle time (cell time of the run), success and the total sum of torques
(3.24, 3.25; :func:`sim.search.torque_sum`; the simulation reports no external wrench, so
``f_ext = 0``). A placement that fails (cannot reach, interlock, IK failure, a config out of
range) is a result with a reason: the failed state and its device's message from the run
journal, and a short kind (:func:`sim.search.failure_kind`) for the heat maps. The robot model
for (3.25) is warm (one per process). Each row also carries the task's own CPU time
(:func:`time.process_time`) and worker pid, from which the benchmark derives load-independent
parallel figures.

:data:`EXAMPLE_SEARCH` (``cell layout example search``) moves the tool rack over a 3 x 3 grid
while the robot fastens a screw with the screwdriver it takes from the rack (``screw_side``):
pick and place follow the slots where they are, so cycle time and the torque sum change with
the rack's placement in both x and y, and the placement the arm cannot serve fails with its
reason (Fig. 3.5).
"""

from __future__ import annotations

import os
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from engine.errors import BadInput
from engine.jobs import JobContext, JobKind
from engine.parallel import Result, TaskPool, make_pool, warm
from sim.search import (
    SearchSpec,
    failure_kind,
    failure_legend,
    heat_map_png,
    heat_map_text,
    load_search,
    placed_config,
    search_from_dict,
    summarise,
    torque_sum,
)

__all__ = ["EXAMPLE_SEARCH", "LAYOUT_SEARCH", "SearchSpec", "evaluate_placement",
           "failure_legend", "heat_map_png", "heat_map_text", "load_search", "run_search",
           "submit_params"]

EXAMPLE_SEARCH = """\
# Layout search in simulation (thesis 3.2.2, Fig. 3.5): move the tool rack over a 3 x 3 grid,
# fasten one screw on the round part at every placement (take the screwdriver from the rack,
# screw, put it back) and compare cycle time and the total sum of torques (3.24). The rack's
# slots are read from the cell at run time, so the robot program follows the rack; placements
# the arm cannot serve fail with the reason (e.g. the path leaves the arm's reach).
search: tool-rack
sequence: screw_side
parameters: {index: 0}
component: tool_rack             # robot_base | tool_rack | hexapods | trolley:<name>
grid:
  x: {from: -0.3, to: 0.3, step: 0.3}    # rack offset along world x (m), toward the robot: +
  y: {from: -0.1, to: 0.1, step: 0.1}    # rack offset along world y (m)
seed: 0
teach: once                      # the taught skills (home, screw pose) do not depend on the rack
"""


class _RecordingClock:
    """The cell's clock, sampling the joint positions after every advance."""

    def __init__(self, clock: Any, sample: Callable[[], np.ndarray]) -> None:
        self._clock = clock
        self._sample = sample
        self.t: list[float] = [clock.now()]
        self.q: list[np.ndarray] = [sample()]

    def now(self) -> float:
        return float(self._clock.now())

    def sleep(self, seconds: float) -> None:
        self._clock.sleep(seconds)
        self.t.append(self.now())
        self.q.append(self._sample())


def _robot_model() -> Any:
    from sim.robot import RobotModel

    return RobotModel("tool_changer")


def preload() -> None:
    """Pool initializer: import the simulation and build the robot model once per process."""
    import sim.cell  # noqa: F401

    warm("robot_model", _robot_model)


def _taught_workspace(base: dict[str, Any], seed: int) -> tuple[Path, Any]:
    """Warm (per process, per base cell): a temporary workspace with the example behaviours
    installed and their skills taught on the base (current) layout; removed at exit."""
    import atexit
    import hashlib
    import json
    import shutil

    from engine.behaviours.examples import install_examples
    from engine.store import SkillStore
    from sim.cell import make_sim_cell

    def build() -> tuple[Path, Any]:
        root = Path(tempfile.mkdtemp(prefix="cell-search-"))
        atexit.register(shutil.rmtree, root, True)
        store = SkillStore(root / "store")
        with make_sim_cell(base, seed=seed) as cell:
            install_examples(root, store, cell)
        return root, store

    key = hashlib.sha1(json.dumps(base, sort_keys=True, default=str).encode()).hexdigest()
    result: tuple[Path, Any] = warm(f"search-workspace-{key}-{seed}", build)
    return result


def _behaviour_file(root: Path, sequence: str) -> Path:
    p = Path(sequence)
    return p if p.suffix in (".yaml", ".yml") else root / "behaviours" / f"{sequence}.yaml"


def _failure_reason(store: Any, res: Any, cell: Any) -> str:
    """Why a run did not succeed: the run's error, else the last failed state's error from the
    run journal (``state_failed``: the device's reason, e.g. the path leaves the arm's reach),
    else the last error event of the cell."""
    from engine.behaviours.journal import read_journal

    why = str(res.error or "")
    if not why:
        entries = read_journal(store.db, res.run)
        failed = [e for e in entries if e.get("kind") in ("state_failed", "error")]
        if failed:
            why = str(failed[-1].get("error", ""))
    if not why:
        errors = [e for e in cell.drain_events() if getattr(e, "level", "") == "error"]
        why = errors[-1].message if errors else f"{res.status}/{res.outcome}"
    return f"{res.last_state}: {why}"


def evaluate_placement(item: dict[str, Any]) -> dict[str, Any]:
    """Simulate one placement (pool task; see the module docstring).

    Returns the row: ``index``, ``offset`` [dx, dy] (m), ``ok``, ``reason`` (``"stage or
    state: message"``, empty when ok), ``failure`` (:func:`sim.search.failure_kind` of the
    reason, empty when ok), ``cycle_time`` (s of cell time; up to the failure for a failed
    run), ``torque_sum`` (3.24) and ``torque_integral``, ``peak_torque``, ``samples``,
    ``wall`` (s), ``cpu`` (s of this process's CPU time, :func:`time.process_time`, spent on
    the task: its work content, which other processes' load hardly changes; a worker's first
    task includes teaching with ``teach: once``) and ``pid`` (the worker process).
    """
    from engine.behaviours.examples import install_examples
    from engine.behaviours.executor import Executor, RunOptions
    from engine.behaviours.format import load_tree
    from engine.store import SkillStore
    from sim.cell import make_sim_cell
    from sim.cell.config import default_config_dict, parse_config

    wall0, cpu0 = time.perf_counter(), time.process_time()
    spec = search_from_dict(item["spec"])
    offset = (float(item["offset"][0]), float(item["offset"][1]))
    out: dict[str, Any] = {"index": int(item["index"]), "offset": list(offset), "ok": False,
                           "reason": "", "failure": "", "cycle_time": None, "torque_sum": None,
                           "torque_integral": None, "samples": 0, "wall": 0.0, "cpu": 0.0,
                           "pid": os.getpid()}
    model = warm("robot_model", _robot_model)
    base = spec.cell if spec.cell is not None else default_config_dict()
    stage = "config"
    cell = None
    try:
        cfg = parse_config(placed_config(parse_config(base).to_dict(), spec.component, offset))
        stage = "build"
        cell = make_sim_cell(cfg, seed=spec.seed)
        with tempfile.TemporaryDirectory(prefix="cell-search-") as tmp:
            stage = "teach"
            if spec.teach == "once":
                root, store = _taught_workspace(base, spec.seed)
            else:
                root = Path(tmp)
                store = SkillStore(root / "store")
                install_examples(root, store, cell)
            stage = "run"
            tree = load_tree(_behaviour_file(root, spec.sequence), root / "behaviours")
            core = cell.core
            rec = _RecordingClock(cell.clock, lambda: np.array(core.robot.joint_states()[0]))
            cell.clock = rec  # type: ignore[assignment]  # same now/sleep interface
            res = Executor(tree, cell=cell, store=store,
                           options=RunOptions(autonomy="full", params=dict(spec.parameters))
                           ).run()
            if not res.ok:
                out["reason"] = _failure_reason(store, res, cell)
        out["cycle_time"] = rec.t[-1] - rec.t[0]
        stage = "torques"
        out.update(torque_sum(model, rec.t, np.stack(rec.q)))
        out["ok"] = bool(res.ok)
    except Exception as exc:  # a placement that cannot be simulated is a result
        out["reason"] = f"{stage}: {type(exc).__name__}: {exc}"
    finally:
        if cell is not None:
            cell.close()
    out["failure"] = "" if out["ok"] else failure_kind(out["reason"])
    out["wall"] = time.perf_counter() - wall0
    out["cpu"] = time.process_time() - cpu0
    return out


def run_search(spec: SearchSpec, *, pool: TaskPool | None = None, cluster: str | None = None,
               workers: int | None = None, on_result: Callable[[Result], None] | None = None,
               cancel: threading.Event | None = None) -> dict[str, Any]:
    """Evaluate every placement on a pool and summarise (:func:`sim.search.summarise`)."""
    own = pool is None
    the_pool = pool or make_pool(cluster, workers, initializer=preload)
    items = [{"spec": spec.to_dict(), "offset": list(o), "index": i}
             for i, o in enumerate(spec.offsets)]
    wall0 = time.perf_counter()
    try:
        results = the_pool.map(evaluate_placement, items, on_result=on_result, cancel=cancel)
    finally:
        if own:
            the_pool.close()
    rows = []
    for r, it in zip(results, items, strict=True):
        if r.ok:
            rows.append(r.value)
        else:
            rows.append({"index": it["index"], "offset": it["offset"], "ok": False,
                         "reason": f"task: {r.error}", "failure": failure_kind(r.error),
                         "cycle_time": None, "torque_sum": None, "torque_integral": None,
                         "samples": 0, "wall": 0.0, "cpu": 0.0, "pid": 0})
    doc = summarise(spec, rows)
    doc.update(wall=time.perf_counter() - wall0, pool=the_pool.name,
               workers=the_pool.n_workers)
    return doc


def run_layout_search(ctx: JobContext) -> dict[str, Any]:
    """Runner of ``"layout_search"`` jobs: params ``search`` (the mapping), ``cluster``,
    ``workers``; progress: one record per placement, a cancel stops the remaining ones."""
    params = ctx.params
    spec = search_from_dict(params["search"])
    n = len(spec.offsets)
    cancel = threading.Event()
    done = [0]

    def on_result(r: Result) -> None:
        done[0] += 1
        value = r.value if r.ok else {}
        ctx.report(iteration=done[0], objective=value.get("cycle_time"),
                   message=f"placement {r.index + 1}/{n}: "
                           f"{'ok' if value.get('ok') else value.get('reason') or r.error}",
                   fraction=min(done[0] / n, 0.99), check=False)
        if ctx.should_stop():
            cancel.set()

    ctx.report(message=f"layout search {spec.name}: {n} placements of {spec.component}",
               fraction=0.0)
    doc = run_search(spec, cluster=params.get("cluster"), workers=params.get("workers"),
                     on_result=on_result, cancel=cancel)
    ctx.check()
    ctx.report(message="done", fraction=1.0)
    return doc


def submit_params(spec: SearchSpec, cluster: str | None, workers: int | None
                  ) -> dict[str, Any]:
    """Parameters of a ``"layout_search"`` job."""
    if workers is not None and workers < 1:
        raise BadInput(f"Expected --workers >= 1, got {workers}")
    return {"search": spec.to_dict(), "cluster": cluster, "workers": workers}


def _summary(result: dict[str, Any]) -> dict[str, Any]:
    return {k: result.get(k) for k in ("placements", "succeeded", "best", "improvement")}


#: The ``"layout_search"`` job kind.
LAYOUT_SEARCH = JobKind("layout_search", run_layout_search, _summary,
                        "layout search in simulation (thesis 3.2.2)")
