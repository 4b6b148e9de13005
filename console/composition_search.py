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
range) is a result with a reason. The robot model for (3.25) is warm (one per process).
"""

from __future__ import annotations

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
    heat_map_png,
    heat_map_text,
    load_search,
    placed_config,
    search_from_dict,
    summarise,
    torque_sum,
)

__all__ = ["EXAMPLE_SEARCH", "LAYOUT_SEARCH", "SearchSpec", "evaluate_placement", "heat_map_png",
           "heat_map_text", "load_search", "run_search", "submit_params"]

EXAMPLE_SEARCH = """\
# Layout search in simulation (thesis 3.2.2): move the robot's base along the rail and sideways,
# run the sequence at every placement, compare cycle time and the total sum of torques (3.24).
search: rail-base
sequence: reposition_rail
parameters: {dwell: 0.5}
component: robot_base            # robot_base | tool_rack | hexapods | trolley:<name>
grid:
  x: {from: -0.1, to: 0.1, step: 0.1}    # carriage start along the rail (m)
  y: {from: -0.05, to: 0.05, step: 0.05} # the rail moved sideways (m)
seed: 0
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


def evaluate_placement(item: dict[str, Any]) -> dict[str, Any]:
    """Simulate one placement (pool task; see the module docstring)."""
    from engine.behaviours.examples import install_examples
    from engine.behaviours.executor import Executor, RunOptions
    from engine.behaviours.format import load_tree
    from engine.store import SkillStore
    from sim.cell import make_sim_cell
    from sim.cell.config import default_config_dict, parse_config

    spec = search_from_dict(item["spec"])
    offset = (float(item["offset"][0]), float(item["offset"][1]))
    out: dict[str, Any] = {"index": int(item["index"]), "offset": list(offset), "ok": False,
                           "reason": "", "cycle_time": None, "torque_sum": None,
                           "torque_integral": None, "samples": 0, "wall": 0.0}
    wall0 = time.perf_counter()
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
        out["cycle_time"] = rec.t[-1] - rec.t[0]
        stage = "torques"
        out.update(torque_sum(model, rec.t, np.stack(rec.q)))
        out["ok"] = bool(res.ok)
        if not res.ok:
            errors = [e for e in cell.drain_events() if getattr(e, "level", "") == "error"]
            why = res.error or (errors[-1].message if errors else "")
            out["reason"] = f"{res.status}/{res.outcome} at {res.last_state}: {why}".strip()
    except Exception as exc:  # a placement that cannot be simulated is a result
        out["reason"] = f"{stage}: {type(exc).__name__}: {exc}"
    finally:
        if cell is not None:
            cell.close()
    out["wall"] = time.perf_counter() - wall0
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
                         "reason": f"task: {r.error}", "cycle_time": None, "torque_sum": None,
                         "torque_integral": None, "samples": 0, "wall": 0.0})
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
