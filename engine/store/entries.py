"""Skill entries as values: :class:`Skill`, :class:`SkillInfo`, name rules and the export
file format (no storage here; see :mod:`engine.store.skills`)."""

from __future__ import annotations

import unicodedata
from dataclasses import dataclass, field
from typing import Any

from engine.errors import InvalidSkill, SchemaError, excerpt
from engine.provenance import Provenance, is_iso_time

from .kinds import object_from_payload, payload_from_object

#: Longest skill name accepted.
MAX_NAME_LENGTH = 128
#: Longest description accepted.
MAX_DESCRIPTION_LENGTH = 2000
#: Version of the export file layout written by :func:`export_document`.
EXPORT_FORMAT = 1


#: Punctuation a skill name may hold besides letters, digits and spaces.
NAME_PUNCTUATION = "_-."


def canonical_name(name: str) -> str:
    """The one form of a name the store keys by: Unicode NFC.

    ``"café"`` typed on one keyboard (U+00E9) and pasted from another source (``e`` + U+0301,
    NFD) are the same name to an operator, so they must be one skill (issue 16, section 6).
    Reads normalise too, so either form finds the skill.
    """
    return unicodedata.normalize("NFC", name) if isinstance(name, str) else name


def check_name(name: object) -> str:
    """Raise :class:`InvalidSkill` unless ``name`` is a valid skill name; return its
    :func:`canonical_name`.

    A name is 1 to :data:`MAX_NAME_LENGTH` characters: letters and digits of any script,
    spaces and the punctuation in :data:`NAME_PUNCTUATION` (``_``, ``-``, ``.``), starting with
    a letter, a digit or ``_`` (a leading ``-`` reads as an option on the command line, a
    leading ``.`` as a hidden file), without trailing spaces. Names appear in file names of
    exports, in behaviour files and on command lines, so shell wildcards (``*``, ``?``), path
    separators, quotes and control characters are refused.
    """
    if not isinstance(name, str):
        raise InvalidSkill(f"a skill name must be text, got {type(name).__name__}")
    name = canonical_name(name)
    if not name:
        raise InvalidSkill("a skill name must not be empty")
    if len(name) > MAX_NAME_LENGTH:
        raise InvalidSkill(f"skill name is {len(name)} characters long; the limit is "
                           f"{MAX_NAME_LENGTH}")
    rule = "use letters, digits, spaces, '_', '-' and '.'"
    for i, ch in enumerate(name):
        category = unicodedata.category(ch)
        if category in ("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"):
            raise InvalidSkill(f"skill name {excerpt(name)} contains a control character "
                               f"U+{ord(ch):04X} at position {i}")
        if ch in "/\\":
            raise InvalidSkill(f"skill name {excerpt(name)} contains a path separator "
                               f"{excerpt(ch)} at position {i}; {rule}")
        if not (category[0] in "LMN" or ch == " " or ch in NAME_PUNCTUATION):
            raise InvalidSkill(f"skill name {excerpt(name)} contains {excerpt(ch)} at position "
                               f"{i}; {rule}")
    first = unicodedata.category(name[0])[0]
    if not (first in "LN" or name[0] == "_"):
        raise InvalidSkill(f"skill name {excerpt(name)} must start with a letter, a digit or "
                           f"'_'; {rule}")
    if name != name.rstrip():
        raise InvalidSkill(f"skill name {excerpt(name)} ends with a space")
    return name


@dataclass(frozen=True)
class SkillInfo:
    """Metadata of one stored version of a skill (no payload).

    Attributes
    ----------
    name, kind : str
    version : int
        1, 2, ...
    written_by, written_at : str
        ``user@host`` and UTC ISO 8601 time of the write that made this version.
    provenance : Provenance
    description : str
    payload_bytes : int
        Size of the encoded payload.
    restored_from : int or None
        Version this one restores.
    deleted_by, deleted_at : str
        Set for entries in the trash.
    has_demonstration : bool
        A demonstration is stored with this version.
    """

    name: str
    kind: str
    version: int
    written_by: str
    written_at: str
    provenance: Provenance
    description: str = ""
    payload_bytes: int = 0
    restored_from: int | None = None
    deleted_by: str = ""
    deleted_at: str = ""
    has_demonstration: bool = False

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON form (used by ``--json`` output)."""
        return {"name": self.name, "kind": self.kind, "version": self.version,
                "written_by": self.written_by, "written_at": self.written_at,
                "provenance": self.provenance.to_dict(), "description": self.description,
                "payload_bytes": self.payload_bytes, "restored_from": self.restored_from,
                "deleted_by": self.deleted_by, "deleted_at": self.deleted_at,
                "has_demonstration": self.has_demonstration}


@dataclass(frozen=True)
class Skill:
    """A named skill: its kind, payload and provenance, plus the store's version fields.

    Build new skills with :meth:`from_object` (from a ``skills`` object) or directly with a
    kind and payload; ``version`` etc. are filled in by :meth:`SkillStore.put`.

    Attributes
    ----------
    name : str
        Unique key (:func:`check_name`).
    kind : str
        One of :data:`~engine.store.kinds.KINDS`.
    payload : dict
        Plain JSON payload of the kind (:mod:`engine.store.kinds`).
    provenance : Provenance or None
        None: :meth:`SkillStore.put` records the current user, host and time, source "teach".
    description : str
        Free text for the operator.
    version : int
        0 for a skill not yet stored.
    """

    name: str
    kind: str
    payload: dict[str, Any]
    provenance: Provenance | None = None
    description: str = ""
    version: int = 0
    written_by: str = ""
    written_at: str = ""
    restored_from: int | None = field(default=None, compare=False)

    @classmethod
    def from_object(cls, name: str, obj: Any, *, provenance: Provenance | None = None,
                    description: str = "") -> Skill:
        """Skill from a ``skills`` object with ``to_dict()`` (DMP, CartesianDMP, ALDMP,
        SkillFamily); the kind is the object's ``to_dict()["kind"]``."""
        kind, payload = payload_from_object(obj)
        return cls(name=name, kind=kind, payload=payload, provenance=provenance,
                   description=description)

    def to_object(self) -> Any:
        """The ``skills`` object (``Class.from_dict(payload)``; see
        :func:`~engine.store.kinds.object_from_payload` for pose kinds)."""
        return object_from_payload(self.kind, self.payload)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON form (export files, ``--json``)."""
        return {"name": self.name, "kind": self.kind, "version": self.version,
                "written_by": self.written_by, "written_at": self.written_at,
                "restored_from": self.restored_from, "description": self.description,
                "provenance": None if self.provenance is None else self.provenance.to_dict(),
                "payload": self.payload}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Skill:
        """Inverse of :meth:`to_dict` (version fields are kept as given)."""
        if not isinstance(d, dict):
            raise SchemaError(f"a skill must be an object, got {type(d).__name__}")
        for key in ("name", "kind", "payload"):
            if key not in d:
                raise SchemaError(f"skill lacks {key!r}; expected name, kind, payload")
        prov = d.get("provenance")
        version = d.get("version", 0)
        if not isinstance(version, int) or isinstance(version, bool) or version < 0:
            raise SchemaError(f"skill version must be a whole number >= 0, got {excerpt(version)}")
        written_at = d.get("written_at", "")
        if written_at not in ("", None) and not is_iso_time(written_at):
            raise SchemaError(f"skill written_at must be a UTC ISO 8601 time such as "
                              f"2026-01-31T12:00:00Z, got {excerpt(written_at)}")
        return cls(name=d["name"], kind=d["kind"], payload=d["payload"],
                   provenance=None if prov is None else Provenance.from_dict(prov),
                   description=str(d.get("description", "")), version=version,
                   written_by=str(d.get("written_by", "")),
                   written_at=str(written_at or ""),
                   restored_from=d.get("restored_from"))


def export_document(skills: list[Skill], demonstrations: dict[str, dict[str, Any]] | None = None
                    ) -> dict[str, Any]:
    """Export file content: ``{"format": "adaptive-cell/skills", "version": 1, "skills": [...]}``;
    each skill is :meth:`Skill.to_dict` plus an optional ``"demonstration"``."""
    demos = demonstrations or {}
    items = []
    for s in skills:
        d = s.to_dict()
        if s.name in demos:
            d["demonstration"] = demos[s.name]
        items.append(d)
    return {"format": "adaptive-cell/skills", "version": EXPORT_FORMAT, "skills": items}


def skills_from_export(doc: Any, source: str = "export file") -> list[tuple[Skill, Any]]:
    """Parse an export document into ``(skill, demonstration or None)`` pairs (not stored)."""
    if not isinstance(doc, dict) or doc.get("format") != "adaptive-cell/skills":
        raise SchemaError(f"{source} is not an adaptive-cell skill export (expected "
                          "\"format\": \"adaptive-cell/skills\")")
    if not isinstance(doc.get("version"), int) or doc["version"] > EXPORT_FORMAT:
        raise SchemaError(f"{source} has export version {doc.get('version')!r}; this program "
                          f"reads <= {EXPORT_FORMAT}")
    items = doc.get("skills")
    if not isinstance(items, list):
        raise SchemaError(f"{source} has no list of skills")
    out = []
    for i, item in enumerate(items):
        try:
            skill = Skill.from_dict(item)
        except SchemaError as exc:
            raise SchemaError(f"{source}, skill {i}: {exc}") from None
        out.append((skill, item.get("demonstration")))
    return out
