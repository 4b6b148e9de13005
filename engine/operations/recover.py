"""Bring the cell back after any interruption: what ``cell recover`` and the console's
*Recover* do, whoever calls it.

>>> findings = survey_cell(cell)                # what is not safe and what will be done
>>> report = recover_here(store=store, cells=cells, note=print)   # doctest: +SKIP

Recovery is the built-in behaviour ``recover`` (:mod:`engine.behaviours.builtin`): one state
running :func:`engine.programs.recover`. Running it as a behaviour gives it everything a run
has — it holds the cell's run lock (refused while a run holds the cell, like any run), every
step is journalled, ``cell runs ls`` lists it, and it can be preempted or aborted (a second
``cell recover`` then continues from where that left the cell). Every device action goes
through the ports, so the interlocks hold throughout.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..behaviours.builtin import FOLDER
from ..ports import Cell
from ..programs.recovery import Finding, survey
from ..store import SkillStore
from .runs import CellSource, EntryListener, Note, RunReport, RunRequest, run_here

#: Name of the built-in recovery behaviour.
BEHAVIOUR = "recover"
#: What the safe state is, in one line for the operator.
SAFE_STATE = ("nothing latched, tools in their slots, everything braked, the top plates at a "
              "pose of the layout, the rail at a station, the arm at rest")


@dataclass(frozen=True)
class Survey:
    """What recovery found on a cell.

    Attributes
    ----------
    findings : tuple of Finding
        What is not safe, in the order it will be handled.
    """

    findings: tuple[Finding, ...]

    @property
    def safe(self) -> bool:
        """Nothing to do."""
        return not self.findings

    @property
    def person(self) -> tuple[Finding, ...]:
        """Findings only a person can resolve."""
        return tuple(f for f in self.findings if f.person)

    def lines(self) -> list[str]:
        """One line per finding (what is wrong -> what will be done), or that all is safe."""
        if self.safe:
            return [f"the cell is in its safe state ({SAFE_STATE}); nothing to do"]
        return [f"{i}. {f.line()}" for i, f in enumerate(self.findings, 1)]

    def to_dict(self) -> dict[str, object]:
        return {"safe": self.safe,
                "findings": [{"step": f.step, "device": f.device, "what": f.what,
                              "action": f.action, "person": f.person} for f in self.findings]}


def survey_cell(cell: Cell) -> Survey:
    """What is not in the safe state on ``cell`` and what recovery will do about it."""
    return Survey(tuple(survey(cell)))


def recover_here(*, store: SkillStore, cells: CellSource, listener: EntryListener | None = None,
                 note: Note | None = None, launch: str | None = None,
                 tick: float = 0.01) -> RunReport:
    """Run the recovery behaviour in this process (:func:`engine.operations.runs.run_here`).

    Raises
    ------
    CellBusy
        Another run holds the cell (nothing moved): wait for it or preempt it first.
    EngineError
        The cell could not be opened.
    """
    request = RunRequest(BEHAVIOUR, autonomy="full", operator="none", tick=tick)
    return run_here(request, store=store, behaviours=FOLDER, cells=cells, listener=listener,
                    note=note, launch=launch)
