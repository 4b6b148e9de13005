"""Run a blocking cell program one clock tick at a time, so a state's ``update`` never blocks.

The reconfiguration and tool programs of :mod:`engine.programs` are ordinary functions of the
cell that wait through ``cell.clock`` (:func:`engine.ports.wait`). A state must not call them
from ``update`` directly: they would hold the executor for the whole program. A
:class:`ProgramRunner` runs such a function as a **coroutine** in a worker thread with a strict
hand-off: exactly one of the two threads runs at any moment.

* :meth:`ProgramRunner.step` (called from ``update``) lets the program run until it next asks
  the clock to sleep, then returns; it never waits for cell time itself.
* The program sees the cell through a view whose ``clock.sleep(dt)`` does **not** advance time:
  it hands control back to the state and resumes on a later ``step`` once the executor (which
  owns time: it sleeps the cell clock between ticks) has let ``dt`` pass. With a simulated clock
  the physics advances exactly once per tick, whatever the program does; with a wall clock the
  program keeps its real timing.
* :meth:`ProgramRunner.cancel` (from ``preempt``/``on_exit``) makes the pending ``sleep`` raise
  :class:`ProgramCancelled` inside the program, so its ``finally`` blocks (engage brakes, leave
  the tool changer latched) run, and waits for it to unwind.

A :class:`~engine.errors.DeviceError` raised by the program is re-raised by :meth:`step` (the
state's ``tick`` then reports ``failed`` with the reason); any other exception is re-raised as
well and is a bug.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from ...clocked_cell import ClockedCell
from ...ports import Cell, Clock

#: Seconds within which a requested sleep counts as elapsed (float round-off of tick sums).
_EPS = 1e-9


class ProgramCancelled(BaseException):  # noqa: N818 - not an error, a control-flow signal
    """Raised inside a program at its next clock sleep when the state was preempted.

    Derives from ``BaseException`` so that a program's ``except Exception`` does not swallow it.
    """


class _YieldingClock:
    """The program's clock: ``now`` is the cell's time, ``sleep`` yields to the state."""

    def __init__(self, runner: ProgramRunner, clock: Clock) -> None:
        self._runner = runner
        self._clock = clock

    def now(self) -> float:
        return self._clock.now()

    def sleep(self, seconds: float) -> None:
        target = self._clock.now() + max(float(seconds), 0.0)
        while True:
            self._runner._yield()
            if self._clock.now() >= target - _EPS:
                return


class ProgramRunner:
    """A blocking program ``program(cell) -> result`` advanced by :meth:`step`.

    Parameters
    ----------
    program : callable
        Function of the cell; waits only through ``cell.clock``.
    cell : Cell
        The real cell (the program receives a view of it).
    name : str
        Used in the worker thread's name and in messages.
    """

    def __init__(self, program: Callable[[Cell], Any], cell: Cell, name: str = "program"
                 ) -> None:
        self._program = program
        self._view = ClockedCell(cell, _YieldingClock(self, cell.clock))
        self._name = name
        self._to_worker = threading.Semaphore(0)
        self._to_state = threading.Semaphore(0)
        self._thread: threading.Thread | None = None
        self._cancelled = False
        self.done = False
        self.result: Any = None
        self._error: BaseException | None = None

    @property
    def started(self) -> bool:
        """True once the first :meth:`step` started the program."""
        return self._thread is not None

    # -- state side -----------------------------------------------------------------------
    def step(self) -> bool:
        """Run the program until its next clock sleep or its end; True once it has ended.

        Raises whatever the program raised (once, on the step where it ended).
        """
        if self.done:
            return True
        if self._thread is None:
            self._thread = threading.Thread(target=self._main, name=f"cell-{self._name}",
                                            daemon=True)
            self._thread.start()
        self._to_worker.release()
        self._to_state.acquire()
        if self.done and self._error is not None:
            error, self._error = self._error, None
            raise error
        return self.done

    def cancel(self) -> None:
        """Stop the program at its pending sleep and wait until it has unwound (no-op when it
        never started or already ended)."""
        if self.done or self._thread is None:
            self.done = True
            return
        self._cancelled = True
        self._to_worker.release()
        self._to_state.acquire()
        self._error = None

    # -- worker side ----------------------------------------------------------------------
    def _yield(self) -> None:
        self._to_state.release()
        self._to_worker.acquire()
        if self._cancelled:
            raise ProgramCancelled(f"{self._name} preempted")

    def _main(self) -> None:
        self._to_worker.acquire()
        try:
            if self._cancelled:
                raise ProgramCancelled(f"{self._name} preempted")
            self.result = self._program(self._view)
        except ProgramCancelled:
            pass
        except BaseException as exc:  # handed to the state thread, re-raised there
            self._error = exc
        finally:
            self.done = True
            self._to_state.release()
