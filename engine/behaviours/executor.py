"""Run a behaviour on a cell: validation, run lock, ticking, autonomy, supervision, journal.

>>> result = Executor(tree, cell=cell, store=store,
...                   options=RunOptions(autonomy="full")).run()       # doctest: +SKIP
>>> result.status, result.outcome                                      # doctest: +SKIP
('finished', 'finished')

:class:`Executor` is the public face: it validates (:meth:`Executor.prepare`) and makes one
:class:`~engine.behaviours.run.Run` per :meth:`Executor.run`, which holds that run's state and
goes through the phases below (its methods of the same names). One run at a time per cell,
across processes (:mod:`engine.behaviours.control`).

Supervision commands arrive through the store from any process and are polled every pass
(:class:`~engine.behaviours.supervision.Supervision`); :data:`COMMAND_HANDLERS` says what each
means: ``pause`` (hold before the next state is entered; the active state is never
interrupted), ``resume``, ``preempt`` (stop now: the active state's ``preempt`` and
``on_exit``; if the cell is then not safe — a brake or plunger released, the arm moving —
``cell.safe_stop()``), ``abort`` (stop now: ``preempt``, always ``cell.safe_stop()``,
``on_exit``), ``force OUTCOME`` (the active state is preempted and OUTCOME taken as if
reported, without autonomy gating), ``autonomy LEVEL`` and ``confirm`` / ``decline`` (answers
to operator requests). After the first flow command of a poll (force, preempt, abort) the
later commands of that poll are answered ``ignored``.

Autonomy (FlexBE): an outcome whose required level exceeds the run's waits for the operator
(:mod:`engine.behaviours.operator`); raising the run's autonomy releases it; ``decline`` ends
the run as ``preempted``. Without anyone to ask the run fails at once, saying how to grant
autonomy.

Order of calls and what an exception does
------------------------------------------
(The transitions README's "Callback execution order" table is the model; ``S`` is the active
state, ``T`` the next one.)

==  ================================================  ======  ==================================
#   step (method)                                     state   exception raised here
==  ================================================  ======  ==================================
1   :meth:`Executor.prepare`: parameters (relative    —       refused: nothing moved, no lock
    ``file`` paths from the behaviour file's                  taken (BehaviourError / BadInput)
    folder), :func:`validate` (tree, skills,
    devices, components, files)
2   :meth:`Run.acquire`: run lock                     —       refused: ``cell busy ...``
    (:func:`control.acquire`)
3   :meth:`Run.set_up_states`: ``State.__init__``     —       refused (``failed``); lock
    of every leaf, then ``State.setup(ctx)`` of               released, nothing moved
    every leaf
4   :meth:`Run.supervise` (every pass): poll the      S       store errors: run ``failed``,
    commands, answer each by its handler, then do             stopped as by ``abort``
    the flow action asked for
5   :meth:`Run.enter` (entering S): resolve           S       bug: run ``failed``, ``preempt``,
    ``$userdata`` args, journal ``state_entered``,            ``safe_stop``, ``on_exit``
    retry limit
6   :meth:`Run.tick`: ``S.on_enter`` (first tick),    S       DeviceError -> outcome ``failed``
    ``S.update`` (every tick; via ``State.tick``)             (journal ``state_failed``); other
                                                              -> run ``failed`` + safe stop
7   :meth:`Run.gate_outcome` (autonomy, operator      S       no operator: run ``failed``
    request), :meth:`Run.await_operator`
8   :meth:`Run.exit`: ``S.on_exit``                   S       recorded (``error``); the
                                                              transition still happens
9   :meth:`Run.take`: ``machine.fire``:               S -> T  run ``failed`` + safe stop; the
    transitions' prepare_event, before_state_change,          state change persists, no
    STATE CHANGE, on_final (an included behaviour             rollback (as in transitions)
    ends: its outcome is queued in the parent),
    after_state_change (:meth:`Run.transitioned`
    journals ``transition``), finalize_event; then
    the queued outcome, the same way
10  T is an outcome of the behaviour: run             —       —
    ``finished`` with that outcome
11  ``cell.drain_events()`` (every 10 passes and      T       recorded, ignored
    after each transition), ``cell.clock.sleep``
12  :meth:`Run.end` (any way): journal                —       recorded; the lock expires by
    ``run_ended``, index entry, lock released                 itself if release fails
    (``control.release``)
==  ================================================  ======  ==================================

Preempt and abort run ``S.preempt`` -> (abort: ``cell.safe_stop``) -> ``S.on_exit``; an
exception in one is recorded and the next still runs; ``safe_stop`` never raises
(:meth:`Supervision.stop_state`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from ..errors import BadInput, EngineError
from ..ports import Cell
from ..store import SkillStore
from . import control
from .journal import StoreSkills
from .machine import BehaviourMachine
from .run import COMMAND_HANDLERS, Run
from .runs import (
    RunOptions,
    RunResult,
    resolve,
    unsafe_reasons,
)
from .schema import Autonomy, Behaviour, check_autonomy
from .validate import Registry, default_registry, missing_parameters, validate
from .values import resolve_file_params

__all__ = ["COMMAND_HANDLERS", "Executor", "Run", "RunOptions", "RunResult", "resolve",
           "unsafe_reasons"]


class Executor:
    """Runs one behaviour tree once per :meth:`run` (see the module docstring).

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
        self.registry = default_registry() if registry is None else registry
        self.options = options or RunOptions()
        self.listener = listener
        self.autonomy: Autonomy = check_autonomy(self.options.autonomy)
        #: Id of the latest run ("" before the first).
        self.run_id = ""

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
        self.run_id = control.new_run_id()
        run = Run(self.tree, machine, params, run_id=self.run_id, cell=self.cell,
                  store=self.store, registry=self.registry, options=self.options,
                  autonomy=self.autonomy, listener=self.listener)
        run.acquire()
        try:
            run.execute()
        except BaseException as exc:  # KeyboardInterrupt / SIGTERM: leave the cell safe
            run.crashed(exc)
            if not isinstance(exc, KeyboardInterrupt | EngineError):
                raise
        finally:
            run.end()
        return run.result()
