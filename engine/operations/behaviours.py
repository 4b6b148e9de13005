"""The workspace's behaviours, each with its validation status: ``cell behaviours ls`` and the
Behaviours box of the console's Sequences screen.

One listing for both front ends. Every ``*.yaml`` / ``*.yml`` file of the behaviours folder is
one :class:`BehaviourEntry`: loaded with its sub-behaviours
(:func:`~engine.behaviours.format.load_tree`) and checked against the skills in the store
(:func:`~engine.behaviours.validate.check` without a cell: devices and components are checked
by ``cell check NAME`` and at the start of a run, which need the cell). A file that does not
parse is an entry with its problems, never an exception. The skills an entry names and, on
request, the last run of each behaviour (the runs index) come with it.

>>> for entry in list_behaviours(workspace.behaviours_dir, store, runs=True):  # doctest: +SKIP
...     print(entry.name, entry.status, entry.skills, entry.last_run)
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from ..behaviours.format import load_tree
from ..behaviours.journal import RunSummary, StoreSkills, list_runs
from ..behaviours.schema import SUB_BEHAVIOUR, Behaviour, BehaviourError, Problem, Ref, Where
from ..behaviours.validate import check, default_registry
from ..errors import EngineError
from ..store import SkillStore

#: What became of a file: ``ok`` (it may run), ``invalid`` (it parses, the check found
#: problems), ``unreadable`` (it does not parse or cannot be read), ``error`` (the check
#: itself failed, e.g. the store could not be read).
Status = Literal["ok", "invalid", "unreadable", "error"]

#: File patterns of behaviours (not recursive: sub-behaviours are files of the same folder).
PATTERNS = ("*.yaml", "*.yml")


@dataclass(frozen=True)
class BehaviourEntry:
    """One behaviour file as listed.

    Attributes
    ----------
    name : str
        The behaviour's name (the file name without extension when it does not parse).
    path : Path
        The file.
    status : {"ok", "invalid", "unreadable", "error"}
        See :data:`Status`.
    problems : tuple of Problem
        Every problem with its file, line and fix (empty when ``ok``).
    tree : Behaviour or None
        The loaded behaviour (None unless it parsed).
    skills : tuple of str
        Skills its states (and included behaviours) name, literally or through a parameter's
        default, sorted.
    description : str
    last_run : RunSummary or None
        Its newest run, when asked for and there is one.
    """

    name: str
    path: Path
    status: Status
    problems: tuple[Problem, ...]
    tree: Behaviour | None
    skills: tuple[str, ...] = ()
    description: str = ""
    last_run: RunSummary | None = None

    @property
    def ok(self) -> bool:
        """Whether it passes validation (it may be started)."""
        return self.status == "ok"

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON (``cell behaviours ls --json``)."""
        run = self.last_run
        return {"name": self.name, "file": str(self.path), "status": self.status,
                "ok": self.ok, "problems": [p.to_dict() for p in self.problems],
                "skills": list(self.skills), "description": self.description,
                "last_run": None if run is None else {
                    "run": run.run, "status": run.status, "outcome": run.outcome,
                    "started": run.started, "ended": run.ended}}


def behaviour_files(folder: str | os.PathLike[str]) -> list[Path]:
    """The behaviour files of ``folder``, ``*.yaml`` then ``*.yml``, each sorted (empty when
    the folder does not exist)."""
    root = Path(folder)
    if not root.is_dir():
        return []
    return [p for pattern in PATTERNS for p in sorted(root.glob(pattern)) if p.is_file()]


def skills_named(tree: Behaviour) -> tuple[str, ...]:
    """Skills named by ``tree``'s states and the behaviours it includes: ``skill`` arguments
    (:class:`~engine.behaviours.state.ArgSpec`) given literally, through ``$param.NAME`` with
    a default, or left at the argument's default. Userdata references are known only at run
    time and are left out."""
    registry = default_registry()
    found: set[str] = set()
    seen: set[str] = set()
    todo = [tree]
    while todo:
        b = todo.pop()
        if b.name in seen:
            continue
        seen.add(b.name)
        todo.extend(b.subs.values())
        for spec in b.states.values():
            cls = registry.get(spec.type) if spec.type != SUB_BEHAVIOUR else None
            if cls is None:
                continue
            for arg, aspec in cls.ARGS.items():
                if aspec.type != "skill":
                    continue
                raw = spec.args.get(arg, aspec.default)
                if isinstance(raw, Ref):
                    pspec = b.parameters.get(raw.key) if raw.source == "param" else None
                    raw = None if pspec is None else pspec.default
                if isinstance(raw, str) and raw:
                    found.add(raw)
    return tuple(sorted(found))


def last_runs(store: SkillStore) -> dict[str, RunSummary]:
    """The newest run of each behaviour, by behaviour name (one read of the runs index)."""
    return {r.behaviour: r for r in list_runs(store.db)}


def _failed(path: Path, exc: EngineError) -> Problem:
    """The check of ``path`` could not be made (the store could not be read, ...)."""
    return Problem(Where(path), f"cannot check the behaviour: {exc}",
                   "check the store (`cell skills store check`) and list again")


def entry_from_file(path: Path, folder: Path, skills: StoreSkills | None,
                    runs: Mapping[str, RunSummary] | None = None) -> BehaviourEntry:
    """One file loaded and checked (:func:`list_behaviours`); never raises for the file's
    content."""
    runs = runs or {}
    try:
        tree = load_tree(path, folder)
    except BehaviourError as exc:
        return BehaviourEntry(path.stem, path, "unreadable", tuple(exc.problems),
                              None, last_run=runs.get(path.stem))
    except EngineError as exc:
        return BehaviourEntry(path.stem, path, "error", (_failed(path, exc),), None,
                              last_run=runs.get(path.stem))
    try:
        problems = check(tree, skills=skills)
    except BehaviourError as exc:
        return BehaviourEntry(tree.name, path, "invalid", tuple(exc.problems),
                              tree, skills_named(tree), tree.description, runs.get(tree.name))
    except EngineError as exc:
        return BehaviourEntry(tree.name, path, "error", (_failed(path, exc),), tree,
                              skills_named(tree), tree.description, runs.get(tree.name))
    return BehaviourEntry(tree.name, path, "invalid" if problems else "ok",
                          tuple(problems), tree, skills_named(tree),
                          tree.description, runs.get(tree.name))


def list_behaviours(folder: str | os.PathLike[str], store: SkillStore, *,
                    runs: bool = False) -> list[BehaviourEntry]:
    """Every behaviour file of ``folder`` (:func:`behaviour_files`), loaded and checked
    against the skills in ``store``.

    Parameters
    ----------
    folder : path-like
        The workspace's behaviours folder (``workspace.behaviours_dir``); missing means none.
    store : SkillStore
        The workspace's store: skill references are checked against it.
    runs : bool
        Also read each behaviour's last run from the runs index.

    Returns
    -------
    list of BehaviourEntry
        In file order; a file that does not parse is an entry with status ``unreadable``.
    """
    root = Path(folder)
    files = behaviour_files(root)
    if not files:
        return []
    found = last_runs(store) if runs else None
    skills = StoreSkills(store)
    return [entry_from_file(path, root, skills, found) for path in files]


__all__ = ["PATTERNS", "BehaviourEntry", "Status", "behaviour_files", "entry_from_file",
           "last_runs", "list_behaviours", "skills_named"]
