"""Validation before anything moves (``cell check FILE``; also run by the executor at start).

Checks, each reported with ``file:line`` and the fix:

1. the file's structure and types (:mod:`engine.behaviours.format`);
2. every state type exists in the state registry; arguments are known, required ones given,
   literal values of the declared type; references name declared parameters and userdata;
3. every outcome of every state is mapped, to a state or an outcome of the behaviour, and
   nothing else is mapped; autonomy levels are given for real outcomes only;
4. the initial state exists and every state is reachable from it;
5. every cycle passes through a state with a ``retry_limit`` or a loop-safe state
   (:attr:`State.LOOP_SAFE`, e.g. ``wait``);
6. every referenced skill exists in the store with a kind the state's argument accepts, and
   every referenced device and component exists in the cell;
7. included behaviours get arguments for their parameters, have every outcome mapped, and are
   validated in turn with the values they are given;
8. every ``file`` parameter names an existing file; a relative path is taken from the folder
   of the behaviour file it is written in (:func:`~engine.behaviours.values.resolve_file_param`,
   the rule the executor uses too): defaults and ``--param`` values from the behaviour's own
   file, literal arguments of an including state from the including file.

A behaviour with problems cannot be started (:func:`validate` raises).
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ..ports import Cell
from .cycles import unguarded_cycles
from .format import is_bad_ref, param_fix, param_value_problem
from .schema import SUB_BEHAVIOUR, Behaviour, BehaviourError, Problem, Ref, StateSpec, Where
from .state import ArgSpec, SkillSource, State
from .values import resolve_file_params

Registry = Mapping[str, type[State]]

#: Device names every cell has (hexapods come from ``cell.hexapods``).
FIXED_DEVICES = ("arm", "tool_changer", "gripper", "screwdriver", "rail", "table", "wrist")
#: Marker for a value that is not known at check time (a parameter without a default).
UNKNOWN = object()


def default_registry() -> dict[str, type[State]]:
    """The state library's :data:`~engine.behaviours.library.STATE_TYPES` (empty if absent)."""
    try:
        from .library import STATE_TYPES
    except ImportError:  # pragma: no cover - the library is part of the package
        return {}
    return dict(STATE_TYPES)


def cell_devices(cell: Cell) -> set[str]:
    """Device names of ``cell``: the fixed devices plus its hexapods."""
    return set(FIXED_DEVICES) | set(cell.hexapods)


def cell_components(cell: Cell) -> set[str]:
    """Component names of ``cell`` (couplings and calibrated frames)."""
    return {c.name for c in cell.components()} | set(cell.frames.names())


def _suggest(word: str, options: Any) -> str:
    hits = difflib.get_close_matches(word, sorted(options), n=1, cutoff=0.6)
    return f"did you mean {hits[0]!r}? " if hits else ""


def _list(options: Any, limit: int = 12) -> str:
    items = sorted(options)
    more = f" and {len(items) - limit} more" if len(items) > limit else ""
    return str(items[:limit])[:-1] + more + "]"


class _Checker:
    def __init__(self, registry: Registry, skills: SkillSource | None, cell: Cell | None,
                 userdata_keys: set[str]) -> None:
        self.registry = registry
        self.skills = skills
        self.devices = cell_devices(cell) if cell is not None else None
        self.components = cell_components(cell) if cell is not None else None
        self.userdata_keys = userdata_keys
        self.problems: list[Problem] = []
        self._seen: set[tuple[str, int, str]] = set()
        self._kinds: dict[str, str | None] = {}

    def add(self, where: Where, message: str, fix: str) -> None:
        key = (str(where.path), where.line, message)
        if key not in self._seen:
            self._seen.add(key)
            self.problems.append(Problem(where, message, fix))

    # -- one behaviour --------------------------------------------------------------------
    def files(self, b: Behaviour, values: Mapping[str, Any], written_in: Path,
              where: Callable[[str], Where]) -> dict[str, Any]:
        """``values`` of ``b``'s parameters with ``file`` paths resolved
        (:func:`resolve_file_params`, relative to ``written_in``); a missing file is a problem
        at ``where(name)`` naming the parameter, the value and the resolved path."""
        resolved = resolve_file_params(b, values, written_in)
        for name, value in values.items():
            pspec = b.parameters.get(name)
            if pspec is None or pspec.type != "file" or not isinstance(value, str) or not value:
                continue
            path, folder = Path(resolved[name]), written_in.parent.absolute()
            if not path.is_file():
                state = "is a folder" if path.is_dir() else "does not exist"
                self.add(where(name), f"file parameter {name!r} of {b.name!r} is {value!r}, "
                         f"resolved to {path}, which {state}", "create the file or give "
                         f"another path (a relative one is taken from {folder})")
        return resolved

    def behaviour(self, b: Behaviour, params: Mapping[str, Any], chain: tuple[str, ...]) -> None:
        for spec in b.states.values():
            outcomes = self.state(b, spec, params, chain)
            if outcomes is not None:
                self.transitions(b, spec, outcomes)
        self.graph(b)

    def state(self, b: Behaviour, spec: StateSpec, params: Mapping[str, Any],
              chain: tuple[str, ...]) -> tuple[str, ...] | None:
        if spec.type == SUB_BEHAVIOUR:
            return self.sub(b, spec, params, chain)
        cls = self.registry.get(spec.type)
        if cls is None:
            self.add(spec.at("type"), f"state {spec.name!r} has unknown type {spec.type!r}",
                     f"{_suggest(spec.type, self.registry)}use a type from the library "
                     f"({_list([*self.registry, SUB_BEHAVIOUR])})")
            return None
        for arg in spec.args:
            if arg not in cls.ARGS:
                self.add(spec.at(f"args.{arg}"), f"state {spec.name!r} ({spec.type}) has no "
                         f"argument {arg!r}", f"{_suggest(arg, cls.ARGS)}its arguments are "
                         f"{_list(cls.ARGS)}")
        for arg, aspec in cls.ARGS.items():
            if arg not in spec.args:
                if aspec.required and aspec.default is None:
                    self.add(spec.where, f"state {spec.name!r} ({spec.type}) needs argument "
                             f"{arg!r} ({aspec.type}{': ' + aspec.doc if aspec.doc else ''})",
                             f"add 'args: {{{arg}: ...}}'")
                continue
            self.arg(b, spec, arg, aspec, spec.args[arg], params)
        return cls.outcomes()

    def value(self, b: Behaviour, spec: StateSpec, name: str, raw: Any,
              params: Mapping[str, Any]) -> Any:
        """Value of an argument at check time (UNKNOWN for userdata or unset parameters)."""
        where = spec.at(f"args.{name}")
        if is_bad_ref(raw):
            self.add(where, f"argument {name!r} of state {spec.name!r} is {raw!r}, which is "
                     "not a reference", "write $param.NAME or $userdata.KEY, or $$ for a "
                     "literal '$'")
            return UNKNOWN
        if isinstance(raw, Ref):
            if raw.source == "param":
                if raw.key not in b.parameters:
                    self.add(where, f"argument {name!r} of state {spec.name!r} refers to "
                             f"parameter {raw.key!r}, which {b.name!r} does not declare",
                             f"{_suggest(raw.key, b.parameters)}declare it under "
                             f"'parameters:' or use one of {_list(b.parameters)}")
                    return UNKNOWN
                return params.get(raw.key, UNKNOWN)
            if raw.key not in self.userdata_keys:
                self.add(where, f"argument {name!r} of state {spec.name!r} refers to userdata "
                         f"{raw.key!r}, which is not declared",
                         f"{_suggest(raw.key, self.userdata_keys)}declare it under 'userdata:' "
                         "with an initial value")
            return UNKNOWN
        return raw

    def arg(self, b: Behaviour, spec: StateSpec, name: str, aspec: ArgSpec, raw: Any,
            params: Mapping[str, Any]) -> None:
        value = self.value(b, spec, name, raw, params)
        if value is UNKNOWN or (value is None and not aspec.required):
            return
        where = spec.at(f"args.{name}")
        src = f" (from {raw})" if isinstance(raw, Ref) else ""
        what = f"argument {name!r} of state {spec.name!r}{src}"
        problem = arg_value_problem(aspec, value)
        if problem:
            self.add(where, f"{what}: {problem}", arg_fix(aspec))
            return
        if aspec.type == "skill" and self.skills is not None:
            if value not in self._kinds:
                self._kinds[value] = self.skills.kind_of(value)
            kind = self._kinds[value]
            if kind is None:
                self.add(where, f"{what}: no skill named {value!r} in the store",
                         "teach it (`cell skills fit ...`), or use `cell skills ls` for the "
                         "names")
            elif aspec.kinds and kind not in aspec.kinds:
                self.add(where, f"{what}: skill {value!r} is a {kind}, but {spec.type} accepts "
                         f"{list(aspec.kinds)}", f"use a skill of kind {' or '.join(aspec.kinds)}")
        elif aspec.type == "device" and self.devices is not None and value not in self.devices:
            self.add(where, f"{what}: the cell has no device {value!r}",
                     f"{_suggest(value, self.devices)}use one of {_list(self.devices)}")
        elif aspec.type == "component" and self.components is not None \
                and value not in self.components:
            self.add(where, f"{what}: the cell has no component {value!r}",
                     f"{_suggest(value, self.components)}use one of {_list(self.components)}")

    def sub(self, b: Behaviour, spec: StateSpec, params: Mapping[str, Any],
            chain: tuple[str, ...]) -> tuple[str, ...] | None:
        sub = b.subs.get(spec.behaviour)
        if sub is None:
            self.add(spec.at("behaviour"), f"state {spec.name!r} includes behaviour "
                     f"{spec.behaviour!r}, which was not loaded", "check the name of the file "
                     "in the behaviours folder")
            return None
        sub_where = {n: p.where for n, p in sub.parameters.items()}
        defaults = {n: v for n, v in sub.defaults().items() if n not in spec.args}
        sub_params = self.files(sub, defaults, sub.path, sub_where.__getitem__)
        given: dict[str, Any] = {}
        for arg, raw in spec.args.items():
            pspec = sub.parameters.get(arg)
            if pspec is None:
                self.add(spec.at(f"args.{arg}"), f"behaviour {sub.name!r} has no parameter "
                         f"{arg!r}", f"{_suggest(arg, sub.parameters)}its parameters are "
                         f"{_list(sub.parameters)}")
                continue
            value = self.value(b, spec, arg, raw, params)
            if value is UNKNOWN:
                sub_params.pop(arg, None)
                continue
            msg = param_value_problem(pspec, value)
            if msg:
                self.add(spec.at(f"args.{arg}"), f"argument {arg!r} of state {spec.name!r} "
                         f"(parameter of {sub.name!r}): {msg}", param_fix(pspec))
            else:
                given[arg] = value   # relative paths: from the including file, like the executor
        sub_params.update(self.files(sub, given, b.path, lambda n: spec.at(f"args.{n}")))
        for pname, pspec in sub.parameters.items():
            if pspec.default is None and pname not in spec.args:
                self.add(spec.where, f"state {spec.name!r} must give parameter {pname!r} of "
                         f"behaviour {sub.name!r} (it has no default)",
                         f"add 'args: {{{pname}: ...}}'")
        if sub.name not in chain:
            self.behaviour(sub, sub_params, (*chain, sub.name))
        return sub.outcomes

    def transitions(self, b: Behaviour, spec: StateSpec, outcomes: tuple[str, ...]) -> None:
        targets = set(b.states) | set(b.outcomes)
        for outcome in outcomes:
            if outcome not in spec.transitions:
                self.add(spec.at("transitions") if "transitions" in spec.lines else spec.where,
                         f"outcome {outcome!r} of state {spec.name!r} is not mapped",
                         f"add '{outcome}: TARGET' under its transitions (a state or one of "
                         f"{list(b.outcomes)})")
        for outcome, target in spec.transitions.items():
            where = spec.at(f"transitions.{outcome}")
            if outcome not in outcomes:
                self.add(where, f"state {spec.name!r} ({spec.type}) has no outcome "
                         f"{outcome!r}", f"{_suggest(outcome, outcomes)}its outcomes are "
                         f"{list(outcomes)}")
            if target not in targets:
                self.add(where, f"outcome {outcome!r} of state {spec.name!r} goes to "
                         f"{target!r}, which is neither a state nor an outcome of "
                         f"{b.name!r}", f"{_suggest(target, targets)}use a state name or "
                         f"one of {list(b.outcomes)}")
        for outcome in spec.autonomy:
            if outcome not in outcomes:
                self.add(spec.at(f"autonomy.{outcome}"), f"autonomy is given for "
                         f"{outcome!r}, which is not an outcome of state {spec.name!r}",
                         f"use one of {list(outcomes)}")

    def graph(self, b: Behaviour) -> None:
        if b.initial not in b.states:
            if b.states:
                self.add(b.at("initial"), f"initial state {b.initial!r} does not exist",
                         f"{_suggest(b.initial, b.states)}use one of {_list(b.states)}")
            return
        edges = {n: [t for t in s.transitions.values() if t in b.states]
                 for n, s in b.states.items()}
        seen = {b.initial}
        stack = [b.initial]
        while stack:
            for t in edges[stack.pop()]:
                if t not in seen:
                    seen.add(t)
                    stack.append(t)
        for name, spec in b.states.items():
            if name not in seen:
                self.add(spec.where, f"state {name!r} is never reached from the initial state "
                         f"{b.initial!r}", "map an outcome of another state to it, or "
                         "remove it")
        for cycle in unguarded_cycles(b, self.registry):
            first = b.states[cycle[0]]
            self.add(first.where, "cycle " + " -> ".join([*cycle, cycle[0]]) + " has no state "
                     "with a retry limit", f"add 'retry_limit: N' to one of its states (e.g. "
                     f"{cycle[0]!r}), or leave the cycle through a loop-safe state such as "
                     "a 'wait' of more than 0 s (a cycle of states that take no time would "
                     "spin at one instant)")


def arg_value_problem(aspec: ArgSpec, value: Any) -> str:
    """Why ``value`` does not fit argument type ``aspec.type`` ("" when it does)."""
    t = aspec.type
    if t in ("number",) and (isinstance(value, bool) or not isinstance(value, int | float)):
        return f"expected a number, got {value!r}"
    if t == "integer" and (isinstance(value, bool) or not isinstance(value, int)):
        return f"expected a whole number, got {value!r}"
    if t == "bool" and not isinstance(value, bool):
        return f"expected true or false, got {value!r}"
    if t in ("text", "skill", "device", "component") and not isinstance(value, str):
        return f"expected a name (text), got {value!r}"
    if t == "enum" and value not in aspec.choices:
        return f"{value!r} is not one of {list(aspec.choices)}"
    if t == "vector" and (not isinstance(value, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in value)):
        return f"expected a list of numbers, got {value!r}"
    return ""


def arg_fix(aspec: ArgSpec) -> str:
    """How to write a value of argument type ``aspec``."""
    return {"number": "write a number", "integer": "write a whole number",
            "bool": "write true or false", "enum": f"use one of {list(aspec.choices)}",
            "vector": "write a list of numbers, e.g. [0.1, 0.2, 0.3]"}.get(
        aspec.type, "write a name (quote it if it looks like a number)")


def all_userdata_keys(b: Behaviour) -> set[str]:
    """Userdata keys declared by ``b`` and every behaviour it includes (one namespace)."""
    keys: set[str] = set()
    todo = [b]
    seen: set[str] = set()
    while todo:
        x = todo.pop()
        if x.name in seen:
            continue
        seen.add(x.name)
        keys |= set(x.userdata)
        todo.extend(x.subs.values())
    return keys


def check(behaviour: Behaviour, *, registry: Registry | None = None,
          skills: SkillSource | None = None, cell: Cell | None = None,
          params: Mapping[str, Any] | None = None) -> list[Problem]:
    """Every problem of a loaded behaviour tree (empty list: it may run).

    Parameters
    ----------
    behaviour : Behaviour
        From :func:`engine.behaviours.format.load_tree` (sub-behaviours resolved).
    registry : mapping, optional
        State type name -> class; default :func:`default_registry`.
    skills : SkillSource, optional
        The store; skill references are not checked without it.
    cell : Cell, optional
        The cell; device and component references are not checked without it.
    params : mapping, optional
        Parameter values of the run (defaults fill the rest).
    """
    reg = default_registry() if registry is None else registry
    checker = _Checker(reg, skills, cell, all_userdata_keys(behaviour))
    values = {**behaviour.defaults(), **(params or {})}
    for name, value in (params or {}).items():
        spec = behaviour.parameters.get(name)
        if spec is None:
            checker.add(behaviour.at("parameters"), f"{behaviour.name!r} has no parameter "
                        f"{name!r}", f"{_suggest(name, behaviour.parameters)}its parameters "
                        f"are {_list(behaviour.parameters)}")
            continue
        msg = param_value_problem(spec, value)
        if msg:
            checker.add(spec.where, f"parameter {name!r}: {msg}", param_fix(spec))
    values = checker.files(behaviour, values, behaviour.path,
                           lambda n: behaviour.parameters[n].where)
    checker.behaviour(behaviour, values, (behaviour.name,))
    return checker.problems


def validate(behaviour: Behaviour, **kwargs: Any) -> None:
    """:func:`check`, raising :class:`BehaviourError` when there is any problem."""
    problems = check(behaviour, **kwargs)
    if problems:
        raise BehaviourError(problems)


def missing_parameters(behaviour: Behaviour, params: Mapping[str, Any]) -> list[str]:
    """Parameters without a default that the run does not give."""
    return [n for n, p in behaviour.parameters.items() if p.default is None and n not in params]
