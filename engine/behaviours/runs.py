"""Values of a run: options, result, userdata, argument resolution and the cell's safety
check."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from ..errors import BadInput, DeviceError
from ..ports import Cell
from .journal import _plain
from .machine import SEPARATOR, BehaviourMachine, Leaf
from .operator import OperatorMode
from .schema import Autonomy, Behaviour, Ref
from .values import resolve_file_params


@dataclass
class RunOptions:
    """How to run.

    Attributes
    ----------
    autonomy : {"off", "low", "high", "full"}
        Granted autonomy level.
    params : dict
        Parameter values (typed); defaults fill the rest.
    userdata : dict
        Userdata values overriding the declared initial ones (recovery).
    start_at : str or None
        State to start at (dotted inside sub-behaviours).
    operator : {"none", "terminal", "store"}
        Who answers operator requests (:mod:`engine.behaviours.operator`).
    tick : float
        Cell-clock period of the loop [s].
    lease : float or None
        Run-lock lease [s] (default :func:`control.lease_seconds`).
    flush_interval : float
        Wall-clock period of journal flushes and heartbeats [s].
    seed : int or None
        Seed the cell's tolerances were drawn from for this run (journalled in
        ``run_started``; None: not recorded).
    """

    autonomy: Autonomy = "high"
    params: dict[str, Any] = field(default_factory=dict)
    userdata: dict[str, Any] = field(default_factory=dict)
    start_at: str | None = None
    operator: OperatorMode = "none"
    tick: float = 0.01
    lease: float | None = None
    flush_interval: float = 0.2
    seed: int | None = None


@dataclass(frozen=True)
class RunResult:
    """How a run ended.

    ``status``: ``finished`` (reached ``outcome``, an outcome of the behaviour), ``failed``,
    ``preempted`` or ``aborted``. ``ok`` is True when it finished with the behaviour's first
    outcome (by convention the success outcome).
    """

    run: str
    behaviour: str
    status: str
    outcome: str
    last_state: str
    error: str
    transitions: int
    cell_time: float
    wall_time: float
    ok: bool

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON form."""
        return asdict(self)


class Stop(Exception):
    """Ends the tick loop with a status."""

    def __init__(self, status: str, error: str = "") -> None:
        super().__init__(error)
        self.status = status
        self.error = error


def resolve(value: Any, params: Mapping[str, Any], userdata: Mapping[str, Any]) -> Any:
    """An argument value with ``$param`` / ``$userdata`` references replaced."""
    if isinstance(value, Ref):
        source = params if value.source == "param" else userdata
        if value.key not in source:
            raise BadInput(f"{value} has no value in this run")
        return source[value.key]
    return value


def initial_userdata(tree: Behaviour, given: Mapping[str, Any]) -> dict[str, Any]:
    """Userdata at the start of a run: the declared values of every behaviour in ``tree``
    (outer declarations win), then ``given`` (:attr:`RunOptions.userdata`)."""
    userdata: dict[str, Any] = {}
    todo = [tree]
    while todo:
        b = todo.pop(0)
        for k, v in b.userdata.items():
            userdata.setdefault(k, v)
        todo.extend(b.subs.values())
    userdata.update(given)
    return userdata


def scope_params(machine: BehaviourMachine, leaf: Leaf, params: dict[str, Any],
                 userdata: Mapping[str, Any]) -> dict[str, Any]:
    """Parameter values in the scope of ``leaf``: the run's ``params`` at the top level, else
    the arguments its including states pass (``file`` paths: defaults from the included
    file's folder, arguments from the including file's)."""
    if not leaf.scope:
        return params
    chain = []
    scope = leaf.scope
    while scope:
        chain.append(scope)
        scope = scope.rpartition(SEPARATOR)[0]
    values, owner = params, machine.tree
    for path in reversed(chain):
        sub, spec = machine.scopes[path]
        given = {k: resolve(v, values, userdata) for k, v in spec.args.items()}
        values = {**resolve_file_params(sub, sub.defaults()),
                  **resolve_file_params(sub, given, owner.path)}
        owner = sub
    return values


def control_summary(summary: Mapping[str, Any]) -> dict[str, Any]:
    """Index fields of a run (JSON-safe copy)."""
    out = _plain(dict(summary))
    return out if isinstance(out, dict) else {}


def unsafe_reasons(cell: Cell) -> list[str]:
    """Why the cell is not in a safe resting state (empty when it is): released brakes or
    plungers, a moving arm or a running screwdriver."""
    out: list[str] = []
    try:
        for name, h in cell.hexapods.items():
            if not h.state().brakes_engaged:
                out.append(f"hexapod {name} brakes released")
        if not cell.rail.state().brakes_engaged:
            out.append("rail brakes released")
        if not cell.table.state().plungers_engaged:
            out.append("table plungers retracted")
        if cell.arm.state().moving:
            out.append("arm moving")
        if cell.screwdriver.state().running:
            out.append("screwdriver running")
    except DeviceError as exc:
        out.append(f"cannot read the cell: {exc}")
    return out
