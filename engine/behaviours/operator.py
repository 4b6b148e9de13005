"""Operators of a run: who answers confirmation requests (implement :class:`~.state.Operator`).

Requests come from states (``confirm``) and from the executor's autonomy gate. Every request
is published in the run's live status (so a console in another process sees it) and can be
answered by a ``confirm`` / ``decline`` supervision command through the store. How else it is
answered depends on the mode:

* ``none`` (:class:`HeadlessOperator`, the default without a terminal): nobody can answer, so
  :meth:`request_confirmation` raises :class:`OperatorUnavailable` at once. A state then fails
  (it is a :class:`~engine.errors.DeviceError`) and the executor's autonomy gate ends the run,
  each with a message saying how to grant autonomy. A run never hangs waiting.
* ``terminal`` (:class:`TerminalOperator`): asks on the controlling terminal in a background
  thread (the run keeps ticking); the store channel works as well.
* ``store`` (:class:`StoreOperator`): waits for an answer through the store only (a console or
  ``cell runs confirm RUN`` in another process).
"""

from __future__ import annotations

import contextlib
import itertools
import sys
import threading
from collections.abc import Callable
from typing import Literal, TextIO

from ..errors import DeviceError

OperatorMode = Literal["none", "terminal", "store"]
OPERATOR_MODES: tuple[OperatorMode, ...] = ("none", "terminal", "store")


class OperatorUnavailable(DeviceError):
    """A state or outcome needs the operator, and this run has nobody to ask."""

    def __init__(self, message: str) -> None:
        super().__init__(message, device="operator")


class RunOperator:
    """Requests and answers of one run (thread-safe); subclasses decide who may answer."""

    mode: OperatorMode = "store"

    def __init__(self, on_request: Callable[[str, str], None] | None = None) -> None:
        self._lock = threading.Lock()
        self._ids = itertools.count(1)
        self.requests: dict[str, str] = {}
        self._answers: dict[str, bool] = {}
        self._on_request = on_request

    def request_confirmation(self, message: str) -> str:
        """Open a request; returns its id (``q1``, ``q2``, ...)."""
        with self._lock:
            rid = f"q{next(self._ids)}"
            self.requests[rid] = message
        if self._on_request is not None:
            self._on_request(rid, message)
        self.ask(rid, message)
        return rid

    def ask(self, request_id: str, message: str) -> None:
        """Hook: put the question to someone (nothing for the store operator)."""

    def answer(self, request_id: str) -> bool | None:
        """True/False once answered, None while waiting."""
        with self._lock:
            return self._answers.get(request_id)

    def deliver(self, value: bool, request_id: str = "") -> str:
        """Answer ``request_id`` (the oldest open request when ""); returns the id answered.

        Raises
        ------
        KeyError
            No such open request.
        """
        with self._lock:
            open_ids = [r for r in self.requests if r not in self._answers]
            rid = request_id or (open_ids[0] if open_ids else "")
            if rid not in open_ids:
                raise KeyError(request_id or "no open request")
            self._answers[rid] = value
        return rid

    def pending(self) -> dict[str, str]:
        """Open requests: id -> message."""
        with self._lock:
            return {r: m for r, m in self.requests.items() if r not in self._answers}

    def close(self, request_id: str) -> None:
        """Forget a request (answered, or no longer relevant)."""
        with self._lock:
            self.requests.pop(request_id, None)
            self._answers.pop(request_id, None)


class StoreOperator(RunOperator):
    """Answers arrive only through the store (``confirm`` / ``decline`` commands)."""

    mode: OperatorMode = "store"


class HeadlessOperator(RunOperator):
    """No operator: every request is refused at once with how to proceed."""

    mode: OperatorMode = "none"

    def request_confirmation(self, message: str) -> str:
        raise OperatorUnavailable(
            f"the operator must confirm {message!r}, but this run has no terminal; run "
            "`cell run NAME` from a terminal, or with --operator store and answer with `cell runs "
            "confirm`, or grant more autonomy with --autonomy")


class TerminalOperator(RunOperator):
    """Asks ``[y/N]`` on a terminal from a background thread; store answers also count."""

    mode: OperatorMode = "terminal"

    def __init__(self, on_request: Callable[[str, str], None] | None = None,
                 stream_in: TextIO | None = None, stream_out: TextIO | None = None) -> None:
        super().__init__(on_request)
        self._in = stream_in if stream_in is not None else sys.stdin
        self._out = stream_out if stream_out is not None else sys.stderr

    def ask(self, request_id: str, message: str) -> None:
        def run() -> None:
            self._out.write(f"\n[{request_id}] {message} [y/N] ")
            self._out.flush()
            line = self._in.readline()
            with contextlib.suppress(KeyError):  # already answered through the store
                self.deliver(line.strip().lower() in ("y", "yes"), request_id)

        threading.Thread(target=run, name=f"operator-{request_id}", daemon=True).start()


def make_operator(mode: OperatorMode, on_request: Callable[[str, str], None] | None = None
                  ) -> RunOperator:
    """The operator for ``mode`` (see the module docstring)."""
    if mode == "none":
        return HeadlessOperator(on_request)
    if mode == "terminal":
        return TerminalOperator(on_request)
    return StoreOperator(on_request)
