"""The behaviour file format as data: names, levels, references, parsed specs and errors.

A behaviour is one YAML file in the workspace's ``behaviours/`` folder (``NAME.yaml``)::

    behaviour: change_tool            # optional; defaults to the file name
    description: Put the gripper away and take the screwdriver.
    parameters:                       # typed, each with a default (or given with --param)
      tool:   {type: enum, choices: [gripper, screwdriver], default: screwdriver}
      speed:  {type: number, default: 0.5, min: 0.05, max: 1.0}
      check:  {type: bool, default: true}
      label:  {type: text, default: ""}
      layout: {type: file, default: layouts/x07.yaml}   # relative to the behaviour file
    userdata:                         # one namespace per run; initial values
      attempts: 0
    outcomes: [finished, failed]      # the behaviour's own outcomes
    initial: approach                 # optional; defaults to the first state
    states:
      approach:
        type: move_joint              # a name in the state registry, or "behaviour"
        args: {pose: rack_above, speed: $param.speed}
        transitions: {done: pick, failed: failed}
        autonomy: {done: low}         # optional; off | low | high | full per outcome
      pick:
        type: behaviour               # a sub-behaviour, included with arguments
        behaviour: pick_tool
        args: {tool: $param.tool}     # the sub-behaviour's parameters
        transitions: {finished: finished, failed: retry}
      retry:
        type: wait
        args: {seconds: 1.0}
        retry_limit: 2                # this state may be entered at most 1 + 2 times
        transitions: {done: approach, failed: failed}

References
----------
An argument value that is a string of the form ``$param.NAME`` is replaced by the run's value
of parameter ``NAME``; ``$userdata.KEY`` by the current value of userdata ``KEY`` at the moment
the state becomes active. Only whole values are references (no interpolation inside text). A
literal string that starts with ``$`` is written with a doubled ``$$`` (``$$5`` means ``$5``).

Names
-----
State, parameter, userdata and outcome names are identifiers (``[A-Za-z_][A-Za-z0-9_]*``, at
most 64 characters). State names and the behaviour's outcome names must differ.

Autonomy (FlexBE)
-----------------
Each outcome may require an autonomy level; a run is started with a granted level. An outcome
whose level is above the granted one is not taken until the operator confirms it (or forces
another outcome). ``off`` (the default) never blocks; ``full`` blocks unless the run has full
autonomy.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

from engine.errors import BadInput, NotFound, excerpt

Autonomy = Literal["off", "low", "high", "full"]
#: Autonomy levels, lowest first (FlexBE ``Autonomy.Off/Low/High/Full``).
AUTONOMY_LEVELS: tuple[Autonomy, ...] = get_args(Autonomy)

ParamType = Literal["enum", "number", "bool", "text", "file"]
#: Types a behaviour parameter may have.
PARAM_TYPES: tuple[ParamType, ...] = get_args(ParamType)

#: State type of an included sub-behaviour.
SUB_BEHAVIOUR = "behaviour"

#: Keys allowed at the top of a behaviour file, in documentation order.
TOP_KEYS = ("behaviour", "description", "parameters", "userdata", "outcomes", "initial",
            "states")
#: Keys allowed in a state.
STATE_KEYS = ("type", "behaviour", "args", "transitions", "autonomy", "retry_limit", "doc")
#: Keys allowed in a parameter.
PARAM_KEYS = ("type", "default", "choices", "min", "max", "doc")

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")
REF_RE = re.compile(r"^\$(param|userdata)\.([A-Za-z_][A-Za-z0-9_]{0,63})$")


def autonomy_rank(level: str) -> int:
    """0 for ``off`` ... 3 for ``full``."""
    return AUTONOMY_LEVELS.index(level)  # type: ignore[arg-type,unused-ignore]


def check_autonomy(level: str) -> Autonomy:
    """``level`` if it is an autonomy level, else :class:`BadInput` naming the valid ones."""
    if level not in AUTONOMY_LEVELS:
        raise BadInput(f"autonomy level {excerpt(level)} is not one of {list(AUTONOMY_LEVELS)}; "
                       "pass e.g. --autonomy full")
    return level  # type: ignore[return-value,unused-ignore]


@dataclass(frozen=True)
class Where:
    """A position in a behaviour file (1-based line; 0 when unknown)."""

    path: Path
    line: int = 0

    def __str__(self) -> str:
        return f"{self.path}:{self.line}" if self.line else str(self.path)


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a behaviour: where, what, and how to fix it."""

    where: Where
    message: str
    fix: str

    def __str__(self) -> str:
        return f"{self.where}: {self.message}; fix: {self.fix}"

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form for ``cell check --json``."""
        return {"file": str(self.where.path), "line": self.where.line,
                "message": self.message, "fix": self.fix}


class BehaviourError(BadInput):
    """A behaviour file that cannot be used. ``problems`` lists every problem found."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = list(problems)
        head = str(problems[0]) if problems else "invalid behaviour"
        more = len(problems) - 1
        text = head if more <= 0 else head + "\n" + "\n".join(str(p) for p in problems[1:])
        super().__init__(text)


class BehaviourNotFound(BehaviourError, NotFound):
    """No behaviour file of that name (exit code 3 on the command line, not 2)."""

    kind = "not_found"


@dataclass(frozen=True)
class Ref:
    """A reference ``$param.NAME`` or ``$userdata.KEY`` in an argument."""

    source: Literal["param", "userdata"]
    key: str

    def __str__(self) -> str:
        return f"${self.source}.{self.key}"


@dataclass(frozen=True)
class ParamSpec:
    """A behaviour parameter.

    Attributes
    ----------
    name : str
    type : {"enum", "number", "bool", "text", "file"}
    default : Any
        None when the parameter must be given at run time.
    choices : tuple of str
        Valid values of an ``enum``.
    min, max : float or None
        Bounds of a ``number``.
    doc : str
    where : Where
    """

    name: str
    type: ParamType
    default: Any = None
    choices: tuple[str, ...] = ()
    min: float | None = None
    max: float | None = None
    doc: str = ""
    where: Where = field(default_factory=lambda: Where(Path("?")))


@dataclass(frozen=True)
class StateSpec:
    """One state of a behaviour as written in the file.

    Attributes
    ----------
    name : str
    type : str
        A key of the state registry, or ``"behaviour"`` for a sub-behaviour.
    args : dict
        Argument values: literals (plain YAML values) or :class:`Ref`.
    transitions : dict
        Outcome -> next state name or behaviour outcome.
    autonomy : dict
        Outcome -> required autonomy level (missing outcomes: ``off``).
    retry_limit : int or None
        How many times the state may be re-entered in one run (cycles need it).
    behaviour : str
        Name of the included behaviour (``type: behaviour`` only).
    where : Where
        Line of the state's name.
    lines : dict
        Line of each sub-item: ``"type"``, ``"behaviour"``, ``"retry_limit"``,
        ``"args.NAME"``, ``"transitions.OUTCOME"``, ``"autonomy.OUTCOME"``.
    """

    name: str
    type: str
    args: dict[str, Any]
    transitions: dict[str, str]
    autonomy: dict[str, Autonomy] = field(default_factory=dict)
    retry_limit: int | None = None
    behaviour: str = ""
    doc: str = ""
    where: Where = field(default_factory=lambda: Where(Path("?")))
    lines: dict[str, int] = field(default_factory=dict)

    def at(self, item: str) -> Where:
        """Position of a sub-item (falls back to the state's own line)."""
        return Where(self.where.path, self.lines.get(item, self.where.line))

    def required_autonomy(self, outcome: str) -> Autonomy:
        """Autonomy an outcome needs (``off`` when not given)."""
        return self.autonomy.get(outcome, "off")


@dataclass
class Behaviour:
    """A parsed behaviour file.

    Attributes
    ----------
    name : str
    path : Path
    description : str
    parameters : dict of ParamSpec
    userdata : dict
        Initial userdata values.
    outcomes : tuple of str
    initial : str
        Name of the first state.
    states : dict of StateSpec
        In file order.
    subs : dict
        Included behaviours by name, filled by :func:`engine.behaviours.format.load_tree`.
    lines : dict
        Line of top-level items: ``"outcomes"``, ``"initial"``, ``"states"``,
        ``"userdata.KEY"``, ``"outcomes.NAME"``.
    """

    name: str
    path: Path
    description: str
    parameters: dict[str, ParamSpec]
    userdata: dict[str, Any]
    outcomes: tuple[str, ...]
    initial: str
    states: dict[str, StateSpec]
    subs: dict[str, Behaviour] = field(default_factory=dict)
    lines: dict[str, int] = field(default_factory=dict)

    def at(self, item: str) -> Where:
        """Position of a top-level item (line 1 when unknown)."""
        return Where(self.path, self.lines.get(item, 1))

    def defaults(self) -> dict[str, Any]:
        """Default parameter values (parameters without a default are left out)."""
        return {n: p.default for n, p in self.parameters.items() if p.default is not None}
