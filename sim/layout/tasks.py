"""How the simulation's independent pieces of work reach a task pool without knowing it.

A multi-start (:mod:`sim.layout.multistart`), a batch of layout problems and a layout search
(:mod:`sim.search.placement`) each consist of independent tasks ``fn(item)``. They take the
pool as a plain map-like callable, :class:`TaskMap`: ``map_fn(fn, items)`` returns one
:class:`TaskOutcome` per item, in item order. The composition root passes a task pool's map
(``functools.partial(pool.map, on_result=..., cancel=...)`` of :mod:`engine.parallel`, whose
``Result`` has exactly these fields); :func:`serial_map` runs the tasks here, one after the
other.

Tasks that keep expensive state warm between calls in one worker process (a built programme,
a robot model) take a :data:`Cache`: ``cache(key, build)`` returns the value stored under
``key``, building it with ``build()`` the first time (``engine.parallel.warm`` in a pool's
worker); :func:`no_cache` builds every time.

``fn`` must be importable by name (a module-level function, or a ``functools.partial`` of one)
and ``items`` picklable, for pools that run them in other processes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

__all__ = ["Cache", "Outcome", "TaskMap", "TaskOutcome", "no_cache", "serial_map"]

T = TypeVar("T")


class TaskOutcome(Protocol):
    """What became of one task: its value, or why there is none."""

    @property
    def ok(self) -> bool:
        """Whether ``fn(item)`` returned."""
        ...

    @property
    def value(self) -> Any:
        """What it returned (None when not ok)."""
        ...

    @property
    def error(self) -> str:
        """Why not ok: ``"Type: message"``, a dead worker, a cancelled map ("" when ok)."""
        ...


class TaskMap(Protocol):
    """``map_fn(fn, items)``: one :class:`TaskOutcome` per item, in item order."""

    def __call__(self, fn: Callable[[Any], Any], items: Sequence[Any], /
                 ) -> Sequence[TaskOutcome]: ...


#: ``cache(key, build)``: the value kept under ``key`` in this process, built once.
Cache = Callable[[str, Callable[[], Any]], Any]


def no_cache(key: str, build: Callable[[], T]) -> T:
    """A :data:`Cache` that keeps nothing: ``build()`` every time."""
    return build()


@dataclass(frozen=True)
class Outcome:
    """A :class:`TaskOutcome` of :func:`serial_map`."""

    ok: bool
    value: Any = None
    error: str = ""


def serial_map(fn: Callable[[Any], Any], items: Sequence[Any], /) -> list[Outcome]:
    """A :class:`TaskMap` that runs every task here, in order; an exception is an outcome."""
    out = []
    for item in items:
        try:
            out.append(Outcome(True, fn(item)))
        except Exception as exc:  # a task's failure is an outcome, as on a pool
            out.append(Outcome(False, error=f"{type(exc).__name__}: {exc}"))
    return out
