"""Salvage of damaged table files: every complete document before the damage.

A table file is ``{"_write_id": .., "_format": 1, "<table>": {"<doc id>": {...}, ...}, ...}``
(:mod:`engine.store.files`). A file cut short (a truncated copy, a disk that lost its tail) or
followed by garbage still holds its leading documents intact; :func:`salvage_tables` reads the
file left to right and keeps every document that parses completely, so that a run journal is
recovered to its last complete event and a shard keeps every entry before the cut.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from engine.errors import StoreCorrupt

from .files import FORMAT_VERSION, TableData, backup_path, decode_tables

#: The command that rebuilds damaged files, for messages.
RECOVER_HINT = "run `cell skills store recover`"

_DECODER = json.JSONDecoder(parse_constant=lambda token: float("nan"))
_WS = " \t\n\r"


class _Cut(Exception):
    """The text ends or stops being a table file here."""


def _skip(text: str, i: int) -> int:
    while i < len(text) and text[i] in _WS:
        i += 1
    return i


def _expect(text: str, i: int, ch: str) -> int:
    i = _skip(text, i)
    if i >= len(text) or text[i] != ch:
        raise _Cut
    return i + 1


def _value(text: str, i: int) -> tuple[Any, int]:
    try:
        return _DECODER.raw_decode(text, _skip(text, i))
    except ValueError:
        raise _Cut from None


def _finite(value: Any) -> bool:
    """No NaN or infinity anywhere in a parsed value (the store never writes them)."""
    if isinstance(value, float):
        return value == value and abs(value) != float("inf")
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    return True


def salvage_tables(raw: bytes) -> TableData:
    """Every complete document of a damaged table file, in file order.

    Parameters
    ----------
    raw : bytes
        Content of the file (any damage: truncated, garbage after or instead of the data).

    Returns
    -------
    dict
        ``{table: {doc id: document}}`` of the documents that parse completely and are JSON
        objects with finite numbers; empty when nothing can be saved. Keys starting with ``_``
        (write id, format) are dropped.
    """
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        text = raw[: exc.start].decode("utf-8")
    out: TableData = {}
    try:
        i = _expect(text, 0, "{")
        while True:
            i = _skip(text, i)
            if i < len(text) and text[i] == "}":
                return out
            name, i = _value(text, i)
            if not isinstance(name, str):
                raise _Cut
            i = _expect(text, i, ":")
            if name.startswith("_"):
                _, i = _value(text, i)
            else:
                i = _salvage_table(text, _expect(text, i, "{"), out.setdefault(name, {}))
            i = _skip(text, i)
            if i < len(text) and text[i] == ",":
                i += 1
    except _Cut:
        pass
    return out


def _salvage_table(text: str, i: int, docs: dict[str, dict[str, Any]]) -> int:
    """Documents of one table from ``text[i:]`` (just after its ``{``) into ``docs``."""
    while True:
        i = _skip(text, i)
        if i < len(text) and text[i] == "}":
            return i + 1
        doc_id, i = _value(text, i)
        if not isinstance(doc_id, str):
            raise _Cut
        doc, i = _value(text, _expect(text, i, ":"))
        if not isinstance(doc, dict) or not _finite(doc):
            raise _Cut
        docs[doc_id] = doc
        i = _skip(text, i)
        if i < len(text) and text[i] == ",":
            i += 1


@dataclass
class FoundFile:
    """A table file as found: its documents (parsed, or salvaged when damaged)."""

    path: Path
    exists: bool
    data: TableData
    problem: str | None = None
    newer: bool = False


def load_found(path: Path) -> FoundFile:
    """A table file as found: parsed, or the complete documents of a damaged one (with the
    reason); a missing file whose last good copy exists is a problem too."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        bak = backup_path(path)
        problem = (f"store file {path} is missing but its last good copy {bak.name} exists; "
                   f"{RECOVER_HINT}") if bak.exists() else None
        return FoundFile(path, False, {}, problem)
    try:
        return FoundFile(path, True, decode_tables(raw, path))
    except StoreCorrupt as exc:
        return FoundFile(path, True, salvage_tables(raw), str(exc), newer=_is_newer(raw))


def _is_newer(raw: bytes) -> bool:
    try:
        fmt = json.loads(raw).get("_format")
    except (ValueError, AttributeError, UnicodeDecodeError):
        return False
    return isinstance(fmt, int) and fmt > FORMAT_VERSION


def load_backup(path: Path) -> TableData:
    """Documents of the last good copy of ``path`` (salvaged when it is damaged too)."""
    bak = backup_path(path)
    try:
        raw = bak.read_bytes()
    except FileNotFoundError:
        return {}
    try:
        return decode_tables(raw, bak)
    except StoreCorrupt:
        return salvage_tables(raw)
