"""``Result.attempts`` is truthful on every pool: a task whose worker was killed reports 2.

Regression test for "RayPool reports attempts=1 for a task that Ray retried after its worker
died" (Ray's internal ``max_retries`` hid the retry from the driver).
"""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from pathlib import Path

import pytest

from engine.parallel import LocalPool, TaskPool
from engine.parallel_ray import ray_available


def die_on_first_attempt(args: tuple[int, str]) -> int:
    """SIGKILL this worker process on the first attempt of item 1 (marker file)."""
    x, marker = args
    if x == 1 and not Path(marker).exists():
        Path(marker).write_text("died")
        os.kill(os.getpid(), signal.SIGKILL)
    return x + 100


def always_dies(args: tuple[int, str]) -> int:
    """SIGKILL this worker process on every attempt of item 0; count attempts in a file."""
    x, counter = args
    if x == 0:
        with Path(counter).open("a") as f:
            f.write("x")
        os.kill(os.getpid(), signal.SIGKILL)
    return x


@pytest.fixture(scope="module", params=["local", "ray"])
def pool(request: pytest.FixtureRequest) -> Iterator[TaskPool]:
    if request.param == "local":
        p: TaskPool = LocalPool(2, max_retries=1)
    else:
        if not ray_available():
            pytest.skip("ray is not installed (pip install 'adaptive-cell[cluster]')")
        import ray.cloudpickle as cloudpickle

        from engine.parallel_ray import RayPool

        cloudpickle.register_pickle_by_value(__import__(__name__))
        p = RayPool("local", max_retries=1)
    yield p
    p.close()


def test_killed_worker_task_reports_two_attempts(pool: TaskPool, tmp_path: Path) -> None:
    marker = str(tmp_path / "died")
    res = pool.map(die_on_first_attempt, [(i, marker) for i in range(4)])
    assert Path(marker).exists()
    assert [r.value for r in res] == [100, 101, 102, 103] and all(r.ok for r in res)
    assert res[1].attempts == 2, res[1]
    if pool.name == "ray":  # the local pool reruns every task of its broken pool
        assert [r.attempts for r in res] == [1, 2, 1, 1]


def test_retries_are_bounded_and_counted(pool: TaskPool, tmp_path: Path) -> None:
    counter = tmp_path / "attempts"
    res = pool.map(always_dies, [(i, str(counter)) for i in range(2)])
    assert not res[0].ok and res[0].error.startswith("worker died"), res[0]
    assert res[0].attempts == 2 == len(counter.read_text())      # 1 + max_retries=1
    if pool.name == "ray":  # on the local pool item 1 shares the broken pools of item 0
        assert res[1].ok and res[1].value == 1 and res[1].attempts == 1


def test_an_unreachable_cluster_is_refused_at_once() -> None:
    import socket
    import time

    from engine.errors import BadInput
    from engine.parallel_ray import check_reachable

    with socket.socket() as s:          # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    with pytest.raises(BadInput, match="cannot reach the Ray cluster"):
        check_reachable(f"127.0.0.1:{port}", timeout=2.0)
    with pytest.raises(BadInput, match="cannot reach"):
        check_reachable(f"ray://127.0.0.1:{port}", timeout=2.0)
    assert time.monotonic() - t0 < 5.0
    check_reachable("auto")             # left to Ray
