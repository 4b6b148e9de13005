"""Test doubles of the context protocols and a minimal tick loop for the state library tests.

The tick loop is the executor's template reduced to one state: ``setup`` once, ``tick`` with
``first=True`` then ``False`` until an outcome, the cell clock advanced by ``dt`` between
ticks, ``on_exit`` at the end. The skill source reads the real :class:`SkillStore`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from engine.behaviours.state import Context, State
from engine.errors import NotFound
from engine.fake import FakeCell, default_fake_cell
from engine.store import Skill, SkillStore


class ListJournal:
    """Keeps every record as ``(kind, data)``."""

    def __init__(self) -> None:
        self.entries: list[tuple[str, dict[str, Any]]] = []

    def record(self, kind: str, **data: Any) -> None:
        self.entries.append((kind, data))

    def of(self, kind: str) -> list[dict[str, Any]]:
        return [d for k, d in self.entries if k == kind]


class ScriptedOperator:
    """Answers confirmation requests from a script: each entry is the number of polls to wait
    (``None`` while waiting) and the answer."""

    def __init__(self, script: list[tuple[int, bool]] | None = None) -> None:
        self.script = list(script or [])
        self.messages: list[str] = []
        self._pending: dict[str, list[Any]] = {}

    def request_confirmation(self, message: str) -> str:
        self.messages.append(message)
        polls, answer = self.script.pop(0) if self.script else (0, False)
        rid = f"r{len(self.messages)}"
        self._pending[rid] = [polls, answer]
        return rid

    def answer(self, request_id: str) -> bool | None:
        entry = self._pending[request_id]
        if entry[0] > 0:
            entry[0] -= 1
            return None
        return bool(entry[1])


class StoreSkills:
    """:class:`engine.behaviours.state.SkillSource` over a :class:`SkillStore`."""

    def __init__(self, store: SkillStore, journal: ListJournal) -> None:
        self.store = store
        self.journal = journal

    def load(self, name: str) -> tuple[str, int, Any]:
        skill = self.store.get(name)
        self.journal.record("skill_used", name=name, version=skill.version, skill_kind=skill.kind)
        return skill.kind, skill.version, skill.to_object()

    def kind_of(self, name: str) -> str | None:
        try:
            return self.store.info(name).kind
        except NotFound:
            return None


def make_context(tmp_path: Path, cell: FakeCell | None = None,
                 operator: ScriptedOperator | None = None,
                 params: Mapping[str, Any] | None = None) -> Context:
    journal = ListJournal()
    store = SkillStore(tmp_path / "store")
    return Context(cell=cell if cell is not None else default_fake_cell(),
                   skills=StoreSkills(store, journal), journal=journal,
                   operator=operator if operator is not None else ScriptedOperator(),
                   params=dict(params or {}))


def store_of(ctx: Context) -> SkillStore:
    skills = ctx.skills
    assert isinstance(skills, StoreSkills)
    return skills.store


def put(ctx: Context, name: str, kind: str, payload: dict[str, Any]) -> None:
    store_of(ctx).put(Skill(name=name, kind=kind, payload=payload), overwrite=True)


def journal_of(ctx: Context) -> ListJournal:
    journal = ctx.journal
    assert isinstance(journal, ListJournal)
    return journal


def drive(state: State, ctx: Context, *, dt: float = 0.01, timeout: float = 120.0,
          setup: bool = True) -> str:
    """Run one state to its outcome (see the module docstring); raises on timeout."""
    if setup:
        state.setup(ctx)
    clock = ctx.cell.clock
    end = clock.now() + timeout
    first = True
    while True:
        outcome = state.tick(ctx, first)
        first = False
        if outcome is not None:
            state.on_exit(ctx)
            return outcome
        if clock.now() > end:
            raise TimeoutError(f"state {state.name} did not finish within {timeout} s")
        clock.sleep(dt)


def run_ticks(state: State, ctx: Context, n: int, *, dt: float = 0.01) -> str | None:
    """Tick a state ``n`` times (the first with ``first=True``); the outcome if it ended."""
    state.setup(ctx)
    for i in range(n):
        outcome = state.tick(ctx, i == 0)
        if outcome is not None:
            state.on_exit(ctx)
            return outcome
        ctx.cell.clock.sleep(dt)
    return None
