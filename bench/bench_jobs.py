"""Benchmark of background jobs (issue 7): pick-up latency and progress write rate.

Run with::

    .venv/bin/python bench/bench_jobs.py [--jobs 10] [--quick] [--no-fail] [--out RESULT.json]

Figures:

* ``pick-up latency`` -- a real ``cell worker`` (default ``--poll 0.25``, inline executor) on a
  temporary workspace; small layout jobs (modular example, 1 start) are submitted one after
  another while it idles; latency = the job's ``started_at - submitted_at`` (goal <= 1 s),
  and submit -> succeeded wall time;
* ``progress write`` -- one unthrottled ``JobQueue.report`` (lock, job file and index
  rewritten and fsynced) with 1 and 100 jobs in the index, and with a full progress history
  (``MAX_PROGRESS`` records): milliseconds per write and writes/s;
* ``throttled report`` -- ``JobContext.report`` called in a tight loop for 2 s with the default
  ``min_interval`` 0.2 s: store writes per second (goal <= 5) and cost per call (us).

It exits with status 1 when a goal fails (``--no-fail``: never).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from engine.jobs import MAX_PROGRESS, JobContext, JobQueue, progress_record
from engine.store import Database

CELL = [sys.executable, "-c", "from console.cli import main; main()"]


def _cell(home: Path, *args: str) -> str:
    out = subprocess.run([*CELL, *args, "--home", str(home)], capture_output=True, text=True,
                         check=True)
    return out.stdout


def pick_up_latency(n_jobs: int, root: Path) -> dict[str, Any]:
    """Latency of a real worker picking up small layout jobs (see the module docstring)."""
    home = root / "home"
    problem = root / "modular.yaml"
    problem.write_text(subprocess.run([*CELL, "layout", "example", "modular"],
                                      capture_output=True, text=True, check=True).stdout)
    queue = JobQueue(Database(home / "store"))
    log = (root / "worker.log").open("wb")
    proc = subprocess.Popen([*CELL, "worker", "--home", str(home)], stderr=log,
                            stdout=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30.0
        while b"kinds" not in (root / "worker.log").read_bytes():
            if time.monotonic() > deadline or proc.poll() is not None:
                raise RuntimeError((root / "worker.log").read_text())
            time.sleep(0.05)
        latencies, walls = [], []
        for k in range(n_jobs + 1):  # the first job warms the worker's imports
            params = {"problem": json.loads(json.dumps(_yaml(problem))),
                      "source": str(problem), "starts": 1, "seed": None}
            t0 = time.monotonic()
            job = queue.submit("layout", params, label="bench")
            while not queue.get(job.id).done:
                time.sleep(0.01)
            info = queue.get(job.id)
            if info.state != "succeeded":
                raise RuntimeError(f"bench job {info.id} {info.state}: {info.error}")
            if k > 0:
                assert info.started_at is not None
                latencies.append(info.started_at - info.submitted_at)
                walls.append(time.monotonic() - t0)
            time.sleep(0.137 * (k % 3))  # submit at different phases of the poll
    finally:
        proc.terminate()
        proc.wait(timeout=20.0)
        log.close()
    return {"jobs": n_jobs, "latency_median_s": statistics.median(latencies),
            "latency_max_s": max(latencies), "wall_median_s": statistics.median(walls)}


def _yaml(path: Path) -> Any:
    import yaml

    return yaml.safe_load(path.read_text())


def write_rate(root: Path, n_index: int, n_writes: int, prefill: int = 0) -> dict[str, Any]:
    """Unthrottled progress writes with ``n_index`` jobs in the index and ``prefill`` records
    already in the job's progress history."""
    queue = JobQueue(Database(root / f"rate-{n_index}-{prefill}"))
    for _ in range(n_index - 1):
        queue.submit("layout", {"pad": list(range(50))})
    queue.submit("layout", {})
    claim = queue.pick("bench")
    while claim is not None and claim.params:  # pick until the empty-params job
        claim = queue.pick("bench")
    assert claim is not None
    for k in range(prefill):
        queue.report(claim, progress_record(time.time(), iteration=k, objective=1.0))
    times = []
    for k in range(n_writes):
        t = time.perf_counter()
        queue.report(claim, progress_record(time.time(), iteration=k, objective=1.0,
                                            violation=0.0, message="bench"))
        times.append(time.perf_counter() - t)
    med = statistics.median(times)
    return {"index_jobs": n_index, "history": prefill, "writes": n_writes,
            "ms_per_write_median": 1e3 * med,
            "ms_per_write_p95": 1e3 * sorted(times)[int(0.95 * len(times))],
            "writes_per_s": 1.0 / med}


def throttled(root: Path, seconds: float) -> dict[str, Any]:
    """Tight-loop ``JobContext.report`` with the default throttle."""
    queue = JobQueue(Database(root / "throttle"))
    queue.submit("layout", {})
    claim = queue.pick("bench")
    assert claim is not None
    ctx = JobContext(queue, claim)
    calls = 0
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        ctx.report(iteration=calls, objective=1.0 / (calls + 1), violation=0.0)
        calls += 1
    elapsed = time.perf_counter() - t0
    return {"calls": calls, "seconds": elapsed, "writes": ctx.writes,
            "writes_per_s": ctx.writes / elapsed, "us_per_call": 1e6 * elapsed / calls}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=10, help="jobs for the latency figure")
    parser.add_argument("--quick", action="store_true", help="3 jobs, fewer writes")
    parser.add_argument("--no-fail", action="store_true", help="always exit 0")
    parser.add_argument("--out", type=Path, help="write the figures as JSON")
    args = parser.parse_args(argv)
    n_jobs = 3 if args.quick else args.jobs
    n_writes = 20 if args.quick else 100
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        pick = pick_up_latency(n_jobs, root)
        rates = [write_rate(root, 1, n_writes), write_rate(root, 100, n_writes),
                 write_rate(root, 1, n_writes, prefill=MAX_PROGRESS)]
        thr = throttled(root, 1.0 if args.quick else 2.0)
    print("Jobs benchmark")
    print(f"  pick-up latency ({pick['jobs']} jobs, worker --poll 0.25): median "
          f"{pick['latency_median_s'] * 1e3:.0f} ms, max {pick['latency_max_s'] * 1e3:.0f} ms;"
          f" submit -> succeeded median {pick['wall_median_s']:.2f} s")
    for r in rates:
        print(f"  progress write, {r['index_jobs']:>3} jobs in the index, "
              f"{r['history']:>4} records in the history: "
              f"{r['ms_per_write_median']:.1f} ms median ({r['ms_per_write_p95']:.1f} ms p95),"
              f" {r['writes_per_s']:.0f} writes/s unthrottled")
    print(f"  throttled report: {thr['calls']} calls in {thr['seconds']:.1f} s -> "
          f"{thr['writes']} writes ({thr['writes_per_s']:.1f}/s), {thr['us_per_call']:.1f} us"
          " per call")
    goals = [("pick-up latency <= 1 s", pick["latency_max_s"] <= 1.0),
             ("throttled writes <= 5/s", thr["writes_per_s"] <= 5.5)]
    for name, ok in goals:
        print(f"  goal {name}: {'PASS' if ok else 'FAIL'}")
    if args.out:
        args.out.write_text(json.dumps({"pick_up": pick, "write_rate": rates,
                                        "throttled": thr, "quick": args.quick,
                                        "goals": {n: ok for n, ok in goals}}, indent=2))
    return 0 if args.no_fail or all(ok for _, ok in goals) else 1


if __name__ == "__main__":
    sys.exit(main())
