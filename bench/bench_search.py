"""Benchmark of the layout search in simulation and the task pools (issue 8).

Run with::

    .venv/bin/python bench/bench_search.py [--quick] [--trials N] [--pin both|yes|no]
                                           [--no-ray] [--no-fail] [--out RESULT.json]
                                           [--plot HEATMAP.png]

Figures:

* ``speed-up`` of a 16-placement search (4 x 4 tool-rack offsets of the example search,
  ``screw_side``; every placement succeeds, so the tasks are alike) with 2 local workers vs 1
  (goal >= 1.7x). A warm :class:`~engine.parallel.LocalPool` of 1 and one of 2 workers are
  built first and each runs the search once untimed (spawn, imports, teaching the example
  skills once per worker). Then ``--trials`` pairs of timed searches alternate between the
  pools in ABBA order (1, 2, 2, 1, 1, 2, ...), so both see the same background load; each
  pair gives one ratio ``wall_1 / wall_2`` and the figure is the median ratio with its
  spread (min-max), besides the ratio of the best walls. This is done twice (``--pin both``):
  with every worker process pinned to a CPU of its own (``os.sched_setaffinity``; the goal's
  setting, "2 workers on 2 cores", and the figure the goals judge) and unpinned, as
  :class:`~engine.parallel.LocalPool` runs by default. On the 2-vCPU KVM machine this was
  written on, a lone unpinned worker migrates between the CPUs and needs up to ~1.5x the CPU
  time per placement of a pinned one, which can make the unpinned 2-vs-1 speed-up
  super-linear (~3x on a quiet machine): an artefact of the 1-worker baseline, not parallel
  gain.
* Load-independent figures from the CPU time each task spends in its worker process
  (:func:`time.process_time`, returned with the placement's row, with the worker's pid):
  ``CPU-time speed-up`` = total task CPU / task CPU of the busiest worker, both of the same
  2-worker search (the speed-up if every worker had a core of its own: it counts the work and
  how it was shared out, not the time other processes took, and a drift of the machine's
  speed between runs cancels); the same across runs (1-worker search's total task CPU /
  busiest 2-worker CPU; carries that drift); ``parallel efficiency`` = total task CPU /
  (workers x makespan) of each search (how much of its cores the pool actually used; less
  than 1 when other work holds a core or workers idle). ``os.cpu_count()``, the load averages
  before and after and the CPU share stolen by the hypervisor (``/proc/stat``) are reported.
* ``placements per minute`` with 1 and 2 workers (median walls); the heat map PNG of the last
  2-worker search.
* ``overhead per task``: 200 trivial tasks on a warm LocalPool(2) and on a local Ray
  (``RayPool("local")``, 2 CPUs): milliseconds per task (wall / tasks), start-up excluded;
  Ray start-up is reported separately.

Goals (PASS/FAIL, pinned mode when run): median wall speed-up >= 1.7, same-run CPU-time
speed-up >= 1.7, the same results on every run. It exits with status 1 when a goal fails
(``--no-fail``: never). A busy machine (load average near the CPU count before the start)
makes the wall figures fail honestly; the CPU-time figures tell whether the pool itself would
reach the goal on free cores.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml
from rich.console import Console
from rich.markup import escape
from rich.table import Table

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _skills_common import Goal, fmt, json_default  # noqa: E402

from console.composition.search import EXAMPLE_SEARCH, preload, run_search  # noqa: E402
from engine.parallel import LocalPool, TaskPool  # noqa: E402
from sim.search import SearchSpec, heat_map_png, search_from_dict  # noqa: E402

SPEEDUP_GOAL = 1.7


#: Environment variable naming the folder where pinned workers claim their CPU.
PIN_ENV = "CELL_BENCH_PIN_DIR"


def noop(x: int) -> int:
    return x + 1


def pinned_preload() -> None:
    """Worker initializer: :func:`preload`, then, when ``$CELL_BENCH_PIN_DIR`` is set, pin this
    process to the first CPU no other worker of its pool has claimed (an ``O_EXCL`` file per
    CPU in that folder), so that it stays on one core."""
    preload()
    folder = os.environ.get(PIN_ENV)
    if not folder or not hasattr(os, "sched_setaffinity"):
        return
    for cpu in sorted(os.sched_getaffinity(0)):
        try:
            fd = os.open(os.path.join(folder, f"cpu{cpu}"), os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            continue
        os.close(fd)
        os.sched_setaffinity(0, {cpu})
        return


def bench_spec(quick: bool) -> SearchSpec:
    """The example search on 4 x 4 tool-rack offsets (2 x 2 with ``quick``), (0, 0) included;
    every one of these placements succeeds."""
    d = yaml.safe_load(EXAMPLE_SEARCH)
    d["grid"] = ({"x": [0.0, 0.2], "y": [0.0, 0.05]} if quick else
                 {"x": [-0.2, 0.0, 0.2, 0.4], "y": [-0.1, -0.05, 0.0, 0.05]})
    return search_from_dict(d)


def _timed(spec: SearchSpec, pool: LocalPool) -> dict[str, Any]:
    """One search on a warm pool: makespan, task CPU (total, per worker), the rows."""
    t0 = time.perf_counter()
    doc = run_search(spec, pool=pool)
    wall = time.perf_counter() - t0
    per_worker: dict[int, float] = {}
    for r in doc["rows"]:
        per_worker[int(r["pid"])] = per_worker.get(int(r["pid"]), 0.0) + float(r["cpu"])
    cpu = sum(per_worker.values())
    return {"workers": pool.n_workers, "wall": wall, "cpu": cpu,
            "busiest_cpu": max(per_worker.values()), "worker_processes": len(per_worker),
            "efficiency": cpu / (pool.n_workers * wall), "doc": doc,
            "metrics": [(r["ok"], r["cycle_time"], r["torque_sum"]) for r in doc["rows"]]}


def _cpu_ticks() -> list[int] | None:
    """The machine's CPU time counters (``/proc/stat`` line ``cpu``: user, nice, system, idle,
    iowait, irq, softirq, steal, ...), None where there is no /proc/stat."""
    try:
        with open("/proc/stat", encoding="ascii") as f:
            return [int(v) for v in f.readline().split()[1:]]
    except (OSError, ValueError):
        return None


def _steal_fraction(before: list[int] | None, after: list[int] | None) -> float | None:
    """Share of the machine's CPU time the hypervisor gave to other guests in between."""
    if before is None or after is None or len(before) < 8 or len(after) < 8:
        return None
    total = sum(after[:8]) - sum(before[:8])
    return (after[7] - before[7]) / total if total > 0 else None


def _warm_pool(spec: SearchSpec, pool: LocalPool, pin: bool, folder: Path) -> None:
    """Spawn the pool's workers (pinned: each claims a CPU in ``folder``) and run the search
    once untimed (imports, teaching the example skills once per worker, warm caches)."""
    env = {PIN_ENV: str(folder)} if pin else {}
    old = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        run_search(spec, pool=pool)
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def speedup_trials(spec: SearchSpec, trials: int, pin: bool) -> dict[str, Any]:
    """Warm both pools, then ``trials`` ABBA-interleaved pairs of timed searches; ``pin``:
    every worker process bound to a CPU of its own (:func:`pinned_preload`)."""
    load_before = os.getloadavg()
    stat_before = _cpu_ticks()
    runs: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp, \
            LocalPool(1, initializer=pinned_preload) as one, \
            LocalPool(2, initializer=pinned_preload) as two:
        for k, pool in enumerate((one, two)):
            (Path(tmp) / str(k)).mkdir()
            _warm_pool(spec, pool, pin, Path(tmp) / str(k))
        for i in range(trials):
            order = (one, two) if i % 2 == 0 else (two, one)
            for pool in order:
                runs.append({"pair": i, **_timed(spec, pool)})
    load_after = os.getloadavg()
    ones = [r for r in runs if r["workers"] == 1]
    twos = [r for r in runs if r["workers"] == 2]
    ratios = [a["wall"] / b["wall"] for a, b in zip(ones, twos, strict=True)]
    cpu_speedups = [b["cpu"] / b["busiest_cpu"] for b in twos]
    cross = [a["cpu"] / b["busiest_cpu"] for a, b in zip(ones, twos, strict=True)]
    reference = runs[0]["metrics"]
    n = len(spec.offsets)
    wall_1 = statistics.median(r["wall"] for r in ones)
    wall_2 = statistics.median(r["wall"] for r in twos)
    return {
        "placements": n, "succeeded": twos[-1]["doc"]["succeeded"], "trials": trials,
        "pinned": pin,
        "runs": [{k: v for k, v in r.items() if k not in ("doc", "metrics")} for r in runs],
        "speedup_wall_median": statistics.median(ratios), "speedup_wall_min": min(ratios),
        "speedup_wall_max": max(ratios), "speedup_wall_ratios": ratios,
        "speedup_best_walls": min(r["wall"] for r in ones) / min(r["wall"] for r in twos),
        "speedup_cpu_median": statistics.median(cpu_speedups),
        "speedup_cpu_min": min(cpu_speedups), "speedup_cpu_max": max(cpu_speedups),
        "speedup_cpu_cross_median": statistics.median(cross),
        "speedup_cpu_cross_min": min(cross), "speedup_cpu_cross_max": max(cross),
        "efficiency_1_median": statistics.median(r["efficiency"] for r in ones),
        "efficiency_2_median": statistics.median(r["efficiency"] for r in twos),
        "task_cpu_1_s_median": statistics.median(r["cpu"] / n for r in ones),
        "task_cpu_2_s_median": statistics.median(r["cpu"] / n for r in twos),
        "steal_fraction": _steal_fraction(stat_before, _cpu_ticks()),
        "wall_1_median": wall_1, "wall_2_median": wall_2,
        "per_minute_1": 60.0 * n / wall_1, "per_minute_2": 60.0 * n / wall_2,
        "same_results": all(r["metrics"] == reference for r in runs),
        "cpu_count": os.cpu_count(), "load_before": list(load_before),
        "load_after": list(load_after), "last_doc": twos[-1]["doc"]}


def _overhead(pool: TaskPool, n: int) -> float:
    pool.map(noop, range(4))                    # warm
    t0 = time.perf_counter()
    res = pool.map(noop, range(n))
    wall = time.perf_counter() - t0
    if not all(r.ok for r in res):
        raise RuntimeError("overhead tasks failed")
    return 1000.0 * wall / n


def overheads(no_ray: bool) -> dict[str, Any]:
    """Milliseconds per trivial task on LocalPool(2) and on a local Ray (2 CPUs)."""
    out: dict[str, Any] = {"ray_ms_per_task": None, "ray_startup_s": None, "ray_note": ""}
    with LocalPool(2) as pool:
        out["local_ms_per_task"] = _overhead(pool, 200)
    if no_ray:
        out["ray_note"] = "skipped (--no-ray)"
        return out
    try:
        import ray.cloudpickle as cp

        from engine.parallel_ray import RayPool
    except ImportError as exc:
        out["ray_note"] = f"not installed ({exc}); pip install 'adaptive-cell[cluster]'"
        return out
    cp.register_pickle_by_value(sys.modules[__name__])
    t0 = time.perf_counter()
    ray_pool = RayPool("local")
    out["ray_startup_s"] = time.perf_counter() - t0
    try:
        out["ray_ms_per_task"] = _overhead(ray_pool, 200)
    finally:
        ray_pool.close()
    return out


def _loads(v: list[float]) -> str:
    return " / ".join(f"{x:.2f}" for x in v)


def _spread(sp: dict[str, Any], key: str) -> str:
    return (f"{sp[key + '_median']:.2f} ({sp[key + '_min']:.2f}-{sp[key + '_max']:.2f})")


def _mode(sp: dict[str, Any]) -> str:
    return "pinned" if sp["pinned"] else "unpinned"


def _runs_table(sp: dict[str, Any]) -> Table:
    n = sp["placements"]
    table = Table(title=f"Layout search, {_mode(sp)} workers: {n} placements "
                        f"({sp['succeeded']} ok), {sp['trials']} ABBA pairs of timed runs",
                  title_justify="left")
    for col in ("pair", "workers", "wall [s]", "task CPU [s]", "busiest worker CPU [s]",
                "efficiency", "placements/min"):
        table.add_column(col, justify="left" if col == "pair" else "right")
    for r in sp["runs"]:
        table.add_row(str(r["pair"] + 1), str(r["workers"]), f"{r['wall']:.2f}",
                      f"{r['cpu']:.2f}", f"{r['busiest_cpu']:.2f}", f"{r['efficiency']:.2f}",
                      f"{60.0 * n / r['wall']:.0f}")
    return table


def report(console: Console, modes: list[dict[str, Any]], ov: dict[str, Any],
           goals: list[Goal], plot: Path) -> None:
    """Print the tables (same layout as the skills benchmark: table, goals, notes)."""
    for sp in modes:
        console.print(_runs_table(sp))
    summary = Table(title="Figures (median, min-max over the pairs)", title_justify="left")
    summary.add_column("figure", justify="left")
    for sp in modes:
        summary.add_column(_mode(sp), justify="right")
    lines: list[tuple[str, Any]] = [
        ("speed-up 2 vs 1 workers, wall", lambda sp: _spread(sp, "speedup_wall")),
        ("speed-up, ratio of the best walls", lambda sp: f"{sp['speedup_best_walls']:.2f}"),
        ("speed-up, CPU time, same 2-worker run (task CPU / busiest worker's)",
         lambda sp: _spread(sp, "speedup_cpu")),
        ("speed-up, CPU time across runs (1-worker CPU / busiest 2-worker CPU)",
         lambda sp: _spread(sp, "speedup_cpu_cross")),
        ("parallel efficiency, 1 / 2 workers (task CPU / (workers x wall))",
         lambda sp: f"{sp['efficiency_1_median']:.2f} / {sp['efficiency_2_median']:.2f}"),
        ("task CPU per placement [s], 1 / 2 workers",
         lambda sp: f"{sp['task_cpu_1_s_median']:.2f} / {sp['task_cpu_2_s_median']:.2f}"),
        ("placements/min, 1 / 2 workers (median walls)",
         lambda sp: f"{sp['per_minute_1']:.0f} / {sp['per_minute_2']:.0f}"),
        ("same results on every run", lambda sp: fmt(sp["same_results"])),
        ("load average 1/5/15 min, before", lambda sp: _loads(sp["load_before"])),
        ("load average 1/5/15 min, after", lambda sp: _loads(sp["load_after"])),
        ("CPU time stolen by the hypervisor (/proc/stat)",
         lambda sp: "-" if sp["steal_fraction"] is None else f"{100 * sp['steal_fraction']:.1f} %"),
    ]
    for name, value in lines:
        summary.add_row(escape(name), *[escape(value(sp)) for sp in modes])
    console.print(summary)
    other = Table(show_header=False, box=None, padding=(0, 2))
    other.add_column("figure", justify="left")
    other.add_column("value", justify="right")
    for name, text in (
            ("CPUs (os.cpu_count)", str(os.cpu_count())),
            ("LocalPool(2) overhead [ms/task]", f"{ov['local_ms_per_task']:.2f}"),
            ("Ray local overhead [ms/task]", fmt(ov["ray_ms_per_task"])
             if ov["ray_ms_per_task"] is not None else ov["ray_note"]),
            ("Ray start-up [s]", fmt(ov["ray_startup_s"])),
            ("heat map (last 2-worker search)", str(plot))):
        other.add_row(escape(name), escape(text))
    console.print(other)
    gt = Table(show_header=True, header_style="bold", box=None, padding=(0, 2))
    for col in ("goal", "measured", "target", "status"):
        gt.add_column(col, justify="left" if col == "goal" else "right")
    for g in goals:
        style = "green" if g.status == "PASS" else "bold red"
        gt.add_row(escape(g.name), fmt(g.measured), escape(g.target), f"[{style}]{g.status}[/]")
    console.print(gt)
    cpus = os.cpu_count() or 1
    for sp in modes:
        if sp["load_before"][0] > cpus - 1.5:
            console.print(f"  [dim]note ({_mode(sp)}): load average {sp['load_before'][0]:.2f} "
                          f"on {cpus} CPUs before the start leaves fewer than 1.5 cores free "
                          f"for 2 workers: the wall figures include time other processes "
                          f"took (see the CPU-time figures)[/]")
        if abs(sp["task_cpu_1_s_median"] / sp["task_cpu_2_s_median"] - 1.0) > 0.1:
            console.print(f"  [dim]note ({_mode(sp)}): the same placements took "
                          f"{sp['task_cpu_1_s_median']:.2f} s CPU each with 1 worker, "
                          f"{sp['task_cpu_2_s_median']:.2f} s with 2: the speed of a worker "
                          f"depends on the run (e.g. a lone unpinned worker migrating between "
                          f"CPUs); the across-runs ratios carry that, the same-run CPU "
                          f"speed-up does not[/]")
    console.print()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="2 x 2 placements, 1 pair of runs, pinned only")
    ap.add_argument("--trials", type=int, default=None,
                    help="timed pairs of runs per mode (default 3; --quick: 1)")
    ap.add_argument("--pin", choices=("both", "yes", "no"), default=None,
                    help="pin each worker to a CPU of its own: both modes (default), only "
                         "pinned (--quick), only unpinned")
    ap.add_argument("--no-ray", action="store_true", help="skip the Ray figures")
    ap.add_argument("--no-fail", action="store_true", help="always exit 0")
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON")
    ap.add_argument("--plot", type=Path, default=Path(tempfile.gettempdir()) / "search.png")
    args = ap.parse_args(argv)
    trials = args.trials if args.trials is not None else (1 if args.quick else 3)
    if trials < 1:
        ap.error(f"expected --trials >= 1, got {trials}")
    pin = args.pin or ("yes" if args.quick else "both")
    pins = {"both": (True, False), "yes": (True,), "no": (False,)}[pin]
    if True in pins and not hasattr(os, "sched_setaffinity"):
        pins = (False,)

    spec = bench_spec(args.quick)
    modes = [speedup_trials(spec, trials, p) for p in pins]
    plot = heat_map_png(modes[-1].pop("last_doc"), args.plot)
    for sp in modes:
        sp.pop("last_doc", None)
    ov = overheads(args.no_ray)
    gate = modes[0]                                  # pinned when run: 2 workers, 2 cores
    goals = [Goal(f"speed-up 2 vs 1 workers, wall, {_mode(gate)} (median)",
                  gate["speedup_wall_median"], SPEEDUP_GOAL, ">=", "x"),
             Goal(f"speed-up 2 vs 1 workers, CPU time, same run, {_mode(gate)}",
                  gate["speedup_cpu_median"], SPEEDUP_GOAL, ">=", "x"),
             Goal("same results on every run", float(all(sp["same_results"] for sp in modes)),
                  1.0, ">=")]
    report(Console(), modes, ov, goals, plot)
    if args.out:
        args.out.write_text(json.dumps({"search": modes, "overhead": ov, "plot": str(plot),
                                        "cpu_count": os.cpu_count(),
                                        "goals": [g.to_dict() for g in goals]},
                                       indent=2, default=json_default))
    ok = all(g.status == "PASS" for g in goals)
    return 0 if ok or args.no_fail else 1


if __name__ == "__main__":
    sys.exit(main())
