"""The task-pool suite, against the local process pool and a local Ray (2 CPUs)."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from engine.parallel import CANCELLED, LocalPool, Result, TaskPool, warm
from engine.parallel_ray import ray_available


def square(x: int) -> int:
    return x * x


def fails_on_three(x: int) -> int:
    if x == 3:
        raise ValueError("three is bad")
    return x


def warm_pid(_: int) -> tuple[int, int]:
    """(pid, pid that built the cached state): equal when the cache is per process."""
    return os.getpid(), warm("test-pid", os.getpid)


def die_once(args: tuple[int, str]) -> int:
    """Kill this worker process on the first attempt of item 1 (marker file)."""
    x, marker = args
    if x == 1 and not Path(marker).exists():
        Path(marker).write_text("died")
        os.kill(os.getpid(), signal.SIGKILL)
    return x + 100


def slow(x: int) -> int:
    time.sleep(0.3)
    return x


@pytest.fixture(scope="module", params=["local", "ray"])
def pool(request: pytest.FixtureRequest) -> Iterator[TaskPool]:
    if request.param == "local":
        p: TaskPool = LocalPool(2)
    else:
        if not ray_available():
            pytest.skip("ray is not installed (pip install 'adaptive-cell[cluster]')")
        import ray.cloudpickle as cloudpickle

        from engine.parallel_ray import RayPool

        cloudpickle.register_pickle_by_value(__import__(__name__))
        p = RayPool("local")
    yield p
    p.close()


def test_same_results_in_order(pool: TaskPool) -> None:
    seen: list[Result] = []
    res = pool.map(square, range(7), on_result=seen.append)
    assert [r.value for r in res] == [i * i for i in range(7)], res[0]
    assert all(r.ok for r in res) and [r.index for r in res] == list(range(7))
    assert sorted(r.index for r in seen) == list(range(7))


def test_an_exception_is_a_result_not_retried(pool: TaskPool) -> None:
    res = pool.map(fails_on_three, range(5))
    assert [r.ok for r in res] == [True, True, True, False, True]
    assert res[3].error == "ValueError: three is bad" and res[3].attempts == 1


def test_warm_state_is_per_process(pool: TaskPool) -> None:
    res = pool.map(warm_pid, range(6))
    assert all(r.value[0] == r.value[1] for r in res)


def test_killed_worker_task_is_retried(pool: TaskPool, tmp_path: Path) -> None:
    marker = str(tmp_path / f"died-{pool.name}")
    res = pool.map(die_once, [(i, marker) for i in range(4)])
    assert Path(marker).exists()
    assert [r.value for r in res] == [100, 101, 102, 103] and all(r.ok for r in res)


def test_cancel_stops_remaining_tasks(pool: TaskPool) -> None:
    cancel = threading.Event()
    seen: list[Result] = []

    def on_result(r: Result) -> None:
        seen.append(r)
        if r.ok:
            cancel.set()

    t0 = time.monotonic()
    res = pool.map(slow, range(12), on_result=on_result, cancel=cancel)
    assert time.monotonic() - t0 < 3.0             # 12 x 0.3 s on 2 workers would be 1.8 s+
    assert any(r.ok for r in res)
    assert sum(r.error == CANCELLED for r in res) >= 6
    assert len(seen) == 12


def test_a_search_gives_the_same_results_on_every_pool(pool: TaskPool) -> None:
    """Two placements of the example search on this pool equal the in-process evaluation."""
    import yaml

    from console.composition.search import EXAMPLE_SEARCH, evaluate_placement, run_search
    from sim.search import search_from_dict

    d = yaml.safe_load(EXAMPLE_SEARCH)
    d.update(grid={"x": [-0.1, 0.0]})
    spec = search_from_dict(d)
    doc = run_search(spec, pool=pool)
    here = evaluate_placement({"spec": spec.to_dict(), "offset": [-0.1, 0.0], "index": 0})
    row = doc["rows"][0]
    assert row["ok"] and here["ok"]
    for key in ("cycle_time", "torque_sum", "samples"):
        assert row[key] == here[key], key
