"""The lifecycle of a behaviour state (FlexBE-like states, py_trees-like hooks).

A state is a class with declared outcomes and declared, typed arguments. The executor drives
it through a fixed template; states override hooks, never :meth:`State.tick`.

=================  ===========================================  =============================
hook               when                                         what belongs there
=================  ===========================================  =============================
``__init__``       when the behaviour file is loaded            configuration only; must work
                                                                with no cell around
``setup(ctx)``     once per run, before the first state runs    look-ups (skill exists, device
                                                                exists); raise to refuse
``on_enter(ctx)``  each time the state becomes active           start long work (a Motion) and
                                                                return at once
``update(ctx)``    every tick while active                      poll; return an outcome or
                                                                ``None`` (still running); must
                                                                never block
``on_exit(ctx)``   when the state ends (outcome or preemption)  clean-up
``preempt(ctx)``   when the run is preempted, aborted or        stop motion safely (the
                   forced to another outcome while this state   executor then calls
                   is active (a pause never interrupts one)     ``ctx.cell.safe_stop()`` on
                                                                abort)
=================  ===========================================  =============================

Errors: a :class:`~engine.errors.DeviceError` raised by ``on_enter`` or ``update`` becomes the
outcome ``failed`` with the reason recorded in the journal (every state declares ``failed``).
Any other exception is a bug in the state; the executor aborts the run (safe stop) and
records it as an error.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal, Protocol

from ..errors import DeviceError
from ..ports import Cell

#: Types an argument may declare.
ArgType = Literal["number", "integer", "bool", "text", "enum", "skill", "device", "component",
                  "vector", "any"]


@dataclass(frozen=True)
class ArgSpec:
    """Declaration of one state argument.

    Attributes
    ----------
    type : str
        One of :data:`ArgType`. ``skill`` arguments hold a skill *name*; ``device`` a device name
        (``arm``, ``gripper``, a hexapod name, ...); ``component`` a name from
        ``cell.components()``.
    required : bool
        Whether the behaviour file must give it.
    default : Any
        Value when not given.
    kinds : tuple of str
        For ``skill``: the skill kinds the state accepts (``joint_pose``, ``aldmp``, ...).
    choices : tuple of str
        For ``enum``: the valid values.
    doc : str
        One line for ``cell check`` messages and the docs.
    """

    type: ArgType
    required: bool = True
    default: Any = None
    kinds: tuple[str, ...] = ()
    choices: tuple[str, ...] = ()
    doc: str = ""


class Operator(Protocol):
    """How a state asks the operator something (console prompt, or refusal without a terminal)."""

    def request_confirmation(self, message: str) -> str:
        """Open a confirmation request; returns its id. The answer arrives later."""
        ...

    def answer(self, request_id: str) -> bool | None:
        """True/False once answered, None while waiting."""
        ...


class Journal(Protocol):
    """Where a run's record goes."""

    def record(self, kind: str, /, **data: Any) -> None:
        """Append one entry (``kind`` such as ``skill_used``, ``kpi``, ``device_event``);
        ``kind`` is positional so the data may have a key of that name."""
        ...


class SkillSource(Protocol):
    """Read access to skills by name (the store)."""

    def load(self, name: str) -> tuple[str, int, Any]:
        """``(kind, version, object)`` of the current version of ``name`` (NotFound if none)."""
        ...

    def kind_of(self, name: str) -> str | None:
        """Kind of ``name``, or None when no such skill exists."""
        ...


@dataclass
class Context:
    """What a state may touch while it runs.

    Attributes
    ----------
    cell : Cell
        The devices (ports only).
    skills : SkillSource
        Skills by name; every load is recorded in the journal with its version.
    userdata : dict
        The behaviour's userdata (read and write).
    params : dict
        The run's parameters (read only by convention).
    journal : Journal
    operator : Operator
    """

    cell: Cell
    skills: SkillSource
    journal: Journal
    operator: Operator
    userdata: dict[str, Any] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)


class State:
    """Base class of every state in the library.

    Subclasses declare ``OUTCOMES`` (``failed`` is added automatically), ``ARGS`` and override
    the hooks they need. ``self.args`` holds the arguments after references to parameters and
    userdata were resolved (see the behaviour format).
    """

    #: Outcomes the state can report, besides ``failed``.
    OUTCOMES: ClassVar[tuple[str, ...]] = ("done",)
    #: Declared arguments.
    ARGS: ClassVar[Mapping[str, ArgSpec]] = {}
    #: Whether the state may be part of a cycle without a retry limit (waiting states).
    LOOP_SAFE: ClassVar[bool] = False

    def __init__(self, name: str, args: Mapping[str, Any]) -> None:
        self.name = name
        self.args: dict[str, Any] = dict(args)

    @classmethod
    def loop_safe(cls, args: Mapping[str, Any], parameters: Mapping[str, Any]) -> bool:
        """Whether the state, with its arguments as written in the file (``args``; ``$param``
        references resolved against the behaviour's declared ``parameters`` where needed),
        always lets cell time pass, so a cycle through it cannot spin (default
        :attr:`LOOP_SAFE`)."""
        return cls.LOOP_SAFE

    @classmethod
    def outcomes(cls) -> tuple[str, ...]:
        """Every outcome the state can report, ``failed`` last."""
        return tuple(o for o in cls.OUTCOMES if o != "failed") + ("failed",)

    def setup(self, ctx: Context) -> None:
        """Once per run, before anything moves; raise an EngineError to refuse the run."""

    def on_enter(self, ctx: Context) -> None:
        """The state became active: start long work here and return at once."""

    def update(self, ctx: Context) -> str | None:
        """Poll; return one of :meth:`outcomes` when finished, else ``None``. Never blocks."""
        return "done"

    def on_exit(self, ctx: Context) -> None:
        """The state ended (with an outcome, or because the run was preempted)."""

    def preempt(self, ctx: Context) -> None:
        """Stop motion safely; called before ``on_exit`` when the run is preempted, aborted or
        forced to another outcome while this state is active."""

    def progress(self) -> float | None:
        """Fraction of the state's work done in [0, 1] for the live status (None: unknown).

        Optional; read by the executor between ticks. Return ``motion.progress`` of the
        Motion the state waits on, for example.
        """
        return None

    def tick(self, ctx: Context, first: bool) -> str | None:
        """The template the executor calls; do not override.

        ``first`` is True on the first tick after the state became active (runs ``on_enter``).
        Device errors become ``failed`` with the reason in the journal.
        """
        try:
            if first:
                self.on_enter(ctx)
            outcome = self.update(ctx)
        except DeviceError as exc:
            ctx.journal.record("state_failed", state=self.name, device=exc.device,
                               error=str(exc), error_type=type(exc).__name__)
            return "failed"
        if outcome is not None and outcome not in self.outcomes():
            raise ValueError(f"state {self.name!r} ({type(self).__name__}) returned outcome "
                             f"{outcome!r}; expected one of {list(self.outcomes())}")
        return outcome
