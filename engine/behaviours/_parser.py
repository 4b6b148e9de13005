"""The YAML-node parser behind :func:`engine.behaviours.format.parse_behaviour`.

Works on composed nodes (which keep their marks) so every problem has a line; collects problems
instead of stopping at the first.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import yaml
from yaml.constructor import ConstructorError, SafeConstructor

from ..errors import excerpt
from .schema import (
    AUTONOMY_LEVELS,
    NAME_RE,
    PARAM_KEYS,
    PARAM_TYPES,
    STATE_KEYS,
    SUB_BEHAVIOUR,
    TOP_KEYS,
    Behaviour,
    ParamSpec,
    Problem,
    StateSpec,
    Where,
)
from .values import param_fix, param_value_problem, ref_or_value

#: Deepest nesting of an argument value, and most nodes in a file (guards alias bombs).
MAX_DEPTH = 32
MAX_NODES = 200_000
#: libyaml's parser when PyYAML was built with it (5-10x faster; same nodes and marks).
_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_NAME_TAGS = frozenset({"tag:yaml.org,2002:str", "tag:yaml.org,2002:bool"})
#: A number in exponent form that YAML 1.1 reads as text (``1e12``, ``-2E-3``, ``1.5e3``: it
#: wants a dot and a signed exponent); YAML 1.2 and JSON read a number.
_EXPONENT_FLOAT = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)[eE][-+]?[0-9]+")
_PLAIN_TAGS = {"tag:yaml.org,2002:str", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float",
               "tag:yaml.org,2002:bool", "tag:yaml.org,2002:null"}



class Parser:
    def __init__(self, path: Path) -> None:
        self.path = path
        self.problems: list[Problem] = []
        self.nodes = 0

    def where(self, node: yaml.Node | None) -> Where:
        return Where(self.path, node.start_mark.line + 1 if node is not None else 1)

    def problem(self, node: yaml.Node | None, message: str, fix: str) -> None:
        self.problems.append(Problem(self.where(node), message, fix))

    # -- node conversion ------------------------------------------------------------------
    def plain(self, node: yaml.Node, what: str, depth: int = 0) -> Any:
        """Plain JSON value of a node (str, int, float, bool, None, list, dict)."""
        self.nodes += 1
        if depth > MAX_DEPTH or self.nodes > MAX_NODES:
            raise Abort(Problem(self.where(node), f"{what} is nested too deeply or too large "
                                 f"(more than {MAX_DEPTH} levels or {MAX_NODES} values)",
                                 "write plain, shallow values (no recursive YAML aliases)"))
        if isinstance(node, yaml.ScalarNode):
            return self.scalar(node, what)
        if isinstance(node, yaml.SequenceNode):
            return [self.plain(n, what, depth + 1) for n in node.value]
        if isinstance(node, yaml.MappingNode):
            out: dict[str, Any] = {}
            for k, v in self.pairs(node, what):
                out[k.value] = self.plain(v, what, depth + 1)
            return out
        raise Abort(Problem(self.where(node), f"{what} has an unsupported YAML node",
                             "write plain values"))

    def scalar(self, node: yaml.ScalarNode, what: str) -> Any:
        if node.tag not in _PLAIN_TAGS:
            self.problem(node, f"{what} has YAML tag {node.tag!r}, which is not a plain value",
                         "write text, a number, true/false or null (quote dates and times)")
            return None
        if node.tag == "tag:yaml.org,2002:str" and not node.style and \
                _EXPONENT_FLOAT.fullmatch(node.value):
            # YAML 1.1 reads 1e12 (no dot) as text; YAML 1.2, JSON and every operator read a
            # number
            return self.finite(node, what, float(node.value))
        try:
            value = SafeConstructor().construct_object(node, deep=True)
        except (ConstructorError, ValueError, TypeError, OverflowError) as exc:
            self.problem(node, f"{what} {excerpt(node.value)} cannot be read ({exc})",
                         "write a plain number or quote the text")
            return None
        return self.finite(node, what, value)

    def finite(self, node: yaml.ScalarNode, what: str, value: Any) -> Any:
        if isinstance(value, float) and not math.isfinite(value):
            self.problem(node, f"{what} is {excerpt(node.value)}, which is not a finite number",
                         "write a finite number")
            return None
        return value

    def pairs(self, node: yaml.MappingNode, what: str) -> list[tuple[yaml.ScalarNode, yaml.Node]]:
        """Key/value node pairs of a mapping with text keys; duplicates are problems."""
        out: list[tuple[yaml.ScalarNode, yaml.Node]] = []
        seen: dict[str, int] = {}
        for k, v in node.value:
            if k.tag == "tag:yaml.org,2002:merge":
                self.problem(k, f"{what} uses a YAML merge key '<<'", "write the keys out")
                continue
            if not isinstance(k, yaml.ScalarNode) or k.tag not in _NAME_TAGS:
                self.problem(k, f"a key in {what} is not plain text",
                             "use plain words as keys")
                continue
            if k.value in seen:
                self.problem(k, f"{what} has the key {excerpt(k.value)} twice (first on line "
                                f"{seen[k.value]})", "remove or rename one of them")
                continue
            seen[k.value] = k.start_mark.line + 1
            out.append((k, v))
        return out

    def mapping(self, node: yaml.Node, what: str, fix: str
                ) -> list[tuple[yaml.ScalarNode, yaml.Node]] | None:
        if isinstance(node, yaml.MappingNode):
            return self.pairs(node, what)
        if isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:null":
            return []
        self.problem(node, f"{what} must be a mapping (key: value lines), got "
                           f"{_kind(node)}", fix)
        return None

    def text(self, node: yaml.Node, what: str, fix: str, tags: frozenset[str] = frozenset(
            {"tag:yaml.org,2002:str"})) -> str | None:
        if isinstance(node, yaml.ScalarNode) and node.tag in tags:
            return str(node.value)
        self.problem(node, f"{what} must be text, got {_kind(node)}", fix)
        return None

    def name(self, node: yaml.Node, what: str) -> str | None:
        # YAML 1.1 reads yes/no/on/off as booleans; as names they are the words written
        value = self.text(node, what, "write a name of letters, digits and '_'", _NAME_TAGS)
        if value is None:
            return None
        if not NAME_RE.match(value):
            self.problem(node, f"{what} {excerpt(value)} is not a valid name",
                         "use letters, digits and '_' (not starting with a digit, at most 64 "
                         "characters)")
            return None
        return value

    def keys(self, pairs: list[tuple[yaml.ScalarNode, yaml.Node]], allowed: tuple[str, ...],
             what: str) -> dict[str, tuple[yaml.ScalarNode, yaml.Node]]:
        out = {}
        for k, v in pairs:
            if k.value not in allowed:
                close = _closest(k.value, allowed)
                hint = f"did you mean {close!r}? " if close else ""
                self.problem(k, f"unknown key {excerpt(k.value)} in {what}",
                             f"{hint}allowed keys are {list(allowed)}")
            else:
                out[k.value] = (k, v)
        return out

    # -- sections -------------------------------------------------------------------------
    def document(self, root: yaml.Node, default_name: str) -> Behaviour | None:
        top = self.mapping(root, "the behaviour file", "start the file with 'states:' and "
                           "'outcomes:' keys (see `cell check --help`)")
        if top is None:
            return None
        items = self.keys(top, TOP_KEYS, "the behaviour file")
        lines: dict[str, int] = {k: kn.start_mark.line + 1 for k, (kn, _) in items.items()}
        name = default_name
        if "behaviour" in items:
            name = self.name(items["behaviour"][1], "behaviour name") or default_name
        description = ""
        if "description" in items:
            description = self.text(items["description"][1], "description",
                                    "write the description as text") or ""
        params = self.parameters(items["parameters"][1]) if "parameters" in items else {}
        userdata: dict[str, Any] = {}
        if "userdata" in items:
            for k, v in self.mapping(items["userdata"][1], "userdata",
                                     "write 'userdata:' as KEY: initial value lines") or []:
                key = self.name(k, "userdata key")
                if key is not None:
                    lines[f"userdata.{key}"] = k.start_mark.line + 1
                    userdata[key] = self.plain(v, f"userdata {key!r}")
        outcomes = self.outcomes(items.get("outcomes"), root, lines)
        states = self.states(items.get("states"), root)
        initial = next(iter(states), "")
        if "initial" in items:
            initial = self.name(items["initial"][1], "initial state") or initial
        for o in outcomes:
            if o in states:
                self.problems.append(Problem(
                    states[o].where, f"{o!r} is both a state and an outcome of the behaviour",
                    f"rename the state or the outcome {o!r}"))
        return Behaviour(name=name, path=self.path, description=description, parameters=params,
                         userdata=userdata, outcomes=outcomes, initial=initial, states=states,
                         lines=lines)

    def outcomes(self, item: tuple[yaml.ScalarNode, yaml.Node] | None, root: yaml.Node,
                 lines: dict[str, int]) -> tuple[str, ...]:
        fix = "list the behaviour's outcomes, e.g. 'outcomes: [finished, failed]'"
        if item is None:
            self.problem(root, "the behaviour has no 'outcomes'", fix)
            return ()
        node = item[1]
        if not isinstance(node, yaml.SequenceNode) or not node.value:
            self.problem(node, f"'outcomes' must be a non-empty list, got {_kind(node)}", fix)
            return ()
        out: list[str] = []
        for n in node.value:
            o = self.name(n, "outcome")
            if o is None:
                continue
            if o in out:
                self.problem(n, f"outcome {o!r} is listed twice", "remove one")
                continue
            lines[f"outcomes.{o}"] = n.start_mark.line + 1
            out.append(o)
        return tuple(out)

    def parameters(self, node: yaml.Node) -> dict[str, ParamSpec]:
        out: dict[str, ParamSpec] = {}
        for k, v in self.mapping(node, "parameters", "write 'parameters:' as NAME: {type: ..., "
                                 "default: ...} lines") or []:
            name = self.name(k, "parameter name")
            if name is None:
                continue
            spec = self.parameter(name, k, v)
            if spec is not None:
                out[name] = spec
        return out

    def parameter(self, name: str, key: yaml.ScalarNode, node: yaml.Node) -> ParamSpec | None:
        what = f"parameter {name!r}"
        pairs = self.mapping(node, what, f"write {name}: {{type: number, default: 1.0}}")
        if pairs is None:
            return None
        items = self.keys(pairs, PARAM_KEYS, what)
        if "type" not in items:
            self.problem(key, f"{what} has no 'type'", f"add 'type:' with one of "
                         f"{list(PARAM_TYPES)}")
            return None
        ptype = self.text(items["type"][1], f"type of {what}", f"use one of {list(PARAM_TYPES)}")
        if ptype not in PARAM_TYPES:
            if ptype is not None:
                self.problem(items["type"][1], f"{what} has unknown type {excerpt(ptype)}",
                             f"use one of {list(PARAM_TYPES)}")
            return None
        choices: tuple[str, ...] = ()
        if ptype == "enum":
            cnode = items.get("choices", (key, None))[1]
            raw = self.plain(cnode, f"choices of {what}") if cnode is not None else None
            if not isinstance(raw, list) or not raw or not all(isinstance(c, str) for c in raw):
                self.problem(cnode or key, f"enum {what} needs 'choices' as a non-empty list "
                             "of text", "add e.g. 'choices: [x07, x82]'")
                return None
            choices = tuple(raw)
        elif "choices" in items:
            self.problem(items["choices"][0], f"'choices' only applies to enum parameters, "
                         f"{what} is {ptype}", "remove 'choices' or use 'type: enum'")
        bounds: dict[str, float | None] = {"min": None, "max": None}
        for b in ("min", "max"):
            if b in items:
                val = self.plain(items[b][1], f"{b} of {what}")
                if ptype != "number":
                    self.problem(items[b][0], f"'{b}' only applies to number parameters",
                                 f"remove '{b}'")
                elif isinstance(val, bool) or not isinstance(val, int | float):
                    self.problem(items[b][1], f"'{b}' of {what} must be a number",
                                 f"write a number, e.g. '{b}: 0'")
                else:
                    bounds[b] = float(val)
        doc = ""
        if "doc" in items:
            doc = self.text(items["doc"][1], f"doc of {what}", "write the doc as text") or ""
        default = None
        spec = ParamSpec(name, ptype, None, choices, bounds["min"], bounds["max"], doc,
                         self.where(key))
        if "default" in items:
            dnode = items["default"][1]
            default = self.plain(dnode, f"default of {what}")
            if default is not None:
                msg = param_value_problem(spec, default)
                if msg:
                    self.problem(dnode, f"default of {what}: {msg}", param_fix(spec))
                    default = None
        return ParamSpec(name, ptype, default, choices, bounds["min"], bounds["max"], doc,
                         self.where(key))

    def states(self, item: tuple[yaml.ScalarNode, yaml.Node] | None, root: yaml.Node
               ) -> dict[str, StateSpec]:
        fix = "add 'states:' with at least one state (NAME: {type: ..., transitions: ...})"
        if item is None:
            self.problem(root, "the behaviour has no 'states'", fix)
            return {}
        pairs = self.mapping(item[1], "states", fix)
        if not pairs:
            if pairs is not None:
                self.problem(item[0], "'states' is empty", fix)
            return {}
        out: dict[str, StateSpec] = {}
        for k, v in pairs:
            name = self.name(k, "state name")
            if name is not None:
                spec = self.state(name, k, v)
                if spec is not None:
                    out[name] = spec
        return out

    def state(self, name: str, key: yaml.ScalarNode, node: yaml.Node) -> StateSpec | None:
        what = f"state {name!r}"
        pairs = self.mapping(node, what, "write the state as type:, args: and transitions: "
                             "lines")
        if pairs is None:
            return None
        items = self.keys(pairs, STATE_KEYS, what)
        lines = {k: kn.start_mark.line + 1 for k, (kn, _) in items.items()}
        stype = None
        if "type" not in items:
            self.problem(key, f"{what} has no 'type'", "add 'type:' with a state type from the "
                         "library (see `cell check --help`) or 'behaviour'")
        else:
            stype = self.name(items["type"][1], f"type of {what}")
        args: dict[str, Any] = {}
        for k, v in (self.mapping(items["args"][1], f"args of {what}", "write 'args:' as "
                                  "NAME: value lines") or []) if "args" in items else []:
            lines[f"args.{k.value}"] = k.start_mark.line + 1
            args[k.value] = ref_or_value(self.plain(v, f"argument {k.value!r} of {what}"))
        transitions: dict[str, str] = {}
        if "transitions" not in items:
            self.problem(key, f"{what} has no 'transitions'", "add 'transitions:' mapping "
                         "each outcome of the state to a state or an outcome of the behaviour")
        else:
            for k, v in self.mapping(items["transitions"][1], f"transitions of {what}",
                                     "write 'transitions:' as OUTCOME: TARGET lines") or []:
                target = self.name(v, f"target of outcome {k.value!r} of {what}")
                lines[f"transitions.{k.value}"] = k.start_mark.line + 1
                if target is not None:
                    transitions[k.value] = target
        autonomy: dict[str, Any] = {}
        for k, v in (self.mapping(items["autonomy"][1], f"autonomy of {what}", "write "
                                  "'autonomy:' as OUTCOME: LEVEL lines") or []) \
                if "autonomy" in items else []:
            level = self.text(v, f"autonomy of outcome {k.value!r}",
                              f"use one of {list(AUTONOMY_LEVELS)}")
            lines[f"autonomy.{k.value}"] = k.start_mark.line + 1
            if level is not None and level not in AUTONOMY_LEVELS:
                self.problem(v, f"autonomy {excerpt(level)} of outcome {excerpt(k.value)} of "
                             f"{what} is not a level", f"use one of {list(AUTONOMY_LEVELS)}")
            elif level is not None:
                autonomy[k.value] = level
        retry = None
        if "retry_limit" in items:
            raw = self.plain(items["retry_limit"][1], f"retry_limit of {what}")
            if isinstance(raw, bool) or not isinstance(raw, int) or not 0 <= raw <= 1_000_000:
                self.problem(items["retry_limit"][1], f"retry_limit of {what} must be a whole "
                             f"number >= 0, got {excerpt(raw)}", "write e.g. 'retry_limit: 3'")
            else:
                retry = raw
        sub = ""
        if "behaviour" in items:
            sub = self.name(items["behaviour"][1], f"behaviour included by {what}") or ""
            if stype is not None and stype != SUB_BEHAVIOUR:
                self.problem(items["behaviour"][0], f"{what} names a behaviour but its type is "
                             f"{excerpt(stype)}", "use 'type: behaviour' or remove 'behaviour:'")
        elif stype == SUB_BEHAVIOUR:
            self.problem(key, f"{what} has type 'behaviour' but no 'behaviour:' key",
                         "add 'behaviour: NAME' naming a file in the behaviours folder")
        doc = ""
        if "doc" in items:
            doc = self.text(items["doc"][1], f"doc of {what}", "write the doc as text") or ""
        if stype is None:
            return None
        return StateSpec(name=name, type=stype, args=args, transitions=transitions,
                         autonomy=autonomy, retry_limit=retry, behaviour=sub, doc=doc,
                         where=self.where(key), lines=lines)


class Abort(Exception):
    def __init__(self, problem: Problem) -> None:
        super().__init__(str(problem))
        self.problem = problem


def _kind(node: yaml.Node) -> str:
    if isinstance(node, yaml.MappingNode):
        return "a mapping"
    if isinstance(node, yaml.SequenceNode):
        return "a list"
    if node.tag == "tag:yaml.org,2002:null":
        return "nothing"
    return excerpt(node.value)


def _closest(word: str, options: tuple[str, ...]) -> str | None:
    import difflib
    hits = difflib.get_close_matches(word, options, n=1, cutoff=0.6)
    return hits[0] if hits else None
