"""Where is a skill used? Scan a folder of behaviour YAML files for references to a name.

Behaviour files refer to skills by name. The look-up is deliberately conservative: every YAML
*string scalar value* (not a mapping key) equal to the name counts as a reference, whatever key
it sits under, so a rename or delete is never allowed to miss a use. Files that do not parse are
reported separately instead of being skipped silently.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import yaml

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

    @property
    def used(self) -> bool:
        """True when at least one behaviour refers to the name."""
        return bool(self.references)


def _walk(node: yaml.Node, name: str, path: Path, key: str, out: list[Reference]) -> None:
    stack: list[tuple[yaml.Node, str]] = [(node, key)]
    seen: set[int] = set()
    while stack:
        n, at = stack.pop()
        if id(n) in seen:  # YAML anchors/aliases share nodes
            continue
        seen.add(id(n))
        if isinstance(n, yaml.ScalarNode):
            if n.tag == "tag:yaml.org,2002:str" and n.value == name:
                out.append(Reference(path, n.start_mark.line + 1, n.start_mark.column + 1,
                                     at or "<document>"))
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
    root = Path(folder)
    refs: list[Reference] = []
    unreadable: list[tuple[Path, str]] = []
    if not root.is_dir():
        return WhereUsed(name, refs, unreadable)
    files = sorted({p for pattern in PATTERNS for p in root.rglob(pattern) if p.is_file()})
    for path in files:
        try:
            text = path.read_text(encoding="utf-8")
            docs = list(yaml.compose_all(text, Loader=yaml.SafeLoader))
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            unreadable.append((path, str(exc).splitlines()[0] if str(exc) else type(exc).__name__))
            continue
        for i, doc in enumerate(docs):
            if doc is not None:
                _walk(doc, name, path, "" if len(docs) == 1 else f"[{i}]", refs)
    refs.sort(key=lambda r: (str(r.path), r.line, r.column))
    return WhereUsed(name, refs, unreadable)
