"""One run of a behaviour: its phases, from taking the cell's run lock to releasing it.

:class:`Run` holds everything of one execution (the machine, the states, the context, the
journal, the operator, the supervision, where it is) and is made by
:meth:`engine.behaviours.executor.Executor.run`; the order of its phases and what an exception
does in each is the table of :mod:`engine.behaviours.executor`. Supervision commands are
handled through :data:`COMMAND_HANDLERS`, one handler per command.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ..capabilities import LinkedCell
from ..errors import BadInput, ControllerLost, EngineError, excerpt
from ..ports import Cell
from ..store import SkillStore
from . import control
from .journal import RunJournal, StoreSkills
from .machine import BehaviourMachine, Hop
from .operator import OperatorUnavailable, make_operator
from .runs import (
    RunOptions,
    RunResult,
    Stop,
    control_summary,
    initial_userdata,
    resolve,
    scope_params,
)
from .schema import Autonomy, Behaviour, autonomy_rank, check_autonomy
from .state import Context, State
from .supervision import Command, Reply, Supervision
from .validate import Registry

__all__ = ["COMMAND_HANDLERS", "IDLE_WALL_SLEEP", "Gate", "Run"]

#: Wall-clock pause [s] per pass while a run waits for a person.
IDLE_WALL_SLEEP = 0.002
#: Transitions a run may take without any cell time passing before it is ended as spinning
#: (validation refuses such cycles; this guards what it cannot see, e.g. a wait of a userdata
#: value that is 0, or a headless confirmation that is refused at once).
MAX_TRANSITIONS_AT_ONE_INSTANT = 1000
#: Journal entries one run may write before it is ended (about 200 bytes each).
MAX_JOURNAL_ENTRIES = 500_000


@dataclass(frozen=True)
class Gate:
    """An outcome held back until the operator answers request ``request``."""

    outcome: str
    request: str


class Run:
    """One run of a behaviour: its machine, states, context, journal, operator, supervision,
    and where it is (made by :meth:`Executor.run`; the phases are in the module docstring).

    Parameters
    ----------
    tree : Behaviour
    machine : BehaviourMachine
        From :meth:`Executor.prepare` (at the start state).
    params : dict
        The run's parameters (defaults filled in, ``file`` paths resolved).
    run_id : str
    cell, store, registry, options, listener
        As given to :class:`Executor`.
    autonomy : {"off", "low", "high", "full"}
        Granted autonomy at the start (the ``autonomy`` command changes it).
    """

    def __init__(self, tree: Behaviour, machine: BehaviourMachine, params: dict[str, Any], *,
                 run_id: str, cell: Cell, store: SkillStore, registry: Registry,
                 options: RunOptions, autonomy: Autonomy,
                 listener: Callable[[dict[str, Any]], None] | None) -> None:
        self.tree = tree
        self.machine = machine
        self.params = params
        self.run_id = run_id
        self.cell = cell
        self.store = store
        self.registry = registry
        self.options = options
        self.autonomy = autonomy
        self.journal = RunJournal(store.db, run_id, cell.clock.now)
        self.journal.listener = listener
        self.operator = make_operator(options.operator, self._requested)
        #: Live status published by the heartbeat (with the open operator requests).
        self.live: dict[str, Any] = {"state": machine.state, "progress": None,
                                     "last_outcome": "", "paused": False,
                                     "autonomy": autonomy}
        self.supervision = Supervision(cell, store.db, self.journal, run_id,
                                       flush_interval=options.flush_interval,
                                       live=self._live_status)
        self.ctx = Context(cell=cell, skills=StoreSkills(store, self.journal,
                                                         lambda: machine.state),
                           journal=self.journal, operator=self.operator,
                           userdata=initial_userdata(tree, options.userdata),
                           params=params)
        self.states: dict[str, State] = {}
        #: Entries per state path (retry limits).
        self.entries: dict[str, int] = {}
        self.leaf = machine.state        # the active leaf
        self.first = True                # the active leaf has not been ticked yet
        self.previous = ""               # the leaf entered before it
        self.last_leaf = machine.state   # the leaf the last transition left
        self.gate: Gate | None = None
        self.paused = False
        self.passes = 0
        self.transitions = 0
        self.instant, self.at_instant = cell.clock.now(), 0
        self.status, self.outcome, self.error, self.last_state = "failed", "", "", ""
        self.t0, self.wall0 = cell.clock.now(), time.monotonic()
        machine.after_change = self.transitioned

    def _live_status(self) -> dict[str, Any]:
        live = {**self.live, "requests": self.operator.pending()}
        if isinstance(self.cell, LinkedCell):   # a cell server that stopped answering
            live["cell_unanswered"] = round(self.cell.unanswered_for(), 1)
        return live

    def _requested(self, rid: str, message: str) -> None:
        self.journal.record("operator_request", id=rid, message=message,
                            state=self.machine.state)

    # -- start and end (steps 2, 3, 12) ---------------------------------------------------
    def acquire(self) -> None:
        """Take the cell's run lock (step 2; raises CellBusy)."""
        summary = {"file": str(self.tree.path), "params": self.params,
                   "autonomy": self.autonomy, "start_at": self.options.start_at or ""}
        control.acquire(self.store.db, self.cell.name, self.run_id, self.tree.name,
                        control_summary(summary), self.options.lease or control.lease_seconds())
        self.t0, self.wall0 = self.cell.clock.now(), time.monotonic()

    def execute(self) -> None:
        """Journal the start, set up the states and pass through the loop until it stops."""
        o = self.options
        self.journal.record("run_started", behaviour=self.tree.name, file=str(self.tree.path),
                            parameters=self.params, userdata=o.userdata,
                            autonomy=self.autonomy, start_at=o.start_at or "",
                            cell=self.cell.name, operator=self.operator.mode,
                            **({} if o.seed is None else {"seed": o.seed}))
        self.supervision.start()
        try:
            self.set_up_states()
            while True:
                self.step()
        except Stop as stop:
            self.status, self.error = stop.status, stop.error
        self.outcome = self.machine.finished() or ""

    def set_up_states(self) -> None:
        """Make every leaf's state and call its ``setup`` (step 3; refuses with Stop)."""
        try:
            for path, leaf in self.machine.leaves.items():
                scope = scope_params(self.machine, leaf, self.params, self.ctx.userdata)
                args = {k: resolve(v, scope, self.ctx.userdata) for k, v in leaf.spec.args.items()}
                self.states[path] = self.registry[leaf.spec.type](path, args)
            for st in self.states.values():
                st.setup(self.ctx)
        except EngineError as exc:
            self.journal.record("error", where="setup", error=str(exc),
                                error_type=type(exc).__name__)
            raise Stop("failed", f"refused before anything moved: {exc}") from None

    def crashed(self, exc: BaseException) -> None:
        """An exception escaped the loop (a bug, KeyboardInterrupt): stop the cell safely."""
        self.error = (f"the run stopped: {exc}" if isinstance(exc, ControllerLost)
                      else f"{type(exc).__name__}: {exc}")
        self.status = "aborted" if isinstance(exc, KeyboardInterrupt) else "failed"
        self.supervision.safe_stop()
        self.supervision.drain()
        self.journal.record("error", where="executor", error=self.error,
                            error_type=type(exc).__name__)

    def end(self) -> None:
        """Stop the heartbeat, journal ``run_ended``, write the index and release the lock
        (step 12)."""
        self.supervision.stop()
        self.last_state = self.last_leaf if self.machine.finished() else self.machine.state
        self.journal.record("run_ended", status=self.status, outcome=self.outcome,
                            last_state=self.last_state, error=self.error)
        try:
            self.journal.flush()
        finally:
            control.release(self.store.db, self.cell.name, self.run_id,
                            {"status": self.status, "outcome": self.outcome,
                             "last_state": self.last_state, "error": self.error,
                             "transitions": self.transitions})

    def result(self) -> RunResult:
        """How the run ended."""
        ok = self.status == "finished" and bool(self.tree.outcomes) and \
            self.outcome == self.tree.outcomes[0]
        try:
            now = self.cell.clock.now()
        except ControllerLost:      # the cell stopped answering: the last time journalled
            now = self.journal.last_t
        return RunResult(self.run_id, self.tree.name, self.status, self.outcome,
                         self.last_state, self.error, self.transitions,
                         now - self.t0, time.monotonic() - self.wall0, ok)

    # -- the loop (steps 4-11) ------------------------------------------------------------
    def step(self) -> None:
        """One pass: supervise, then hold, wait for the operator, or tick the active state
        and take its outcome (raises Stop when the run ends)."""
        self.passes += 1
        action = self.supervise()
        if action is not None:
            action()
        elif self.supervision.lost_lock:
            self._lost_lock()
        elif self.first and self.paused:
            self.live["paused"] = True
            self.idle()
        elif self.gate is not None:
            self.await_operator(self.gate)
        else:
            if self.first:
                self.enter()
            outcome = self.tick()
            if outcome is not None and not self.gate_outcome(outcome):
                self.exit()
                self.take(outcome, forced=False)

    def supervise(self) -> Callable[[], None] | None:
        """Answer every pending command by :data:`COMMAND_HANDLERS` (step 4); returns the flow
        action of the first that asked for one."""
        try:
            commands = self.supervision.commands()
        except EngineError as exc:
            self.supervision.stop_state(self.states[self.leaf], self.ctx, active=not self.first,
                                        abort=True)
            raise Stop("failed", f"cannot read supervision commands: {exc}") from None
        action: Callable[[], None] | None = None
        first = ""
        for command in commands:
            if action is not None:
                reply = Reply(False, f"ignored: {first} came first")
            else:
                handler = COMMAND_HANDLERS.get(command.name, Run._unknown)
                reply = handler(self, command)
                action, first = reply.action, command.name
            self.supervision.reply(command, reply)
        return action

    def enter(self) -> None:
        """The active leaf is entered: journal it, check retry limits, resolve its arguments
        (step 5)."""
        self._count_entries()
        self.previous = self.leaf
        self.live.update(state=self.leaf, paused=False, progress=None)
        leaf = self.machine.leaves[self.leaf]
        scope = scope_params(self.machine, leaf, self.params, self.ctx.userdata)
        try:
            self.states[self.leaf].args = {k: resolve(v, scope, self.ctx.userdata)
                                           for k, v in leaf.spec.args.items()}
        except BadInput as exc:
            raise Stop("failed", f"state {self.leaf!r}: {exc}") from None

    def tick(self) -> str | None:
        """Tick the active state (step 6); returns its outcome, or None (after the tick's
        sleep) while it runs."""
        st = self.states[self.leaf]
        try:
            outcome = st.tick(self.ctx, self.first)
        except ControllerLost:      # ends the run: Executor.run -> Run.crashed (safe stop)
            raise
        except Exception as exc:
            self.journal.record("error", where=self.leaf, error=str(exc),
                                error_type=type(exc).__name__)
            self.supervision.stop_state(st, self.ctx, active=True, abort=True)
            raise Stop("failed", f"bug in state {self.leaf!r} ({type(st).__name__}): "
                                 f"{type(exc).__name__}: {exc}") from None
        self.first = False
        if self.passes % 10 == 0:
            self.supervision.drain()
            prog = st.progress()
            self.live["progress"] = None if prog is None else round(float(prog), 3)
        if outcome is None:
            self.cell.clock.sleep(self.options.tick)
        return outcome

    def gate_outcome(self, outcome: str) -> bool:
        """Hold ``outcome`` for the operator when it needs more autonomy than the run has
        (step 7); returns whether it is held."""
        need = self.machine.required_autonomy(self.leaf, outcome)
        if autonomy_rank(need) <= autonomy_rank(self.autonomy):
            return False
        message = (f"state {self.leaf!r} reports {outcome!r}, which needs autonomy {need!r}; "
                   f"the run has {self.autonomy!r}. Take it?")
        try:
            rid = self.operator.request_confirmation(message)
        except OperatorUnavailable:
            self.exit()
            raise Stop("failed", f"outcome {outcome!r} of state {self.leaf!r} needs autonomy "
                                 f"{need!r} but the run has {self.autonomy!r} and no operator "
                                 f"can confirm it; rerun with --autonomy {need}, or from a "
                                 "terminal, or with --operator store and confirm with `cell "
                                 "runs confirm`") from None
        self.gate = Gate(outcome, rid)
        return True

    def await_operator(self, gate: Gate) -> None:
        """A held outcome: wait, or take it once confirmed (or the autonomy was raised); end
        the run as preempted when declined (step 7)."""
        answer = self.operator.answer(gate.request)
        if answer is None and autonomy_rank(self.machine.required_autonomy(
                self.leaf, gate.outcome)) > autonomy_rank(self.autonomy):
            self.idle()
            return
        self.operator.close(gate.request)
        self.gate = None
        self.exit()
        if answer is False:
            raise Stop("preempted", f"the operator declined outcome {gate.outcome!r} of state "
                                    f"{self.leaf!r}")
        self.take(gate.outcome, forced=False)

    def exit(self) -> None:
        """``on_exit`` of the active state (step 8)."""
        self.supervision.call(self.states[self.leaf].on_exit, self.ctx, self.leaf, "on_exit")

    def take(self, outcome: str, *, forced: bool) -> None:
        """Follow ``outcome`` of the active leaf to the next leaf (step 9); raises Stop at an
        outcome of the behaviour (step 10)."""
        if outcome not in self.machine.leaves[self.leaf].spec.transitions:
            raise Stop("failed", f"state {self.leaf!r} has no outcome {outcome!r}")
        try:
            self.machine.fire(outcome, forced=forced)
        except Exception as exc:
            self.supervision.safe_stop()
            raise Stop("failed", f"transition {self.leaf!r} --{outcome}--> failed: "
                                 f"{exc}") from None
        self.last_leaf, self.leaf, self.first = self.leaf, self.machine.state, True
        self.live.update(last_outcome=outcome, state=self.leaf)
        self.supervision.drain()
        if self.machine.finished() is not None:
            raise Stop("finished")
        self._check_spinning()

    def _check_spinning(self) -> None:
        """End the run (failed, cell safe-stopped) when it went round
        :data:`MAX_TRANSITIONS_AT_ONE_INSTANT` transitions without cell time passing, or
        wrote :data:`MAX_JOURNAL_ENTRIES` journal entries."""
        now = self.cell.clock.now()
        if now > self.instant:
            self.instant, self.at_instant = now, 0
        self.at_instant += 1
        if self.at_instant > MAX_TRANSITIONS_AT_ONE_INSTANT:
            self.supervision.safe_stop()
            raise Stop("failed", f"the run went round {self.at_instant - 1} transitions at cell "
                                 f"time {now:.3f} s without any time passing (last "
                                 f"{self.last_leaf!r} -> {self.leaf!r}): a cycle of states that "
                                 "take no time; give it a retry_limit or a wait of more than 0 s")
        if self.journal.entries_recorded > MAX_JOURNAL_ENTRIES:
            self.supervision.safe_stop()
            raise Stop("failed", f"the run wrote {MAX_JOURNAL_ENTRIES} journal entries, the "
                                 f"limit per run (last {self.last_leaf!r} -> {self.leaf!r}); a "
                                 "cycle that runs too often: slow it down or bound it with a "
                                 "retry_limit")

    def transitioned(self, hop: Hop) -> None:
        """The machine's ``after_state_change``: journal the ``transition``."""
        self.transitions += 1
        self.journal.record("transition", state=hop.source, outcome=hop.outcome, to=hop.dest,
                            forced=hop.forced)

    def idle(self) -> None:
        """Wait for a person (paused, or an operator request): cell time passes, and a little
        wall time too so that a manual clock does not spin a core."""
        self.cell.clock.sleep(self.options.tick)
        time.sleep(IDLE_WALL_SLEEP)

    # -- command handlers (COMMAND_HANDLERS) ----------------------------------------------
    def _pause(self, command: Command) -> Reply:
        self.paused = True
        return Reply(result="pausing: the run holds before the next state")

    def _resume(self, command: Command) -> Reply:
        self.paused = False
        return Reply()

    def _set_autonomy(self, command: Command) -> Reply:
        try:
            self.autonomy = check_autonomy(command.arg)
        except BadInput as exc:
            return Reply(False, str(exc))
        self.live["autonomy"] = self.autonomy
        return Reply()

    def _confirm(self, command: Command) -> Reply:
        return self._deliver(True, command.arg)

    def _decline(self, command: Command) -> Reply:
        return self._deliver(False, command.arg)

    def _deliver(self, answer: bool, request: str) -> Reply:
        try:
            return Reply(result="answered " + self.operator.deliver(answer, request))
        except KeyError:
            return Reply(False, "no open operator request to answer")

    def _force(self, command: Command) -> Reply:
        outcomes = list(self.machine.leaves[self.leaf].spec.transitions)
        if command.arg not in outcomes:
            return Reply(False, f"state {excerpt(self.leaf)} has no outcome "
                                f"{excerpt(command.arg)}; its outcomes are {outcomes}")

        def force() -> None:
            if not self.first:
                st = self.states[self.leaf]
                self.supervision.call(st.preempt, self.ctx, self.leaf, "preempt")
                self.exit()
            self.gate = None
            self.take(command.arg, forced=True)

        return Reply(action=force)

    def _preempt(self, command: Command) -> Reply:
        return Reply(action=lambda: self._stop_by_operator(command.name, abort=False))

    def _abort(self, command: Command) -> Reply:
        return Reply(action=lambda: self._stop_by_operator(command.name, abort=True))

    def _unknown(self, command: Command) -> Reply:
        return Reply(False, f"unknown command {excerpt(command.name)}; expected one of "
                            f"{list(COMMAND_HANDLERS)}")

    def _stop_by_operator(self, name: str, *, abort: bool) -> None:
        self.supervision.stop_state(self.states[self.leaf], self.ctx, active=not self.first,
                                    abort=abort)
        raise Stop("aborted" if abort else "preempted",
                   f"{name} by the operator in state {self.leaf!r}")

    def _lost_lock(self) -> None:
        self.supervision.stop_state(self.states[self.leaf], self.ctx, active=not self.first,
                                    abort=True)
        raise Stop("failed", "lost the cell's run lock (heartbeat too late); the cell was "
                             "stopped")

    def _count_entries(self) -> None:
        """Journal ``state_entered`` for the active leaf and every including state entered
        since the previous leaf; Stop past a retry limit."""
        for path in self.machine.entered(self.previous, self.leaf):
            n = self.entries[path] = self.entries.get(path, 0) + 1
            limit = self.machine.spec(path).retry_limit
            self.journal.record("state_entered", state=path, entry=n)
            if limit is not None and n > limit + 1:
                raise Stop("failed", f"state {path!r} was entered {n} times; its retry_limit "
                                     f"is {limit}")


#: Supervision command -> its handler; one entry per command of :data:`control.COMMANDS`.
COMMAND_HANDLERS: dict[str, Callable[[Run, Command], Reply]] = {
    "pause": Run._pause, "resume": Run._resume, "autonomy": Run._set_autonomy,
    "confirm": Run._confirm, "decline": Run._decline, "force": Run._force,
    "preempt": Run._preempt, "abort": Run._abort}
