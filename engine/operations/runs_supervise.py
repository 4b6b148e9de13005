"""Supervise and follow a live run from any process, through the store.

The executor holding the cell polls its supervision channel every tick
(:mod:`engine.behaviours.control`); :func:`supervise` queues one command there for the active
(or the named) run and waits for the executor's answer. ``cell runs pause|...`` and the
console's keys both call it. :func:`live_runs` and :func:`run_journal` are what a view of the
run reads.

Commands (:data:`engine.behaviours.control.COMMANDS`): ``pause``, ``resume``, ``preempt``,
``abort``, ``force OUTCOME``, ``autonomy LEVEL``, ``confirm [REQUEST]``, ``decline [REQUEST]``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..behaviours import control
from ..behaviours.journal import read_journal
from ..errors import BadInput
from ..store import SkillStore

#: Result of a command the executor has not answered within the wait.
NOT_YET_HANDLED = "sent (not yet handled)"
#: Wall-clock period [s] of looking for the executor's answer.
ANSWER_POLL = 0.02


@dataclass(frozen=True)
class Reply:
    """The executor's answer to one supervision command.

    Attributes
    ----------
    run : str
        The run the command went to.
    command, arg : str
    result : str
        What the executor did (``pausing: the run holds before the next state``, ``answered
        q1``), or :data:`NOT_YET_HANDLED`.
    handled : bool
        False when the wait ended before the executor answered.
    """

    run: str
    command: str
    arg: str
    result: str
    handled: bool

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON: run, command, arg, result."""
        return {"run": self.run, "command": self.command, "arg": self.arg,
                "result": self.result}


def supervise(store: SkillStore, command: str, arg: str = "", *, run: str | None = None,
              user: str | None = None, wait: float = 5.0) -> Reply:
    """Send ``command`` to the active run (or ``run``) and wait up to ``wait`` seconds for
    the executor's answer.

    Raises
    ------
    NotFound
        No run is active (or ``run`` is not running), or several are and none was named.
    BadInput
        An unknown command, a missing argument, a negative wait, or the executor refused the
        command (``force: state 'x' has no outcome 'y'; its outcomes are [...]``).
    """
    if not wait >= 0:
        raise BadInput(f"wait must be >= 0 s, got {wait}")
    live = control.active_run(store.db, run)
    cell, run_id = str(live["cell"]), str(live["run"])
    cid = control.send_command(store.db, cell, run_id, command, arg, user)
    end = time.monotonic() + wait
    while True:
        done = control.command_result(store.db, cell, cid)
        if done is not None:
            if not done.get("ok", True):
                raise BadInput(f"{command}: {done.get('result')}")
            return Reply(run_id, command, arg, str(done.get("result", "")), True)
        if time.monotonic() >= end:
            return Reply(run_id, command, arg, NOT_YET_HANDLED, False)
        time.sleep(ANSWER_POLL)


def live_runs(store: SkillStore) -> list[dict[str, Any]]:
    """The live document of every cell's run (running or ended; ``stale`` when its process
    stopped beating), as :func:`engine.behaviours.control.live_status` gives them."""
    return control.live_status(store.db)


def is_active(live: Mapping[str, Any] | None) -> bool:
    """Whether a live document is a run going on now."""
    return bool(live and live.get("status") == "running" and not live.get("stale"))


def run_journal(store: SkillStore, run: str) -> list[dict[str, Any]]:
    """Journal entries of ``run`` in order (empty before the first flush)."""
    return read_journal(store.db, run)


__all__ = ["ANSWER_POLL", "NOT_YET_HANDLED", "Reply", "is_active", "live_runs", "run_journal",
           "supervise"]
