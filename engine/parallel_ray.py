"""The Ray task pool (optional extra ``adaptive-cell[cluster]``; the only module importing ray).

``RayPool(address)`` connects with ``ray.init(address=...)`` -- ``"local"`` starts a private
local Ray with ``num_cpus=2`` (the cell PC) and shuts it down on :meth:`RayPool.close`; any other
address (``"auto"``, ``"ray://head:10001"``) joins an existing cluster, which outlives us
(:meth:`RayPool.close` disconnects). A pool made while Ray is already initialised in this
process uses that connection and leaves it open.
Each item is one task ``@ray.remote(num_cpus=1, max_retries=3, retry_exceptions=False)``
(research note ecosystem.md section 7: a worker that dies is retried by Ray, an exception in
``fn`` is a result, not a retry). Ray keeps its worker processes between tasks, so the per-process
cache :func:`engine.parallel.warm` keeps simulations and robot models warm there too.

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

__all__ = ["RayPool", "ray_available"]

_remote: Any = None
_done_init: set[int] = set()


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
    """

    name = "ray"

    def __init__(self, address: str, *, n_workers: int | None = None,
                 initializer: Callable[[], None] | None = None, num_cpus: int = 2) -> None:
        try:
            import ray
        except ImportError:
            raise BadInput("Ray is not installed: pip install 'adaptive-cell[cluster]' "
                           "(or run without --cluster)") from None
        global _remote
        self.address = address
        self.initializer = initializer
        self._owns = False
        if not ray.is_initialized():
            if address == "local":
                ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False,
                         configure_logging=False)
                self._owns = True
            else:  # join a cluster; close() only disconnects this driver
                ray.init(address=address, log_to_driver=False)
                self._owns = True
        if _remote is None:
            _remote = ray.remote(num_cpus=1, max_retries=MAX_RETRIES,
                                 retry_exceptions=False)(_run)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.n_workers = int(n_workers) if n_workers else cpus

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any], *,
            on_result: OnResult | None = None,
            cancel: threading.Event | None = None) -> list[Result]:
        import ray

        refs = [_remote.remote(fn, item, self.initializer) for item in items]
        index = {ref: i for i, ref in enumerate(refs)}
        results: dict[int, Result] = {}
        waiting = list(refs)
        while waiting:
            if cancel is not None and cancel.is_set():
                break
            done, waiting = ray.wait(waiting, num_returns=1, timeout=0.1)
            for ref in done:
                i = index[ref]
                try:
                    ok, value = ray.get(ref)
                    res = Result(i, ok, value if ok else None, "" if ok else value)
                except ray.exceptions.RayError as exc:  # retries exhausted
                    res = Result(i, False, None, f"worker died: {type(exc).__name__}: {exc}"[:2000],
                                 MAX_RETRIES + 1)
                results[i] = res
                if on_result is not None:
                    on_result(res)
        for ref in waiting:
            ray.cancel(ref, force=True)
            res = Result(index[ref], False, None, CANCELLED)
            results[res.index] = res
            if on_result is not None:
                on_result(res)
        return [results[i] for i in range(len(refs))]

    def close(self) -> None:
        import ray

        if self._owns and ray.is_initialized():
            ray.shutdown()
        self._owns = False

    def __enter__(self) -> RayPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
