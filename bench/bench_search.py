"""Benchmark of the layout search in simulation and the task pools (issue 8).

Run with::

    .venv/bin/python bench/bench_search.py [--quick] [--no-ray] [--no-fail] [--out RESULT.json]

Figures:

* ``speed-up`` -- a 16-placement search (4 x 4 robot base offsets, ``reposition_rail``) on a
  :class:`~engine.parallel.LocalPool` of 1 and of 2 workers (goal >= 1.7x on 2 free cores);
  placements per minute of each; the heat map PNG of the 2-worker run;
  ``concurrency`` = sum of the placements' own wall times / the search's wall time (how many
  ran at once; below 2 when other work holds a core -- the load average is printed);
* ``overhead per task`` -- 200 trivial tasks on a warm LocalPool(2) and on a local Ray
  (``RayPool("local")``, 2 CPUs): milliseconds per task (wall / tasks), start-up excluded;
  Ray start-up is reported separately.

It exits with status 1 when a goal fails (``--no-fail``: never).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from console.composition_search import EXAMPLE_SEARCH, preload, run_search
from engine.parallel import LocalPool, TaskPool
from sim.search import heat_map_png, search_from_dict


def noop(x: int) -> int:
    return x + 1


def _spec(quick: bool) -> Any:
    d = yaml.safe_load(EXAMPLE_SEARCH)
    n = 2 if quick else 4
    d["grid"] = {"x": {"from": -0.3, "to": -0.3 + 0.1 * (n - 1), "step": 0.1},
                 "y": {"from": -0.1, "to": -0.1 + 0.05 * (n - 1), "step": 0.05}}
    d["grid"]["x"]["to"] = max(d["grid"]["x"]["to"], 0.0)
    return search_from_dict(d)


def _search(spec: Any, workers: int) -> dict[str, Any]:
    with LocalPool(workers, initializer=preload) as pool:
        pool.map(noop, range(workers))          # spawn the workers before timing
        t0 = time.perf_counter()
        doc = run_search(spec, pool=pool)
        doc["wall"] = time.perf_counter() - t0
    return doc


def _overhead(pool: TaskPool, n: int) -> float:
    pool.map(noop, range(4))                    # warm
    t0 = time.perf_counter()
    res = pool.map(noop, range(n))
    wall = time.perf_counter() - t0
    if not all(r.ok for r in res):
        raise RuntimeError("overhead tasks failed")
    return 1000.0 * wall / n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 x 2 placements")
    ap.add_argument("--no-ray", action="store_true", help="skip the Ray figures")
    ap.add_argument("--no-fail", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--plot", type=Path, default=Path(tempfile.gettempdir()) / "search.png")
    args = ap.parse_args()

    load0 = os.getloadavg()[0]
    spec = _spec(args.quick)
    n = len(spec.offsets)
    one = _search(spec, 1)
    two = _search(spec, 2)
    speedup = one["wall"] / two["wall"]
    plot = heat_map_png(two, args.plot)
    same = [r["cycle_time"] for r in one["rows"]] == [r["cycle_time"] for r in two["rows"]]
    fig: dict[str, Any] = {
        "placements": n, "succeeded": two["succeeded"], "wall_1": one["wall"],
        "wall_2": two["wall"], "speedup": speedup,
        "per_minute_1": 60.0 * n / one["wall"], "per_minute_2": 60.0 * n / two["wall"],
        "concurrency_2": sum(r["wall"] for r in two["rows"]) / two["wall"],
        "load_average": load0, "same_results": same,
        "best": two["best"]["offset"] if two["best"] else None,
        "improvement": two["improvement"], "plot": str(plot)}
    with LocalPool(2) as pool:
        fig["local_ms_per_task"] = _overhead(pool, 200)
    if not args.no_ray:
        try:
            import ray.cloudpickle as cp

            from engine.parallel_ray import RayPool

            cp.register_pickle_by_value(sys.modules[__name__])
            t0 = time.perf_counter()
            ray_pool = RayPool("local")
            fig["ray_startup_s"] = time.perf_counter() - t0
            try:
                fig["ray_ms_per_task"] = _overhead(ray_pool, 200)
            finally:
                ray_pool.close()
        except ImportError:
            fig["ray_ms_per_task"] = None

    rows = [("placements (ok)", f"{n} ({fig['succeeded']})"),
            ("wall, 1 worker [s]", f"{fig['wall_1']:.1f}"),
            ("wall, 2 workers [s]", f"{fig['wall_2']:.1f}"),
            ("speed-up (goal >= 1.7)", f"{speedup:.2f}"),
            ("placements/min, 1 / 2 workers",
             f"{fig['per_minute_1']:.0f} / {fig['per_minute_2']:.0f}"),
            ("concurrency, 2 workers (task time / wall)", f"{fig['concurrency_2']:.2f}"),
            ("load average before (other work)", f"{fig['load_average']:.2f}"),
            ("same results 1 vs 2 workers", str(same)),
            ("LocalPool(2) overhead [ms/task]", f"{fig['local_ms_per_task']:.2f}")]
    if fig.get("ray_ms_per_task") is not None:
        rows += [("Ray local overhead [ms/task]", f"{fig['ray_ms_per_task']:.2f}"),
                 ("Ray start-up [s]", f"{fig['ray_startup_s']:.1f}")]
    rows.append(("heat map", str(plot)))
    width = max(len(a) for a, _ in rows)
    for a, b in rows:
        print(f"{a:<{width}}  {b}")
    if args.out:
        args.out.write_text(json.dumps(fig, indent=2, default=str))
    ok = speedup >= 1.7 and same
    return 0 if ok or args.no_fail else 1


if __name__ == "__main__":
    sys.exit(main())
