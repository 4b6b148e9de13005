"""Shared pieces of the state library: polling a :class:`~engine.ports.Motion`, running a
blocking program step-wise, loading skills, and failing with a reason.

Every state here follows the lifecycle of :mod:`engine.behaviours.state`: long work is started
in ``on_enter`` (a device :class:`~engine.ports.Motion`, or a :class:`ProgramRunner`) and polled
in ``update``, which never blocks; ``preempt`` and ``on_exit`` cancel whatever still runs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

from ...errors import BadInput, DeviceError, DeviceFault, EngineError, NotFound
from ...ports import Cell, Motion, MotionStatus
from ..state import Context, State
from ._runner import ProgramRunner


class LibraryState(State):
    """A state that can fail for a reason that is not a device error (bad query, bad plan).

    ``self._failure`` set in ``on_enter`` makes the next ``update`` record ``state_failed`` and
    report ``failed``; subclasses check :meth:`_failed` first in ``update``.
    """

    def __init__(self, name: str, args: Any) -> None:
        super().__init__(name, args)
        self._failure = ""

    def arg(self, key: str) -> Any:
        """Argument ``key``, or its declared default when not given (or given as null)."""
        value = self.args.get(key)
        return self.ARGS[key].default if value is None and key in self.ARGS else value

    def setup(self, ctx: Context) -> None:
        """Refuse the run when a skill argument names no skill, or one of a kind the state does
        not accept (the validator checks this too; this is the last line before motion)."""
        for key, spec in self.ARGS.items():
            if spec.type != "skill" or self.args.get(key) is None:
                continue
            name = str(self.args[key])
            kind = ctx.skills.kind_of(name)
            if kind is None:
                raise NotFound(f"state {self.name!r}: skill {name!r} ({key}) is not in the "
                               "store; teach it or fix the name (cell skills ls)")
            if spec.kinds and kind not in spec.kinds:
                raise BadInput(f"state {self.name!r}: skill {name!r} is a {kind}, but "
                               f"{type(self).__name__} accepts {list(spec.kinds)} for {key}")

    def _fail_later(self, reason: str) -> None:
        self._failure = reason

    def _failed(self, ctx: Context) -> bool:
        if not self._failure:
            return False
        ctx.journal.record("state_failed", state=self.name, device="", error=self._failure,
                           error_type="StateError")
        self._failure = ""
        return True

    def _fail_now(self, ctx: Context, reason: str) -> str:
        """Record ``reason`` as ``state_failed`` and return ``failed`` (for ``update``)."""
        self._fail_later(reason)
        self._failed(ctx)
        return "failed"

    def on_enter(self, ctx: Context) -> None:
        self._failure = ""


class MotionState(LibraryState):
    """A state that starts one device :class:`Motion` and reports ``done`` when it succeeds.

    Lifecycle: ``on_enter`` calls :meth:`start_motion` (subclasses) and keeps the handle;
    ``update`` polls it: RUNNING -> ``None``; SUCCEEDED -> :meth:`succeeded` (``done`` by
    default); FAILED -> the motion's :class:`~engine.errors.DeviceError` is raised (so the state
    reports ``failed`` with the device's reason); STOPPED (cancelled by someone else) -> a
    :class:`~engine.errors.DeviceFault` saying so. ``preempt`` and ``on_exit`` cancel a motion
    that still runs.
    """

    DEVICE: ClassVar[str] = "arm"

    def __init__(self, name: str, args: Any) -> None:
        super().__init__(name, args)
        self.motion: Motion | None = None

    def start_motion(self, ctx: Context) -> Motion | None:
        """Start the device action; ``None`` when there is nothing to do (already there)."""
        raise NotImplementedError

    def succeeded(self, ctx: Context) -> str:
        """Outcome once the motion succeeded."""
        return "done"

    def on_enter(self, ctx: Context) -> None:
        super().on_enter(ctx)
        self.motion = None
        self.motion = self.start_motion(ctx)

    def update(self, ctx: Context) -> str | None:
        if self._failed(ctx):
            return "failed"
        motion = self.motion
        if motion is None:
            return self.succeeded(ctx)
        status = motion.status
        if status is MotionStatus.RUNNING:
            return None
        self.motion = None
        if status is MotionStatus.SUCCEEDED:
            return self.succeeded(ctx)
        if status is MotionStatus.FAILED:
            raise motion.error or DeviceFault(f"{self.DEVICE} failed without a reason "
                                              f"in state {self.name!r}", device=self.DEVICE)
        raise DeviceFault(f"{self.DEVICE} motion of state {self.name!r} was stopped before it "
                          "ended (cancelled by the device or another client)",
                          device=self.DEVICE)

    def progress(self) -> float | None:
        """``progress`` of the running motion (None when none runs)."""
        return None if self.motion is None else float(self.motion.progress)

    def preempt(self, ctx: Context) -> None:
        self._cancel()

    def on_exit(self, ctx: Context) -> None:
        self._cancel()

    def _cancel(self) -> None:
        if self.motion is not None and self.motion.status is MotionStatus.RUNNING:
            self.motion.cancel()
        self.motion = None


class ProgramState(LibraryState):
    """A state that runs a blocking cell program (:mod:`engine.programs`) step-wise.

    Lifecycle: ``on_enter`` builds a :class:`ProgramRunner` over :meth:`program` (nothing runs
    yet); each ``update`` advances the program to its next clock sleep
    (:meth:`ProgramRunner.step`) and reports :meth:`finished` once it returned. A
    :class:`~engine.errors.DeviceError` from the program becomes ``failed`` with its reason.
    A non-device :class:`~engine.errors.EngineError` from the program (it refused its input:
    a rail target out of range, a plan that does not start at the current layout) becomes
    ``failed`` too. The program's :class:`~engine.programs.report.ProgramReport` is journalled
    as ``program`` when it ends.

    ``preempt`` and ``on_exit`` (a forced outcome) cancel a program still running: it unwinds
    from its pending clock sleep (:class:`ProgramCancelled`), then the state calls
    ``cell.safe_stop()`` — the arm holds, brakes and plungers engage where they can, and the
    tool changer stays latched, so a part that was being carried does not fall. The run then
    continues (forced outcome) or ends (abort) from that safe state.
    """

    def __init__(self, name: str, args: Any) -> None:
        super().__init__(name, args)
        self.runner: ProgramRunner | None = None

    def program(self, ctx: Context) -> Callable[[Cell], Any]:
        """The function of the cell to run (built from ``self.args``)."""
        raise NotImplementedError

    def finished(self, ctx: Context, result: Any) -> str:
        """Outcome once the program returned ``result``."""
        return "done"

    def on_enter(self, ctx: Context) -> None:
        super().on_enter(ctx)
        self.runner = None
        self.runner = ProgramRunner(self.program(ctx), ctx.cell, f"{type(self).__name__}"
                                    f"({self.name})")

    def update(self, ctx: Context) -> str | None:
        if self._failed(ctx):
            return "failed"
        runner = self.runner
        if runner is None:
            return None
        try:
            ended = runner.step()
        except DeviceError:
            self.runner = None
            raise
        except EngineError as exc:      # the program refused its input (range, plan, name)
            self.runner = None
            return self._fail_now(ctx, str(exc))
        if not ended:
            return None
        self.runner = None
        to_dict = getattr(runner.result, "to_dict", None)
        if callable(to_dict):
            ctx.journal.record("program", state=self.name, report=to_dict())
        return self.finished(ctx, runner.result)

    def preempt(self, ctx: Context) -> None:
        self._cancel(ctx)

    def on_exit(self, ctx: Context) -> None:
        self._cancel(ctx)

    def _cancel(self, ctx: Context) -> None:
        runner, self.runner = self.runner, None
        if runner is not None and runner.started and not runner.done:
            runner.cancel()
            ctx.cell.safe_stop()
        elif runner is not None:
            runner.cancel()


def load_skill(ctx: Context, name: str) -> tuple[str, int, Any]:
    """``(kind, version, object)`` of skill ``name`` (the source journals the use)."""
    return ctx.skills.load(name)
