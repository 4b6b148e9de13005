"""Run a behaviour on a cell: validation, run lock, ticking, autonomy, supervision, journal.

>>> result = Executor(tree, cell=cell, store=store,
...                   options=RunOptions(autonomy="full")).run()       # doctest: +SKIP
>>> result.status, result.outcome                                      # doctest: +SKIP
('finished', 'finished')

One run at a time per cell, across processes (:mod:`engine.behaviours.control`). Supervision
commands arrive through the store from any process and are polled every tick: ``pause``
(hold before the next state is entered; the active state is never interrupted), ``resume``,
``preempt`` (stop now: the active state's ``preempt`` and ``on_exit``; if the cell is then not
safe — a brake or plunger released, the arm moving — ``cell.safe_stop()``), ``abort`` (stop
now: ``preempt``, always ``cell.safe_stop()``, ``on_exit``), ``force OUTCOME`` (the active
state is preempted and OUTCOME taken as if reported, without autonomy gating), ``autonomy
LEVEL`` and ``confirm`` / ``decline`` (answers to operator requests).

Autonomy (FlexBE): an outcome whose required level exceeds the run's waits for the operator
(:mod:`engine.behaviours.operator`); raising the run's autonomy releases it; ``decline`` ends
the run as ``preempted``. Without anyone to ask the run fails at once, saying how to grant
autonomy.

Order of calls and what an exception does
------------------------------------------
(The transitions README's "Callback execution order" table is the model; ``S`` is the active
state, ``T`` the next one.)

==  ===============================================  ======  ===================================
#   step                                             state   exception raised here
==  ===============================================  ======  ===================================
1   parameters (relative ``file`` paths from the     —       refused: nothing moved, no lock
    behaviour file's folder), :func:`validate`               taken (BehaviourError / BadInput)
    (tree, skills, devices, components, files)
2   run lock (:func:`control.acquire`)               —       refused: ``cell busy ...``
3   ``State.__init__`` of every leaf, then           —       refused (``failed``); lock released,
    ``State.setup(ctx)`` of every leaf                       nothing moved
4   poll supervision commands (every tick)           S       store errors: run ``failed``, safe
                                                             stop
5   (entering S) resolve ``$userdata`` args,         S       bug: run ``failed``, ``preempt``,
    journal ``state_entered``, retry limit                   ``safe_stop``, ``on_exit``
6   ``S.on_enter`` (first tick), ``S.update``        S       DeviceError -> outcome ``failed``
    (every tick; via ``State.tick``)                         (journal ``state_failed``); other
                                                             -> run ``failed`` + safe stop
7   outcome gate: autonomy, operator request         S       no operator: run ``failed``
8   ``S.on_exit``                                    S       recorded (``error``); the
                                                             transition still happens
9   ``machine.fire``: transitions' prepare_event,    S -> T  run ``failed`` + safe stop; the
    before_state_change, STATE CHANGE,                       state change persists, no rollback
    after_state_change (journal ``transition``),             (as in transitions)
    finalize_event; repeated for every included
    behaviour that ends
10  T is an outcome of the behaviour: run            —       —
    ``finished`` with that outcome
11  ``cell.drain_events()`` (every 10 ticks and      T       recorded, ignored
    after each transition), ``cell.clock.sleep``
12  end (any way): journal ``run_ended``, index      —       recorded; the lock expires by
    entry, lock released (``control.release``)               itself if release fails
==  ===============================================  ======  ===================================

Preempt and abort run ``S.preempt`` -> (abort: ``cell.safe_stop``) -> ``S.on_exit``; an
exception in one is recorded and the next still runs; ``safe_stop`` never raises.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from ..errors import BadInput, EngineError
from ..ports import Cell
from ..store import SkillStore
from . import control
from .journal import RunJournal, StoreSkills
from .machine import BehaviourMachine, Leaf
from .operator import OperatorUnavailable, RunOperator, make_operator
from .runs import RunOptions, RunResult, Stop, control_summary, resolve, unsafe_reasons
from .schema import Autonomy, Behaviour, autonomy_rank, check_autonomy
from .state import Context, State
from .supervision import Supervision
from .validate import Registry, default_registry, missing_parameters, validate
from .values import resolve_file_params

__all__ = ["Executor", "RunOptions", "RunResult", "resolve", "unsafe_reasons"]
#: Wall-clock pause [s] per tick while a run waits for a person.
IDLE_WALL_SLEEP = 0.002

class Executor(Supervision):
    """Runs one behaviour tree once (see the module docstring).

    Parameters
    ----------
    tree : Behaviour
        From :func:`~engine.behaviours.format.load_tree`.
    cell : Cell
    store : SkillStore
        The workspace's store: skills, and (``store.db``) lock, commands and journal.
    registry : mapping, optional
        State types (default: the state library).
    options : RunOptions, optional
    listener : callable, optional
        Called with every journal entry as it is recorded (progress display).
    """

    def __init__(self, tree: Behaviour, *, cell: Cell, store: SkillStore,
                 registry: Registry | None = None, options: RunOptions | None = None,
                 listener: Callable[[dict[str, Any]], None] | None = None) -> None:
        self.tree = tree
        self.cell = cell
        self.store = store
        self.db = store.db
        self.registry = default_registry() if registry is None else registry
        self.options = options or RunOptions()
        self.listener = listener
        self.autonomy: Autonomy = check_autonomy(self.options.autonomy)
        self.run_id = ""
        self.paused = False
        self._status: dict[str, Any] = {}
        self._lost_lock = False

    # -- public ---------------------------------------------------------------------------
    def prepare(self) -> tuple[dict[str, Any], BehaviourMachine]:
        """Parameters of the run and its machine, after validation (step 1; raises)."""
        params = resolve_file_params(self.tree, {**self.tree.defaults(), **self.options.params})
        missing = missing_parameters(self.tree, params)
        if missing:
            raise BadInput(f"behaviour {self.tree.name!r} needs parameter(s) {missing}; pass "
                           + " ".join(f"--param {m}=VALUE" for m in missing))
        validate(self.tree, registry=self.registry, skills=StoreSkills(self.store),
                 cell=self.cell, params=self.options.params)
        machine = BehaviourMachine(self.tree)
        if self.options.start_at:
            machine.start_at(self.options.start_at)
        return params, machine

    def run(self) -> RunResult:
        """Validate, take the lock, run to the end, release; returns how it ended.

        Raises
        ------
        BehaviourError, BadInput
            The behaviour or the options are not valid (nothing moved).
        CellBusy
            Another run holds the cell.
        """
        params, machine = self.prepare()
        lease = self.options.lease or control.lease_seconds()
        self.run_id = control.new_run_id()
        summary = {"file": str(self.tree.path), "params": params,
                   "autonomy": self.autonomy, "start_at": self.options.start_at or ""}
        control.acquire(self.db, self.cell.name, self.run_id, self.tree.name,
                        control_summary(summary), lease)
        wall0, t0 = time.monotonic(), self.cell.clock.now()
        journal = RunJournal(self.db, self.run_id, self.cell.clock.now)
        if self.listener is not None:
            journal.listener = self.listener
        self.journal = journal
        self.operator: RunOperator = make_operator(self.options.operator, self._on_request)
        stop = threading.Event()
        beat = threading.Thread(target=self._heartbeat, args=(stop,), daemon=True,
                                name=f"heartbeat-{self.run_id}")
        self._machine = machine
        self._last_leaf = machine.state
        self._transitions = 0
        status, error, outcome = "failed", "", ""
        try:
            journal.record("run_started", behaviour=self.tree.name, file=str(self.tree.path),
                           parameters=params, userdata=self.options.userdata,
                           autonomy=self.autonomy, start_at=self.options.start_at or "",
                           cell=self.cell.name, operator=self.operator.mode)
            beat.start()
            status, error = self._run(params, machine)
            outcome = machine.finished() or ""
        except BaseException as exc:  # KeyboardInterrupt / SIGTERM: leave the cell safe
            error = f"{type(exc).__name__}: {exc}"
            status = "aborted" if isinstance(exc, KeyboardInterrupt) else "failed"
            self._safe_stop()
            self._drain()
            journal.record("error", where="executor", error=error, error_type=type(exc).__name__)
            if not isinstance(exc, KeyboardInterrupt | EngineError):
                raise
        finally:
            stop.set()
            if beat.is_alive():
                beat.join(timeout=5.0)
            last = self._last_leaf if machine.finished() else self._machine.state
            journal.record("run_ended", status=status, outcome=outcome, last_state=last,
                           error=error)
            try:
                journal.flush()
            finally:
                control.release(self.db, self.cell.name, self.run_id,
                                {"status": status, "outcome": outcome, "last_state": last,
                                 "error": error, "transitions": self._transitions})
        ok = status == "finished" and bool(self.tree.outcomes) and \
            outcome == self.tree.outcomes[0]
        return RunResult(self.run_id, self.tree.name, status, outcome, last, error,
                         self._transitions, self.cell.clock.now() - t0,
                         time.monotonic() - wall0, ok)

    # -- the loop -------------------------------------------------------------------------
    def _run(self, params: dict[str, Any], machine: BehaviourMachine) -> tuple[str, str]:
        userdata: dict[str, Any] = {}
        todo = [self.tree]
        while todo:  # declared userdata of every behaviour; outer declarations win
            b = todo.pop(0)
            for k, v in b.userdata.items():
                userdata.setdefault(k, v)
            todo.extend(b.subs.values())
        userdata.update(self.options.userdata)
        skills = StoreSkills(self.store, self.journal, lambda: machine.state)
        ctx = Context(cell=self.cell, skills=skills, journal=self.journal,
                      operator=self.operator, userdata=userdata, params=params)
        self.ctx = ctx
        states: dict[str, State] = {}
        try:
            for path, leaf in machine.leaves.items():
                scope = self._scope_params(machine, leaf, params, userdata)
                args = {k: resolve(v, scope, userdata) for k, v in leaf.spec.args.items()}
                states[path] = self.registry[leaf.spec.type](path, args)
            for st in states.values():
                st.setup(ctx)
        except EngineError as exc:
            self.journal.record("error", where="setup", error=str(exc),
                                error_type=type(exc).__name__)
            return "failed", f"refused before anything moved: {exc}"
        try:
            return self._loop(machine, states, params, ctx)
        except Stop as stop:
            return stop.status, stop.error

    def _scope_params(self, machine: BehaviourMachine, leaf: Leaf, params: dict[str, Any],
                      userdata: Mapping[str, Any]) -> dict[str, Any]:
        if not leaf.scope:
            return params
        chain = []
        scope = leaf.scope
        while scope:
            chain.append(scope)
            scope = scope.rpartition(".")[0]
        values = params
        owner = self.tree
        for path in reversed(chain):  # file paths: defaults from the sub's file, args from ours
            sub, spec = machine.scopes[path]
            given = {k: resolve(v, values, userdata) for k, v in spec.args.items()}
            values = {**resolve_file_params(sub, sub.defaults()),
                      **resolve_file_params(sub, given, owner.path)}
            owner = sub
        return values

    def _loop(self, machine: BehaviourMachine, states: dict[str, State],
              params: dict[str, Any], ctx: Context) -> tuple[str, str]:
        tick = self.options.tick
        entries: dict[str, int] = {}
        leaf = machine.state
        first = True
        gate: tuple[str, str] | None = None     # (outcome, request id) awaiting the operator
        n = 0
        self._status = {"state": leaf, "progress": None, "last_outcome": "", "paused": False,
                        "autonomy": self.autonomy}
        prev = ""
        while True:
            n += 1
            command = self._poll()
            st = states[leaf]
            if command is not None:
                kind, arg = command
                if kind in ("preempt", "abort"):
                    self._stop_now(st, ctx, active=not first, abort=kind == "abort")
                    raise Stop("aborted" if kind == "abort" else "preempted",
                                f"{kind} by the operator in state {leaf!r}")
                if kind == "force":
                    if not first:
                        self._call(st.preempt, ctx, leaf, "preempt")
                        self._call(st.on_exit, ctx, leaf, "on_exit")
                    leaf, first = self._take(machine, states, leaf, arg, True)
                    gate = None
                    continue
            if self._lost_lock:
                self._stop_now(st, ctx, active=not first, abort=True)
                raise Stop("failed", "lost the cell's run lock (heartbeat too late); the "
                                      "cell was stopped")
            if first and self.paused:
                self._status.update(paused=True)
                self._idle(tick)
                continue
            if gate is not None:
                outcome, rid = gate
                answer = self.operator.answer(rid)
                if answer is None and autonomy_rank(machine.required_autonomy(leaf, outcome)) \
                        > autonomy_rank(self.autonomy):
                    self._idle(tick)
                    continue
                self.operator.close(rid)
                gate = None
                if answer is False:
                    self._call(st.on_exit, ctx, leaf, "on_exit")
                    raise Stop("preempted", f"the operator declined outcome {outcome!r} of "
                                             f"state {leaf!r}")
                self._call(st.on_exit, ctx, leaf, "on_exit")
                leaf, first = self._take(machine, states, leaf, outcome, False)
                continue
            if first:
                self._count_entries(entries, prev, leaf, machine)
                prev = leaf
                self._status.update(state=leaf, paused=False, progress=None)
                scope = self._scope_params(machine, machine.leaves[leaf], params, ctx.userdata)
                try:
                    st.args = {k: resolve(v, scope, ctx.userdata)
                               for k, v in machine.leaves[leaf].spec.args.items()}
                except BadInput as exc:
                    raise Stop("failed", f"state {leaf!r}: {exc}") from None
            try:
                result = st.tick(ctx, first)
            except Exception as exc:
                self.journal.record("error", where=leaf, error=str(exc),
                                    error_type=type(exc).__name__)
                self._stop_now(st, ctx, active=True, abort=True)
                raise Stop("failed", f"bug in state {leaf!r} ({type(st).__name__}): "
                                      f"{type(exc).__name__}: {exc}") from None
            first = False
            if n % 10 == 0:
                self._drain()
                prog = st.progress()
                self._status["progress"] = None if prog is None else round(float(prog), 3)
            if result is None:
                self.cell.clock.sleep(tick)
                continue
            outcome = result
            need = machine.required_autonomy(leaf, outcome)
            if autonomy_rank(need) > autonomy_rank(self.autonomy):
                message = (f"state {leaf!r} reports {outcome!r}, which needs autonomy "
                           f"{need!r}; the run has {self.autonomy!r}. Take it?")
                try:
                    rid = self.operator.request_confirmation(message)
                except OperatorUnavailable:
                    self._call(st.on_exit, ctx, leaf, "on_exit")
                    raise Stop("failed", f"outcome {outcome!r} of state {leaf!r} needs "
                                f"autonomy {need!r} but the run has {self.autonomy!r} and no "
                                f"operator can confirm it; rerun with --autonomy {need}, or "
                                "from a terminal, or with --operator store and confirm with "
                                "`cell runs confirm`") from None
                gate = (outcome, rid)
                continue
            self._call(st.on_exit, ctx, leaf, "on_exit")
            leaf, first = self._take(machine, states, leaf, outcome, False)

    def _idle(self, tick: float) -> None:
        """Wait for a person (paused, or an operator request): cell time passes, and a little
        wall time too so that a manual clock does not spin a core."""
        self.cell.clock.sleep(tick)
        time.sleep(IDLE_WALL_SLEEP)

    def _take(self, machine: BehaviourMachine, states: dict[str, State], leaf: str,
              outcome: str, forced: bool) -> tuple[str, bool]:
        """Follow ``outcome``; returns the new leaf (raises _Stop at a behaviour outcome)."""
        spec = machine.leaves[leaf].spec
        if outcome not in spec.transitions:
            raise Stop("failed", f"state {leaf!r} has no outcome {outcome!r}")
        try:
            hops = machine.fire(outcome)
        except Exception as exc:
            self._safe_stop()
            raise Stop("failed", f"transition {leaf!r} --{outcome}--> failed: {exc}") from None
        self._last_leaf = leaf
        for hop in hops:
            self._transitions += 1
            self.journal.record("transition", state=hop.source, outcome=hop.outcome,
                                to=hop.dest, forced=forced)
        self._status.update(last_outcome=outcome, state=machine.state)
        self._drain()
        done = machine.finished()
        if done is not None:
            raise Stop("finished")
        return machine.state, True

    def _count_entries(self, entries: dict[str, int], old: str, new: str,
                       machine: BehaviourMachine) -> None:
        parts = new.split(".")
        old_prefixes = {".".join(old.split(".")[:i + 1]) for i in range(len(old.split(".")))}
        for i in range(len(parts)):
            path = ".".join(parts[:i + 1])
            if path in old_prefixes and path != new:
                continue
            entries[path] = entries.get(path, 0) + 1
            spec = machine.leaves[path].spec if path in machine.leaves else \
                machine.scopes[path][1] if path in machine.scopes else None
            limit = spec.retry_limit if spec is not None else None
            self.journal.record("state_entered", state=path, entry=entries[path])
            if limit is not None and entries[path] > limit + 1:
                raise Stop("failed", f"state {path!r} was entered {entries[path]} times; its "
                                      f"retry_limit is {limit}")

    # -- supervision ----------------------------------------------------------------------
