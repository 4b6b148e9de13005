"""A behaviour tree as a `transitions` HierarchicalMachine, built from data.

* Every state of the behaviour is a machine state; a ``type: behaviour`` state is a compound
  state whose children are the included behaviour's states plus one *final* child per outcome
  of that behaviour. The behaviour's own outcomes are final top-level states.
* Every mapped outcome is one transition with trigger ``outcome:<name>`` from the state to its
  target. There are no auto transitions (``to_<state>``), events are queued, invalid triggers
  raise, and no callback is a string: the only callback is a callable passed in.
* State paths use ``.`` as separator (``pick.approach``), so names may contain ``_``.

The executor ticks the active *leaf* state; :meth:`BehaviourMachine.fire` takes an outcome,
follows it, and keeps following the outcome of every included behaviour that just finished,
until a leaf or a top-level outcome is reached.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from transitions.extensions.nesting import HierarchicalMachine, NestedState

from ..errors import BadInput
from .schema import SUB_BEHAVIOUR, Behaviour, StateSpec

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
    """One transition taken: ``source --outcome--> dest``."""

    source: str
    outcome: str
    dest: str


def _join(prefix: str, name: str) -> str:
    return f"{prefix}{SEPARATOR}{name}" if prefix else name


class BehaviourMachine:
    """The hierarchical machine of a loaded, valid behaviour tree.

    Parameters
    ----------
    tree : Behaviour
        From :func:`~engine.behaviours.format.load_tree`, validated.
    after_change : callable, optional
        Called as ``after_change(source, trigger, dest)`` after every state change (the
        machine's ``after_state_change`` callback).
    """

    def __init__(self, tree: Behaviour,
                 after_change: Callable[[str, str, str], None] | None = None) -> None:
        self.tree = tree
        self.leaves: dict[str, Leaf] = {}
        #: Final state path -> (path of the including state or "", outcome).
        self.finals: dict[str, tuple[str, str]] = {}
        #: Compound state path -> (included behaviour, its state spec in the parent).
        self.scopes: dict[str, tuple[Behaviour, StateSpec]] = {}
        self._after = after_change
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
            out.append({"name": outcome, "final": True})
        return out

    def _changed(self, event: Any) -> None:
        if self._after is not None:
            source = event.transition.source if event.transition is not None else ""
            self._after(source, event.event.name, self.model.state)

    @property
    def state(self) -> str:
        """Path of the current state (a leaf, or a top-level outcome when done)."""
        return str(self.model.state)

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

    def fire(self, outcome: str) -> list[Hop]:
        """Take ``outcome`` of the current leaf, then the outcome of every included behaviour
        that ends by it; returns the hops taken (the last ``dest`` is the new state)."""
        hops: list[Hop] = []
        trigger, source = outcome, self.state
        while True:
            self.model.trigger(TRIGGER_PREFIX + trigger)  # type: ignore[attr-defined]
            dest = self.state
            hops.append(Hop(source, trigger, dest))
            final = self.finals.get(dest)
            if final is None or final[0] == "":
                return hops
            source, trigger = final

    def required_autonomy(self, leaf: str, outcome: str) -> str:
        """Highest autonomy needed along ``outcome`` of ``leaf`` and the outcomes of every
        included behaviour it ends (FlexBE: container outcomes carry autonomy too)."""
        from .schema import AUTONOMY_LEVELS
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
