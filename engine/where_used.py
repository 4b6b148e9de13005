"""Where is a skill used? Scan a folder of behaviour YAML files for references to a name.

Behaviour files refer to skills by name. The look-up is deliberately conservative: every YAML
*string scalar value* (not a mapping key) equal to the name counts as a reference, whatever key
it sits under, so a rename or delete is never allowed to miss a use. Files that do not parse are
reported separately instead of being skipped silently.

The rule built on it, once for every front end (:func:`refuse_if_used`): a skill that
behaviours refer to is not deleted or renamed unless the operator forces it; the refusal
(:class:`SkillInUse`) names the first few references and their count.
"""

from __future__ import annotations

import os
from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import yaml

from .errors import Conflict

#: File patterns scanned (recursively).
PATTERNS = ("*.yaml", "*.yml")


@dataclass(frozen=True)
class Reference:
    """One use of a name.

    Attributes
    ----------
    path : Path
        Behaviour file.
    line, column : int
        1-based position of the scalar.
    key : str
        Dotted path of the value inside the document (``states[2].skill``).
    """

    path: Path
    line: int
    column: int
    key: str

    def __str__(self) -> str:
        return f"{self.path}:{self.line}"


@dataclass(frozen=True)
class WhereUsed:
    """Result of a scan: the references and the files that could not be read."""

    name: str
    references: list[Reference]
    unreadable: list[tuple[Path, str]]
    folder: Path | None = field(default=None, compare=False)

    @property
    def used(self) -> bool:
        """True when at least one behaviour refers to the name."""
        return bool(self.references)

    def describe(self, limit: int = 3) -> str:
        """The references in one line: ``a.yaml:2, b.yaml:7 and 3 more`` (paths relative to
        the scanned folder)."""
        shown = [self._where(r) for r in self.references[:limit]]
        more = len(self.references) - len(shown)
        return ", ".join(shown) + (f" and {more} more" if more > 0 else "")

    def _where(self, ref: Reference) -> str:
        path = ref.path
        if self.folder is not None and path.is_relative_to(self.folder):
            path = path.relative_to(self.folder)
        return f"{path}:{ref.line}"


#: What a refused operation was going to do, as the refusal says it.
Action = Literal["delete", "rename"]
_ACTION_WORDS: dict[Action, str] = {"delete": "move it to the trash", "rename": "rename it"}


class SkillInUse(Conflict):
    """A skill that behaviours refer to was to be deleted or renamed without force.

    Attributes
    ----------
    where_used : WhereUsed
        The references found.
    action : {"delete", "rename"}
    uses : str
        The refusal without the advice on forcing it, for a front end that asks instead
        (``skill 'grasp' is used by 2 behaviour references: a.yaml:2, b.yaml:7``).
    """

    def __init__(self, where_used: WhereUsed, action: Action) -> None:
        n = len(where_used.references)
        self.where_used = where_used
        self.action = action
        self.uses = (f"skill {where_used.name!r} is used by {n} behaviour "
                     f"reference{'' if n == 1 else 's'}: {where_used.describe()}")
        super().__init__(f"{self.uses}; pass --force to {_ACTION_WORDS[action]} anyway",
                         name=where_used.name)


def refuse_if_used(where_used: WhereUsed, action: Action, *, force: bool) -> None:
    """The where-used rule: raise :class:`SkillInUse` when behaviours refer to the skill and
    the operator did not force the ``action``."""
    if where_used.used and not force:
        raise SkillInUse(where_used, action)


def _walk(node: yaml.Node, names: Collection[str], path: Path, key: str,
          out: dict[str, list[Reference]]) -> None:
    stack: list[tuple[yaml.Node, str]] = [(node, key)]
    seen: set[int] = set()
    while stack:
        n, at = stack.pop()
        if id(n) in seen:  # YAML anchors/aliases share nodes
            continue
        seen.add(id(n))
        if isinstance(n, yaml.ScalarNode):
            if n.tag == "tag:yaml.org,2002:str" and n.value in names:
                out[n.value].append(Reference(path, n.start_mark.line + 1,
                                              n.start_mark.column + 1, at or "<document>"))
        elif isinstance(n, yaml.SequenceNode):
            stack.extend((item, f"{at}[{i}]") for i, item in enumerate(n.value))
        elif isinstance(n, yaml.MappingNode):
            for k, v in n.value:
                label = k.value if isinstance(k, yaml.ScalarNode) else "?"
                stack.append((v, f"{at}.{label}" if at else str(label)))


def find_references(folder: str | os.PathLike[str], name: str) -> WhereUsed:
    """Every behaviour file under ``folder`` that refers to ``name``.

    Parameters
    ----------
    folder : path-like
        Folder of behaviour files (``*.yaml``, ``*.yml``, recursively). A missing folder means
        no behaviours yet: the result is empty.
    name : str
        Skill name to look for.

    Returns
    -------
    WhereUsed
        References sorted by file and line, plus files that do not parse.
    """
    return find_all_references(folder, [name])[name]


def find_all_references(folder: str | os.PathLike[str], names: Collection[str]
                        ) -> dict[str, WhereUsed]:
    """:func:`find_references` for many names with one scan of the folder (the Skills table).

    Returns
    -------
    dict of str to WhereUsed
        One entry per name (empty results included).
    """
    root = Path(folder)
    wanted = set(names)
    refs: dict[str, list[Reference]] = {n: [] for n in wanted}
    unreadable: list[tuple[Path, str]] = []
    files = (sorted({p for pattern in PATTERNS for p in root.rglob(pattern) if p.is_file()})
             if root.is_dir() and wanted else [])
    for path in files:
        try:
            text = path.read_text(encoding="utf-8")
            docs = list(yaml.compose_all(text, Loader=yaml.SafeLoader))
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            unreadable.append((path, str(exc).splitlines()[0] if str(exc) else type(exc).__name__))
            continue
        for i, doc in enumerate(docs):
            if doc is not None:
                _walk(doc, wanted, path, "" if len(docs) == 1 else f"[{i}]", refs)
    out = {}
    for name in wanted:
        found = sorted(refs[name], key=lambda r: (str(r.path), r.line, r.column))
        out[name] = WhereUsed(name, found, list(unreadable), root)
    return out
