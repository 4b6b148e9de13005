"""The Ray task pool (optional extra ``adaptive-cell[cluster]``; the only module importing ray).

``RayPool(address)`` connects with ``ray.init(address=...)`` -- ``"local"`` starts a private
local Ray with ``num_cpus=2`` (the cell PC) and shuts it down on :meth:`RayPool.close`; any other
address (``"auto"``, ``"ray://head:10001"``) joins an existing cluster, which outlives us
(:meth:`RayPool.close` disconnects). A pool made while Ray is already initialised in this
process uses that connection and leaves it open.
Each item is one task ``@ray.remote(num_cpus=1, max_retries=0, retry_exceptions=False)``
(research note ecosystem.md section 7: a worker that dies is retried, an exception in ``fn`` is a
result, not a retry). The retries are ours, not Ray's: a task whose worker process or node died
(:data:`RETRYABLE`: ``WorkerCrashedError``, ``NodeDiedError``, ``OutOfMemoryError``,
``ObjectLostError``) is submitted again by :meth:`RayPool.map`, up to ``max_retries`` extra
attempts, exactly as :class:`engine.parallel.LocalPool` does, so ``Result.attempts`` counts the
attempts truthfully (Ray's internal retries are invisible to the driver). Ray keeps its worker
processes between tasks, so the per-process cache :func:`engine.parallel.warm` keeps simulations
and robot models warm there too.

Work submitted from a driver dies with the driver: for a run that must outlive an SSH session,
submit it as a store job (``cell layout search --submit``, run by ``cell worker`` under
systemd) or as a Ray Job (``ray job submit -- cell layout search ...``).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from typing import Any

from engine.errors import BadInput

from .parallel import CANCELLED, MAX_RETRIES, OnResult, Result, call_task

__all__ = ["RETRYABLE", "RayPool", "ray_available"]

#: Names of the ``ray.exceptions`` of a task whose worker (or node, or result) was lost: the
#: task is submitted again. Any other ``RayError`` ends the task with ``ok=False``.
RETRYABLE = ("WorkerCrashedError", "NodeDiedError", "OutOfMemoryError", "ObjectLostError")

_remote: Any = None
_done_init: set[int] = set()


#: Seconds to wait for a cluster's head node to accept a connection.
CONNECT_TIMEOUT = 5.0


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """Refuse at once a ``HOST:PORT`` or ``ray://HOST:PORT`` address nobody listens on
    (``ray.init`` would otherwise wait for minutes). ``auto`` and other forms are left to Ray."""
    import socket

    host_port = address.removeprefix("ray://")
    host, sep, port = host_port.rpartition(":")
    if not sep or not port.isdigit() or not host:
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise BadInput(f"cannot reach the Ray cluster at {address} ({exc}); check the address "
                       "(HOST:PORT of the head node, or ray://HOST:10001) or run without "
                       "--cluster") from None


def ray_available() -> bool:
    """Whether ray can be imported here."""
    try:
        import ray  # noqa: F401
    except ImportError:
        return False
    return True


def _run(fn: Callable[[Any], Any], item: Any,
         initializer: Callable[[], None] | None) -> tuple[bool, Any]:
    if initializer is not None and id(initializer) not in _done_init:
        initializer()
        _done_init.add(id(initializer))
    return call_task(fn, item)


def _died(exc: Exception, what: str = "worker died") -> str:
    """``Result.error`` of a task Ray could not run: ``"worker died: Type: message"``."""
    return f"{what}: {type(exc).__name__}: {exc}"[:2000]


class RayPool:
    """Tasks on Ray (see the module docstring).

    Parameters
    ----------
    address : str
        ``"local"`` (private 2-CPU local Ray) or a Ray address for ``ray.init``.
    n_workers : int, optional
        Informative only (Ray schedules by the cluster's CPUs); default the cluster's CPUs.
    initializer : callable, optional
        Run once per Ray worker process before its first task of this pool.
    num_cpus : int
        CPUs of the local Ray (``address="local"`` only).
    max_retries : int
        Extra attempts of a task whose worker died (:data:`RETRYABLE`).
    """

    name = "ray"

    def __init__(self, address: str, *, n_workers: int | None = None,
                 initializer: Callable[[], None] | None = None, num_cpus: int = 2,
                 max_retries: int = MAX_RETRIES) -> None:
        try:
            import ray
        except ImportError:
            raise BadInput("Ray is not installed: pip install 'adaptive-cell[cluster]' "
                           "(or run without --cluster)") from None
        global _remote
        self.address = address
        self.initializer = initializer
        self.max_retries = int(max_retries)
        self._owns = False
        if not ray.is_initialized():
            if address == "local":
                ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False,
                         configure_logging=False)
                self._owns = True
            else:  # join a cluster; close() only disconnects this driver
                check_reachable(address)
                try:
                    ray.init(address=address, log_to_driver=False)
                except (ConnectionError, RuntimeError, TimeoutError) as exc:
                    raise BadInput(f"cannot use the Ray cluster {address!r}: {exc}") from None
                self._owns = True
        if _remote is None:
            _remote = ray.remote(num_cpus=1, max_retries=0, retry_exceptions=False)(_run)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.n_workers = int(n_workers) if n_workers else cpus

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any], *,
            on_result: OnResult | None = None,
            cancel: threading.Event | None = None) -> list[Result]:
        import ray

        retryable = tuple(getattr(ray.exceptions, n) for n in RETRYABLE
                          if hasattr(ray.exceptions, n))
        todo = list(items)
        attempts = dict.fromkeys(range(len(todo)), 0)
        index: dict[Any, int] = {}  # ObjectRef of the current attempt -> item index
        results: dict[int, Result] = {}

        def submit(i: int) -> None:
            attempts[i] += 1
            index[_remote.remote(fn, todo[i], self.initializer)] = i

        def finish(res: Result) -> None:
            results[res.index] = res
            if on_result is not None:
                on_result(res)

        for i in range(len(todo)):
            submit(i)
        while index:
            if cancel is not None and cancel.is_set():
                break
            done, _ = ray.wait(list(index), num_returns=1, timeout=0.1)
            for ref in done:
                i = index.pop(ref)
                try:
                    ok, value = ray.get(ref)
                except retryable as exc:  # the worker died: run the task again
                    if attempts[i] > self.max_retries:
                        finish(Result(i, False, None, _died(exc), attempts[i]))
                    else:
                        submit(i)
                    continue
                except ray.exceptions.RayError as exc:  # not a lost worker: no retry
                    finish(Result(i, False, None, _died(exc, "ray error"), attempts[i]))
                    continue
                finish(Result(i, ok, value if ok else None, "" if ok else value, attempts[i]))
        for ref, i in sorted(index.items(), key=lambda kv: kv[1]):  # cancelled
            ray.cancel(ref, force=True)
            finish(Result(i, False, None, CANCELLED, attempts[i]))
        return [results[i] for i in range(len(todo))]

    def close(self) -> None:
        import ray

        if self._owns and ray.is_initialized():
            ray.shutdown()
        self._owns = False

    def __enter__(self) -> RayPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
