"""The skill store: named, versioned robot skills (thesis 2.3.2, Fig. 2.13).

In the thesis cell every taught skill is a named entry in a database; a sequence reads skills
by name, so re-teaching a motion overwrites its entry and the sequence never changes. Here a
name is a *key* (unique), every write makes a new version, an overwrite must say which version
it replaces, replaced versions stay in a history that can be restored, and deletes go to a
trash. Payloads round-trip the ``skills`` objects exactly (:mod:`engine.store.kinds`).

>>> store = SkillStore(tmp / "store")                                      # doctest: +SKIP
>>> s = store.put(Skill.from_object("approach", aldmp))                    # version 1
>>> store.put(Skill.from_object("approach", better), expected_version=1)   # version 2
>>> store.get("approach").to_object()                                      # an ALDMP
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from engine.errors import InvalidSkill, NotFound, SchemaError, StoreCorrupt, excerpt
from engine.provenance import Provenance, utc_now, write_stamp

from .database import Database
from .entries import MAX_DESCRIPTION_LENGTH, Skill, SkillInfo, canonical_name, check_name
from .kinds import (
    KINDS,
    MAX_PAYLOAD_BYTES,
    check_kind,
    check_payload,
    encoded_size,
)
from .repair import Problem, Recovery, check_store, recover_store
from .versioned import Record, VersionedTable


class SkillStore:
    """Named, versioned skills in a crash-safe, multi-process-safe TinyDB folder.

    Parameters
    ----------
    path : path-like
        Folder of the store (created on the first write), e.g. ``<workspace>/store``.
    lock_timeout : float
        Seconds a write waits for another process before :class:`~engine.errors.StoreBusy`.
    max_payload_bytes : int
        Largest encoded payload (and demonstration) accepted.
    clock : callable
        UTC ISO 8601 time source of write stamps and provenance.

    Files in the folder: ``skills.current/`` (current entries, spread over 32 files by a hash
    of the name, with each name's highest version), ``skills.history/`` (one file of every
    version per skill, with its highest version),
    ``skills.trash.json``, ``skills.blobs/`` (payloads by SHA-256), a ``.bak`` last good copy
    of every table file and ``store.lock``.
    """

    TABLE = "skills"

    def __init__(self, path: str | os.PathLike[str], *, lock_timeout: float = 10.0,
                 max_payload_bytes: int = MAX_PAYLOAD_BYTES,
                 clock: Callable[[], str] = utc_now) -> None:
        self.path = Path(path)
        self.db = Database(self.path, lock_timeout=lock_timeout)
        self.max_payload_bytes = max_payload_bytes
        self._clock = clock
        self.table = VersionedTable(self.db, self.TABLE, lambda: write_stamp(self._clock),
                                    noun="skill")

    # -- reads ----------------------------------------------------------------------------
    def names(self) -> list[str]:
        """Sorted names of the current skills."""
        return self.table.keys()

    def __contains__(self, name: object) -> bool:
        return isinstance(name, str) and canonical_name(name) in set(self.names())

    def entries(self) -> list[SkillInfo]:
        """Metadata of every current skill, sorted by name."""
        return [self._info(r) for r in self.table.records()]

    def info(self, name: str) -> SkillInfo:
        """Metadata of the current version of ``name`` (:class:`NotFound` if none)."""
        return self._info(self.table.get(canonical_name(name)))

    def get(self, name: str, version: int | None = None) -> Skill:
        """The current skill ``name``, or an older ``version`` of it from its history.

        Raises
        ------
        NotFound
            No such skill (or version); the message says when it is in the trash.
        StoreCorrupt
            The store file or the payload does not parse.
        """
        name = canonical_name(name)
        if version is None:
            with self.db.snapshot() as tx:
                rec = self.table.get(name, tx)
                payload = self.table.read_blob(rec, "payload", tx)
            return self._skill(rec, payload)
        with self.db.snapshot() as tx:
            cur = self.table.find(tx, name)
        candidates = [] if cur is None else [cur]
        with contextlib.suppress(NotFound):
            candidates += self.table.history(name)
        candidates += [r for r in self.table.trash() if r.key == name]
        for rec in candidates:
            if rec.version == version:
                return self._skill(rec, self.table.read_blob(rec, "payload"))
        found = sorted({r.version for r in candidates})
        raise NotFound(f"skill {excerpt(name)} has no version {version} "
                       f"(versions: {found or 'none'})")

    def demonstration(self, name: str) -> dict[str, Any] | None:
        """The demonstration stored with the current version (``{"columns", "t", "y"}``)."""
        rec = self.table.get(canonical_name(name))
        if "demonstration" not in rec.blobs:
            return None
        demo = self.table.read_blob(rec, "demonstration")
        return demo if isinstance(demo, dict) else None

    def history(self, name: str) -> list[SkillInfo]:
        """Replaced versions of ``name``, oldest first."""
        return [self._info(r) for r in self.table.history(canonical_name(name))]

    def trash(self) -> list[SkillInfo]:
        """Deleted skills, most recently deleted last."""
        return [self._info(r) for r in self.table.trash()]

    # -- writes ---------------------------------------------------------------------------
    def put(self, skill: Skill, expected_version: int | None = None, *, overwrite: bool = False,
            demonstration: dict[str, Any] | None = None) -> Skill:
        """Store a new version of ``skill.name``.

        Parameters
        ----------
        skill : Skill
            Name, kind, payload, provenance (None: now, current user, source "teach").
        expected_version : int or None
            The version this write replaces; None means the name must not exist yet.
        overwrite : bool
            Replace whatever version is current (the CLI's ``--overwrite``).
        demonstration : dict, optional
            The demonstration the skill was fitted from, ``{"columns": [..], "t": [K],
            "y": [K][d]}``, kept with this version for plots.

        Returns
        -------
        Skill
            The stored skill with its new version and write stamp.

        Raises
        ------
        InvalidSkill, SchemaError
            Bad name, kind, payload or provenance; nothing is written.
        Conflict
            The current version is not ``expected_version`` (message: who wrote it, when).
        StoreBusy
            Another process held the lock for longer than ``lock_timeout``.
        """
        skill = dataclasses.replace(skill, name=check_name(skill.name)) \
            if isinstance(skill, Skill) else skill
        body = self._validated_body(skill)
        blobs: dict[str, Any] = {"payload": skill.payload}
        if demonstration is not None:
            encoded_size(demonstration, "demonstration", self.max_payload_bytes)
            blobs["demonstration"] = demonstration
        rec = self.table.put(skill.name, body, blobs, expected_version=expected_version,
                             overwrite=overwrite, max_blob_bytes=None)
        return self._skill(rec, skill.payload)

    def put_many(self, skills: list[Skill], *, overwrite: bool = False,
                 demonstrations: dict[str, dict[str, Any]] | None = None) -> list[Skill]:
        """Store several skills in one transaction (all or none); every name must be new
        unless ``overwrite``. Used by ``import`` and for bulk loading."""
        demos = {canonical_name(k): v for k, v in (demonstrations or {}).items()}
        skills = [dataclasses.replace(s, name=check_name(s.name)) if isinstance(s, Skill) else s
                  for s in skills]
        names = [s.name for s in skills]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise InvalidSkill(f"the same name appears more than once: {dup}")
        items = []
        for skill in skills:
            blobs: dict[str, Any] = {"payload": skill.payload}
            if skill.name in demos:
                encoded_size(demos[skill.name], "demonstration", self.max_payload_bytes)
                blobs["demonstration"] = demos[skill.name]
            items.append((skill.name, self._validated_body(skill), blobs))
        recs = self.table.put_many(items, overwrite=overwrite)
        return [self._skill(r, s.payload) for r, s in zip(recs, skills, strict=True)]

    def restore(self, name: str, version: int) -> Skill:
        """Make old ``version`` of ``name`` current again, as a new version."""
        rec = self.table.restore(canonical_name(name), version)
        return self._skill(rec, self.table.read_blob(rec, "payload"))

    def delete(self, name: str, expected_version: int | None = None) -> SkillInfo:
        """Move ``name`` to the trash (its history is kept)."""
        return self._info(self.table.delete(canonical_name(name),
                                            expected_version=expected_version))

    def rename(self, old: str, new: str, expected_version: int | None = None) -> Skill:
        """Rename ``old`` to ``new`` (a new name; the old entry goes to the trash). Check
        :func:`engine.where_used.find_references` first: behaviours refer to skills by name."""
        new = check_name(new)
        rec = self.table.rename(canonical_name(old), new, expected_version=expected_version)
        return self._skill(rec, self.table.read_blob(rec, "payload"))

    def undelete(self, name: str) -> Skill:
        """Bring the most recently deleted ``name`` back from the trash."""
        rec = self.table.undelete(canonical_name(name))
        return self._skill(rec, self.table.read_blob(rec, "payload"))

    def empty_trash(self) -> int:
        """Delete the trash for good; returns the number of entries removed."""
        return self.table.empty_trash()

    def recover(self) -> Recovery:
        """Rebuild damaged store files from everything that survives
        (:func:`engine.store.repair.recover_store`)."""
        return recover_store(self.db)

    def check(self) -> list[Problem]:
        """Problems of the store files, one line each: files that do not parse, documents of
        the wrong layout, inconsistent files, damaged blobs (empty when healthy)."""
        return check_store(self.db)

    # -- helpers --------------------------------------------------------------------------
    def _validated_body(self, skill: Skill) -> dict[str, Any]:
        if not isinstance(skill, Skill):
            raise InvalidSkill(f"put() takes a Skill, got {type(skill).__name__}; use "
                               "Skill.from_object(name, obj)")
        check_name(skill.name)
        check_kind(skill.kind)
        encoded_size(skill.payload, "payload", self.max_payload_bytes)
        check_payload(skill.kind, skill.payload)
        if not isinstance(skill.description, str) or \
                len(skill.description) > MAX_DESCRIPTION_LENGTH:
            raise InvalidSkill(f"description must be text of at most {MAX_DESCRIPTION_LENGTH} "
                               "characters")
        prov = skill.provenance or Provenance.now("teach", clock=self._clock)
        if not isinstance(prov, Provenance):
            raise InvalidSkill(f"provenance must be a Provenance, got {type(prov).__name__}")
        prov_dict = prov.to_dict()
        encoded_size(prov_dict, "provenance", 64 * 1024)
        Provenance.from_dict(prov_dict)
        return {"kind": skill.kind, "description": skill.description, "provenance": prov_dict}

    def _body(self, rec: Record) -> tuple[str, Provenance, str]:
        body = rec.body
        kind = body.get("kind")
        if kind not in KINDS:
            raise StoreCorrupt(f"skill {rec.key!r} version {rec.version} in {self.path} has "
                               f"unknown kind {kind!r} (written by a newer program?); expected "
                               f"one of {list(KINDS)}")
        if "payload" not in rec.blobs:
            raise StoreCorrupt(f"skill {rec.key!r} version {rec.version} in {self.path} has no "
                               "payload reference")
        try:
            prov = Provenance.from_dict(body.get("provenance", {}))
        except SchemaError as exc:
            raise StoreCorrupt(f"skill {rec.key!r} version {rec.version} in {self.path}: "
                               f"{exc}") from None
        return str(kind), prov, str(body.get("description", ""))

    def _info(self, rec: Record) -> SkillInfo:
        kind, prov, desc = self._body(rec)
        return SkillInfo(name=rec.key, kind=kind, version=rec.version,
                         written_by=rec.written_by, written_at=rec.written_at, provenance=prov,
                         description=desc, payload_bytes=int(rec.blobs["payload"].get("bytes", 0)),
                         restored_from=rec.restored_from, deleted_by=rec.deleted_by,
                         deleted_at=rec.deleted_at,
                         has_demonstration="demonstration" in rec.blobs)

    def _skill(self, rec: Record, payload: Any) -> Skill:
        kind, prov, desc = self._body(rec)
        if not isinstance(payload, dict):
            raise StoreCorrupt(f"payload of skill {rec.key!r} version {rec.version} is not an "
                               "object")
        return Skill(name=rec.key, kind=kind, payload=payload, provenance=prov,
                     description=desc, version=rec.version, written_by=rec.written_by,
                     written_at=rec.written_at, restored_from=rec.restored_from)
