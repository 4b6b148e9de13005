"""A behaviour tree as a `transitions` HierarchicalMachine, built from data.

* Every state of the behaviour is a machine state; a ``type: behaviour`` state is a compound
  state whose children are the included behaviour's states plus one *final* child per outcome
  of that behaviour. The behaviour's own outcomes are final top-level states.
* Every mapped outcome is one transition with trigger ``outcome:<name>`` from the state to its
  target. There are no auto transitions (``to_<state>``), events are queued, invalid triggers
  raise, and no callback is a string: every callback is a callable bound here.
* State paths use ``.`` as separator (``pick.approach``), so names may contain ``_``.

The executor ticks the active *leaf* state; :meth:`BehaviourMachine.fire` triggers an outcome.
The machine's own callbacks do the rest: the ``on_final`` callback of an included behaviour's
final state triggers that outcome in the including behaviour (queued, so it runs after the
transition that reached it has finished), until a leaf or a top-level outcome is reached; the
``after_state_change`` callback reports every state change as a :class:`Hop` to
:attr:`BehaviourMachine.after_change` (the executor journals it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

from transitions.extensions.nesting import HierarchicalMachine, NestedState

from ..errors import BadInput
from .schema import AUTONOMY_LEVELS, SUB_BEHAVIOUR, Behaviour, StateSpec

SEPARATOR = "."
TRIGGER_PREFIX = "outcome:"


class _State(NestedState):
    separator = SEPARATOR


class _Machine(HierarchicalMachine):
    state_cls = _State


class _Model:
    """The machine's model: holds ``state`` only (no callbacks live on it)."""

    state: str = ""


@dataclass(frozen=True)
class Leaf:
    """A state the executor ticks.

    Attributes
    ----------
    path : str
        Dotted path (``pick.approach``).
    spec : StateSpec
    owner : Behaviour
        The behaviour the state is written in (scope of ``$param`` references).
    scope : str
        Path of the including state ("" at the top level).
    """

    path: str
    spec: StateSpec
    owner: Behaviour
    scope: str


@dataclass(frozen=True)
class Hop:
    """One transition taken: ``source --outcome--> dest``; ``forced`` when the operator chose
    the outcome (``force``) instead of the state."""

    source: str
    outcome: str
    dest: str
    forced: bool


def _join(prefix: str, name: str) -> str:
    return f"{prefix}{SEPARATOR}{name}" if prefix else name


class BehaviourMachine:
    """The hierarchical machine of a loaded, valid behaviour tree.

    Parameters
    ----------
    tree : Behaviour
        From :func:`~engine.behaviours.format.load_tree`, validated.
    after_change : callable, optional
        Called as ``after_change(hop)`` after every state change (the machine's
        ``after_state_change`` callback), an included behaviour's outcome included. May also be
        set later through the attribute of that name (the executor sets it when a run starts).
    """

    def __init__(self, tree: Behaviour,
                 after_change: Callable[[Hop], None] | None = None) -> None:
        self.tree = tree
        self.leaves: dict[str, Leaf] = {}
        #: Final state path -> (path of the including state or "", outcome).
        self.finals: dict[str, tuple[str, str]] = {}
        #: Compound state path -> (included behaviour, its state spec in the parent).
        self.scopes: dict[str, tuple[Behaviour, StateSpec]] = {}
        self.after_change = after_change
        transitions: list[dict[str, Any]] = []
        states = self._states(tree, "", transitions)
        self.model = _Model()
        self.machine = _Machine(model=self.model, states=states, transitions=transitions,
                                initial=self.initial_leaf(""), auto_transitions=False,
                                queued=True, send_event=True, ignore_invalid_triggers=False,
                                after_state_change=[self._changed])

    def _states(self, b: Behaviour, prefix: str, transitions: list[dict[str, Any]]
                ) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        for spec in b.states.values():
            path = _join(prefix, spec.name)
            entry: dict[str, Any] = {"name": spec.name}
            if spec.type == SUB_BEHAVIOUR:
                sub = b.subs[spec.behaviour]
                self.scopes[path] = (sub, spec)
                entry["children"] = self._states(sub, path, transitions)
                entry["initial"] = sub.initial
            else:
                self.leaves[path] = Leaf(path, spec, b, prefix)
            for outcome, target in spec.transitions.items():
                transitions.append({"trigger": TRIGGER_PREFIX + outcome, "source": path,
                                    "dest": _join(prefix, target)})
            out.append(entry)
        for outcome in b.outcomes:
            self.finals[_join(prefix, outcome)] = (prefix, outcome)
            final: dict[str, Any] = {"name": outcome, "final": True}
            if prefix:  # an included behaviour ends: its state in the parent reports outcome
                final["on_final"] = [partial(self._included_ended, outcome)]
            out.append(final)
        return out

    def _included_ended(self, outcome: str, event: Any) -> None:
        self.model.trigger(TRIGGER_PREFIX + outcome, **event.kwargs)  # type: ignore[attr-defined]

    def _changed(self, event: Any) -> None:
        if self.after_change is not None:
            self.after_change(Hop(event.transition.source,
                                  event.event.name[len(TRIGGER_PREFIX):], self.model.state,
                                  bool(event.kwargs.get("forced", False))))

    @property
    def state(self) -> str:
        """Path of the current state (a leaf, or a top-level outcome when done)."""
        return str(self.model.state)

    def spec(self, path: str) -> StateSpec:
        """The declaration of the leaf or including state at ``path``."""
        leaf = self.leaves.get(path)
        return leaf.spec if leaf is not None else self.scopes[path][1]

    @staticmethod
    def entered(old: str, new: str) -> list[str]:
        """Paths entered going from leaf ``old`` ("" at the start) to leaf ``new``, outermost
        first: ``new`` and every including state of it that does not include ``old``."""
        if SEPARATOR not in new:
            return [new]
        old_parts = old.split(SEPARATOR)
        outer = {SEPARATOR.join(old_parts[:i + 1]) for i in range(len(old_parts))}
        parts = new.split(SEPARATOR)
        paths = (SEPARATOR.join(parts[:i + 1]) for i in range(len(parts)))
        return [p for p in paths if p == new or p not in outer]

    def initial_leaf(self, path: str) -> str:
        """The leaf entered when ``path`` ("" for the top) is entered."""
        while path == "" or path in self.scopes:
            b = self.tree if path == "" else self.scopes[path][0]
            path = _join(path, b.initial)
        return path

    def start_at(self, path: str) -> str:
        """Make ``path`` (a state, dotted inside sub-behaviours) the current state; returns
        the leaf that becomes active.

        Raises
        ------
        BadInput
            No such state.
        """
        if path not in self.leaves and path not in self.scopes:
            known = sorted(self.leaves)
            raise BadInput(f"--start-at {path!r}: no such state; use one of {known[:20]}"
                           + (" ..." if len(known) > 20 else ""))
        leaf = self.initial_leaf(path)
        self.machine.set_state(leaf, self.model)
        return leaf

    def fire(self, outcome: str, *, forced: bool = False) -> None:
        """Take ``outcome`` of the current leaf, then the outcome of every included behaviour
        that ends by it; each state change is reported to :attr:`after_change`.

        Raises
        ------
        transitions.MachineError, AttributeError
            The current state has no such outcome (another state has it; no state has it).
        Exception
            Whatever ``after_change`` raised; state changes already made persist (as in
            `transitions`: no rollback).
        """
        self.model.trigger(TRIGGER_PREFIX + outcome, forced=forced)  # type: ignore[attr-defined]

    def required_autonomy(self, leaf: str, outcome: str) -> str:
        """Highest autonomy needed along ``outcome`` of ``leaf`` and the outcomes of every
        included behaviour it ends (FlexBE: container outcomes carry autonomy too)."""
        info = self.leaves[leaf]
        spec, owner, scope = info.spec, info.owner, info.scope
        need = 0
        while True:
            need = max(need, AUTONOMY_LEVELS.index(spec.required_autonomy(outcome)))
            target = spec.transitions.get(outcome, "")
            if not scope or target not in owner.outcomes:
                return AUTONOMY_LEVELS[need]
            outcome = target
            parent = scope.rpartition(SEPARATOR)[0]
            spec = self.scopes[scope][1]
            owner = self.tree if not parent else self.scopes[parent][0]
            scope = parent

    def finished(self) -> str | None:
        """The behaviour outcome reached, or None while running."""
        final = self.finals.get(self.state)
        return final[1] if final is not None and final[0] == "" else None
