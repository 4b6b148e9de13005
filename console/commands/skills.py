"""``cell skills``: the named, versioned skill store (thesis 2.3.2).

Store management lives here (ls, show, history, restore, rm, trash, undelete, export, import,
where-used, store recover/check); teaching and using motions (fit, learn, generalize, rollout,
plot) live in :mod:`console.commands.skills_motion`.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from engine.errors import BadInput
from engine.provenance import Provenance
from engine.store import KINDS, Skill, SkillInfo, export_document, skills_from_export

from . import LazyGroup
from ._common import CommandError, data_command, emit, note, open_store, print_table, workspace

if TYPE_CHECKING:      # the where-used rule reads behaviour files (yaml): loaded when used
    from engine.operations.skill_lifecycle import SkillLifecycle
    from engine.where_used import WhereUsed


def _table(title: str, columns: list[str], rows: list[list[str]]) -> None:
    """Skill tables: names and kinds stay whole, the other columns wrap."""
    print_table(columns, rows, keys=2 if columns[:2] == ["name", "kind"] else 1, title=title)


def _short_time(iso: str) -> str:
    return iso[:19].replace("T", " ") if iso else ""


@click.group(cls=LazyGroup)
def skills() -> None:
    """Named, versioned robot skills in the cell workspace.

    \b
    A name is a key: overwriting needs --overwrite, every write makes a new version, replaced
    versions stay in the history (`history`, `restore`) and `rm` moves to the trash
    (`trash`, `undelete`). Exit codes: 0 ok, 1 error, 2 bad input, 3 not found, 4 conflict,
    5 store busy.
    """


@skills.command("ls")
@click.option("--kind", type=click.Choice(KINDS), default=None,
              help="Only skills of this kind.")
@data_command
def ls_command(home: str | None, as_json: bool, kind: str | None) -> None:
    """List the skills."""
    infos = [i for i in open_store(home).entries() if kind is None or i.kind == kind]
    emit({"skills": [i.to_dict() for i in infos]}, as_json, lambda: _table(
        f"{len(infos)} skills", ["name", "kind", "v", "written", "by", "source"],
        [[i.name, i.kind, str(i.version), _short_time(i.written_at), i.written_by,
          i.provenance.source] for i in infos]))


def _describe_payload(payload: dict[str, Any]) -> list[tuple[str, str]]:
    out = []
    for key, value in payload.items():
        if isinstance(value, list) and value and isinstance(value[0], list):
            out.append((key, f"array {len(value)} x {len(value[0])}"))
        elif isinstance(value, list) and len(value) > 8:
            out.append((key, f"array of {len(value)}"))
        else:
            text = json.dumps(value)
            out.append((key, text if len(text) <= 70 else text[:67] + "..."))
    return out


@skills.command("show")
@click.argument("name")
@click.option("--version", "version", type=int, default=None, help="An older version.")
@data_command
def show_command(home: str | None, as_json: bool, name: str, version: int | None) -> None:
    """Show one skill: kind, version, provenance and payload."""
    skill = open_store(home).get(name, version)

    def human() -> None:
        prov = skill.provenance or Provenance("", "", "")
        lines = [f"{skill.name}  ({skill.kind}, version {skill.version})",
                 f"  written   {skill.written_at} by {skill.written_by}"
                 + (f" (restored from version {skill.restored_from})"
                    if skill.restored_from else ""),
                 f"  taught    {prov.time} by {prov.author}@{prov.host}, source {prov.source}"
                 + (f", robot {prov.robot}" if prov.robot else "")]
        if prov.cell_state:
            lines.append("  cell      " + ", ".join(f"{k}={v}" for k, v in
                                                   prov.cell_state.items()))
        if skill.description:
            lines.append(f"  about     {skill.description}")
        if skill.kind == "reconfiguration":
            lines += [f"  {line}" for line in skill.to_object().lines()]
            lines.append(f"  {'run it':<9} cell sim program {skill.name}, or a behaviour "
                         f"state taught_program")
        else:
            lines += [f"  {k:<13} {v}" for k, v in _describe_payload(skill.payload)]
        click.echo("\n".join(lines))

    emit({"skill": skill.to_dict()}, as_json, human)


def _info_rows(infos: list[SkillInfo]) -> list[list[str]]:
    return [[str(i.version), _short_time(i.written_at), i.written_by,
             "" if i.restored_from is None else f"restore of {i.restored_from}"] for i in infos]


@skills.command("history")
@click.argument("name")
@data_command
def history_command(home: str | None, as_json: bool, name: str) -> None:
    """Replaced versions of a skill (oldest first) and the current one."""
    store = open_store(home)
    old = store.history(name)
    current = [store.info(name)] if name in store else []
    emit({"name": name, "history": [i.to_dict() for i in old],
          "current": current[0].to_dict() if current else None}, as_json,
         lambda: _table(f"history of {name}", ["version", "written", "by", "note"],
                        _info_rows(old) + [[*r[:3], (r[3] + " (current)").strip()]
                                           for r in _info_rows(current)]))


@skills.command("restore")
@click.argument("name")
@click.argument("version", type=int)
@data_command
def restore_command(home: str | None, as_json: bool, name: str, version: int) -> None:
    """Make an old VERSION of NAME current again (as a new version)."""
    skill = _lifecycle(home, None).restore(name, version)
    emit({"skill": _summary(skill)}, as_json, lambda: note(
        f"restored {name} version {version} as version {skill.version}"))


def _summary(skill: Skill) -> dict[str, Any]:
    return {"name": skill.name, "kind": skill.kind, "version": skill.version,
            "written_by": skill.written_by, "written_at": skill.written_at,
            "restored_from": skill.restored_from}


def _lifecycle(home: str | None, behaviours: str | None) -> SkillLifecycle:
    """Delete, rename, restore, ... with the where-used rule over the behaviours folder
    (``--behaviours``, default ``<workspace>/behaviours``)."""
    from engine.operations.skill_lifecycle import SkillLifecycle

    folder = Path(behaviours) if behaviours else workspace(home).behaviours_dir
    return SkillLifecycle(open_store(home), folder)


def _print_where_used(result: WhereUsed) -> None:
    for ref in result.references:
        click.echo(f"{ref.path}:{ref.line}:{ref.column}: {ref.key}")
    for path, reason in result.unreadable:
        note(f"warning: cannot read {path}: {reason}")


def _warn_unreadable(result: WhereUsed) -> None:
    for path, reason in result.unreadable:
        note(f"warning: cannot read {path} (it may refer to {result.name}): {reason}")


@skills.command("where-used")
@click.argument("name")
@click.option("--behaviours", type=click.Path(file_okay=False, exists=True), default=None,
              help="Folder of behaviour files (default: <workspace>/behaviours).")
@data_command
def where_used_command(home: str | None, as_json: bool, name: str,
                       behaviours: str | None) -> None:
    """List the behaviour files that refer to NAME (file:line:column: key)."""
    result = _lifecycle(home, behaviours).where_used(name)
    emit({"name": name, "references": [
        {"path": str(r.path), "line": r.line, "column": r.column, "key": r.key}
        for r in result.references],
        "unreadable": [{"path": str(p), "reason": why} for p, why in result.unreadable]},
        as_json, lambda: _print_where_used(result))


@skills.command("rm")
@click.argument("name")
@click.option("--force", is_flag=True, help="Delete even when behaviours refer to NAME.")
@click.option("--behaviours", type=click.Path(file_okay=False, exists=True), default=None,
              help="Folder of behaviour files (default: <workspace>/behaviours).")
@data_command
def rm_command(home: str | None, as_json: bool, name: str, force: bool,
               behaviours: str | None) -> None:
    """Move a skill to the trash (refused while behaviours use it, unless --force)."""
    done = _lifecycle(home, behaviours).delete(name, force=force)
    info = done.info
    _warn_unreadable(done.where_used)
    emit({"deleted": info.to_dict()}, as_json, lambda: note(
        f"moved {name} (version {info.version}) to the trash; `cell skills undelete {name}` "
        "brings it back"))


@skills.command("mv")
@click.argument("old")
@click.argument("new")
@click.option("--force", is_flag=True, help="Rename even when behaviours refer to OLD.")
@click.option("--behaviours", type=click.Path(file_okay=False, exists=True), default=None,
              help="Folder of behaviour files (default: <workspace>/behaviours).")
@data_command
def mv_command(home: str | None, as_json: bool, old: str, new: str, force: bool,
               behaviours: str | None) -> None:
    """Rename a skill (refused while behaviours use the old name, unless --force)."""
    done = _lifecycle(home, behaviours).rename(old, new, force=force)
    skill = done.skill
    _warn_unreadable(done.where_used)
    emit({"skill": _summary(skill), "renamed_from": old}, as_json,
         lambda: note(f"renamed {old} to {new} (version {skill.version})"))


@skills.command("trash")
@click.option("--empty", is_flag=True, help="Delete everything in the trash for good.")
@click.option("--yes", is_flag=True, help="Do not ask before emptying.")
@data_command
def trash_command(home: str | None, as_json: bool, empty: bool, yes: bool) -> None:
    """List deleted skills, or empty the trash with --empty."""
    store = open_store(home)
    if empty:
        if not yes:
            if not sys.stdin.isatty():
                raise BadInput("emptying the trash cannot be undone; pass --yes")
            click.confirm("Delete everything in the trash for good?", abort=True, err=True)
        n = _lifecycle(home, None).empty_trash()
        emit({"removed": n}, as_json, lambda: note(f"removed {n} entries from the trash"))
        return
    infos = store.trash()
    emit({"trash": [i.to_dict() for i in infos]}, as_json, lambda: _table(
        f"{len(infos)} in the trash", ["name", "kind", "version", "deleted", "by"],
        [[i.name, i.kind, str(i.version), _short_time(i.deleted_at), i.deleted_by]
         for i in infos]))


@skills.command("undelete")
@click.argument("name")
@data_command
def undelete_command(home: str | None, as_json: bool, name: str) -> None:
    """Bring a skill back from the trash."""
    skill = _lifecycle(home, None).undelete(name)
    emit({"skill": _summary(skill)}, as_json,
         lambda: note(f"brought back {name} (version {skill.version})"))


@skills.command("export")
@click.argument("names", nargs=-1)
@click.option("--out", "out", type=click.Path(dir_okay=False, allow_dash=True), required=True,
              help="Export file (JSON); - for stdout.")
@click.option("--all", "export_all", is_flag=True, help="Export every skill.")
@data_command
def export_command(home: str | None, as_json: bool, names: tuple[str, ...], out: str,
                   export_all: bool) -> None:
    """Write skills (payload, provenance, demonstration) to a JSON file."""
    store = open_store(home)
    chosen = store.names() if export_all else list(names)
    if not chosen:
        raise BadInput("name the skills to export, or pass --all")
    items = [store.get(n) for n in chosen]
    demos = {n: d for n in chosen if (d := store.demonstration(n)) is not None}
    text = json.dumps(export_document(items, demos), ensure_ascii=False, allow_nan=False)
    if out == "-":
        click.echo(text)
    else:
        from engine.store.files import atomic_write

        atomic_write(Path(out).absolute(), text.encode("utf-8"), backup=False)
        emit({"exported": chosen, "file": str(out)}, as_json,
             lambda: note(f"exported {len(chosen)} skill(s) to {out}"))


#: Largest export file `cell skills import` reads [bytes].
MAX_EXPORT_BYTES = 256 * 1024 * 1024


def _read_export(file: str) -> Any:
    """The JSON document of an export file (``-``: stdin), refused as BadInput (one line) when
    it is missing, larger than :data:`MAX_EXPORT_BYTES` (checked before reading), not UTF-8,
    not JSON, or nested too deeply."""
    limit = (f"{MAX_EXPORT_BYTES // 2**20} MiB" if MAX_EXPORT_BYTES >= 2**20
             else f"{MAX_EXPORT_BYTES} bytes")
    try:
        if file == "-":
            data = sys.stdin.buffer.read(MAX_EXPORT_BYTES + 1)
        else:
            size = Path(file).stat().st_size
            if size > MAX_EXPORT_BYTES:
                raise BadInput(f"{file} is {size:,} bytes, more than the {limit} an export "
                               "may have; export fewer skills per file")
            data = Path(file).read_bytes()
    except FileNotFoundError:
        raise BadInput(f"import file {file} does not exist") from None
    except OSError as exc:
        raise BadInput(f"cannot read {file} ({exc.strerror})") from None
    if len(data) > MAX_EXPORT_BYTES:
        raise BadInput(f"{file} is more than the {limit} an export may have")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BadInput(f"{file} is not UTF-8 text (byte {exc.start}); an export is UTF-8 "
                       "JSON written by `cell skills export`") from None
    try:
        return json.loads(text)
    except RecursionError:
        raise BadInput(f"{file} is nested too deeply to be an export") from None
    except ValueError as exc:
        raise BadInput(f"{file} is not JSON ({str(exc)[:120]})") from None


@skills.command("import")
@click.argument("file", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--overwrite", is_flag=True, help="Replace skills that already exist.")
@data_command
def import_command(home: str | None, as_json: bool, file: str, overwrite: bool) -> None:
    """Add the skills of an export file (all or none; existing names need --overwrite)."""
    pairs = skills_from_export(_read_export(file), file)
    fresh = []
    demos = {}
    for skill, demo in pairs:
        origin = None if skill.provenance is None else skill.provenance.to_dict()
        prov = Provenance.now("import", robot=skill.provenance.robot if skill.provenance
                              else "", cell_state=skill.provenance.cell_state
                              if skill.provenance else None, origin=origin)
        fresh.append(Skill(skill.name, skill.kind, skill.payload, prov, skill.description))
        if isinstance(demo, dict):
            demos[skill.name] = demo
    stored = open_store(home).put_many(fresh, overwrite=overwrite, demonstrations=demos)
    emit({"imported": [_summary(s) for s in stored]}, as_json, lambda: note(
        f"imported {len(stored)} skill(s): " + ", ".join(
            f"{s.name} (version {s.version})" for s in stored)))


@skills.group("store")
def store_group() -> None:
    """Check or repair the store files."""


def _some(paths: list[Path], root: Path, n: int = 3) -> str:
    """The first ``n`` paths relative to the store folder, and how many more."""
    names = [str(p.relative_to(root)) if p.is_relative_to(root) else str(p) for p in paths]
    more = f" and {len(names) - n} more" if len(names) > n else ""
    return ", ".join(names[:n]) + more


@store_group.command("check")
@data_command
def store_check_command(home: str | None, as_json: bool) -> None:
    """Report damaged or inconsistent store files and blobs (exit 1 when there are any)."""
    store = open_store(home)
    problems = store.check()
    data = {"store": str(store.path),
            "problems": [{"file": str(p.path), "problem": p.message} for p in problems]}
    if problems:
        if as_json:
            emit(data, as_json, lambda: None)
        more = f" ({len(problems) - 1} more: `cell skills store check --json` lists them)" \
            if len(problems) > 1 else ""
        raise CommandError(f"{problems[0].message}{more}", as_json=as_json)
    emit(data, as_json, lambda: note(
        f"store {store.path}: every file is intact (parses, has the expected layout, agrees "
        "with the others; every blob matches its hash)"))


@store_group.command("recover")
@data_command
def store_recover_command(home: str | None, as_json: bool) -> None:
    """Rebuild damaged store files from everything that survives (shards, history, trash,
    backups, blobs); damaged copies are kept as <file>.corrupt-<n>. Exit 1 when something
    survives nowhere."""
    store = open_store(home)
    done = store.recover()
    root = store.path.absolute()
    data = {"store": str(store.path), "repaired": [str(p) for p in done.repaired],
            "updated": [str(p) for p in done.updated],
            "set_aside": [str(p) for p in done.set_aside], "lost": done.lost}
    rebuilt = (f"rebuilt {len(done.repaired)} damaged file(s) ({_some(done.repaired, root)})"
               if done.repaired else f"set aside {len(done.set_aside)} damaged file(s)"
               if done.set_aside else "no damaged file")
    if done.lost:
        more = f" ({len(done.lost) - 1} more in --json)" if len(done.lost) > 1 else ""
        if as_json:
            emit(data, as_json, lambda: None)
        raise CommandError(f"store {store.path}: {rebuilt}, but {done.lost[0]}{more}",
                           as_json=as_json)
    updated = f"; brought {len(done.updated)} file(s) up to date" if done.updated else ""
    emit(data, as_json, lambda: note(
        f"store {store.path}: nothing to recover: every file is intact{updated}"
        if not done.repaired else
        f"store {store.path}: {rebuilt} from what survives; nothing lost{updated}"))
