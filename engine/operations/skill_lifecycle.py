"""The life of a stored skill after teaching: delete to the trash, undelete, restore an old
version, rename, empty the trash (thesis 2.3.2: sequences refer to skills by name).

One where-used rule for every front end (:func:`engine.where_used.refuse_if_used`): deleting or
renaming a skill that behaviours refer to is refused unless forced, because the behaviours
would no longer find it. The refusal (:class:`~engine.where_used.SkillInUse`, a
:class:`~engine.errors.Conflict`) names the first few references and their count; the command
line forces with ``--force``, the console's refusal dialog offers "delete anyway".

>>> life = SkillLifecycle(store, workspace.behaviours_dir)        # doctest: +SKIP
>>> life.delete("grasp")                                           # SkillInUse if used
>>> life.delete("grasp", force=True).info.version
"""

from __future__ import annotations

import os
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path

from ..store import Skill, SkillInfo, SkillStore
from ..where_used import WhereUsed, find_all_references, find_references, refuse_if_used


@dataclass(frozen=True)
class Deleted:
    """A skill moved to the trash.

    Attributes
    ----------
    info : SkillInfo
        The deleted version (``deleted_by``, ``deleted_at`` set).
    where_used : WhereUsed
        References that were found (non-empty only when forced) and unreadable files.
    """

    info: SkillInfo
    where_used: WhereUsed


@dataclass(frozen=True)
class Renamed:
    """A skill under its new name (the old entry is in the trash, so undelete reverts it)."""

    skill: Skill
    old: str
    where_used: WhereUsed


class SkillLifecycle:
    """Delete, undelete, restore, rename and empty the trash, with the where-used rule.

    Parameters
    ----------
    store : SkillStore
        The workspace's skills.
    behaviours : path-like
        Folder of the behaviour files that refer to skills (``<workspace>/behaviours``).
    """

    def __init__(self, store: SkillStore, behaviours: str | os.PathLike[str]) -> None:
        self.store = store
        self.behaviours = Path(behaviours)

    # -- where used -----------------------------------------------------------------------
    def where_used(self, name: str) -> WhereUsed:
        """Behaviour references to ``name`` (and files that do not parse)."""
        return find_references(self.behaviours, name)

    def usage(self, names: Collection[str]) -> dict[str, WhereUsed]:
        """:meth:`where_used` of many names with one scan of the behaviours."""
        return find_all_references(self.behaviours, names)

    def check_delete(self, name: str) -> WhereUsed:
        """Everything :meth:`delete` checks before writing, without writing: NotFound when
        there is no such skill, SkillInUse when behaviours refer to it."""
        self.store.info(name)
        used = self.where_used(name)
        refuse_if_used(used, "delete", force=False)
        return used

    # -- writes ---------------------------------------------------------------------------
    def delete(self, name: str, *, force: bool = False,
               expected_version: int | None = None) -> Deleted:
        """Move ``name`` to the trash (its history is kept).

        Parameters
        ----------
        name : str
        force : bool
            Delete even when behaviours refer to it.
        expected_version : int, optional
            The version the operator saw; a newer one is a Conflict.

        Raises
        ------
        NotFound
            No such skill (checked before the behaviours are scanned).
        SkillInUse
            Behaviours refer to it and ``force`` is False.
        """
        self.store.info(name)
        used = self.where_used(name)
        refuse_if_used(used, "delete", force=force)
        return Deleted(self.store.delete(name, expected_version), used)

    def rename(self, old: str, new: str, *, force: bool = False,
               expected_version: int | None = None) -> Renamed:
        """Give ``old`` the new name ``new`` (which must not exist); refused while behaviours
        refer to ``old`` unless ``force`` (they would not find ``new``)."""
        self.store.info(old)
        used = self.where_used(old)
        refuse_if_used(used, "rename", force=force)
        return Renamed(self.store.rename(old, new, expected_version), old, used)

    def undelete(self, name: str) -> Skill:
        """Bring the most recently deleted ``name`` back from the trash."""
        return self.store.undelete(name)

    def restore(self, name: str, version: int) -> Skill:
        """Make the old ``version`` of ``name`` current again, as a new version."""
        return self.store.restore(name, version)

    def empty_trash(self) -> int:
        """Delete the trash for good; the number of entries removed."""
        return self.store.empty_trash()
