"""Helpers shared by the ``cell`` command groups: options, output and the error policy.

* ``--json``: one JSON document on stdout (with ``"schema_version"``); errors as JSON on stderr
  ``{"error": "...", "kind": "conflict", "exit_code": 4}``.
* ``--home DIR``: the cell workspace (> ``$CELL_HOME`` > ``~/.local/share/adaptive-cell``).
* Errors become one line on stderr and an exit code: 0 ok, 1 error, 2 bad input or usage,
  3 not found, 4 conflict, 5 store busy. No tracebacks for expected errors.
"""

from __future__ import annotations

import functools
import json
import os
import shlex
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar, cast

import click

from engine.errors import BadInput, EngineError, NotFound
from engine.store import SkillStore
from engine.workspace import ENV_VAR, Workspace, open_workspace
from skills.errors import SkillsError

from ._workspace_use import needs_existing_workspace

#: Version of every ``--json`` document's layout.
SCHEMA_VERSION = 1
#: Exit code of each error kind (mirrors ``console.cli.EXIT_CODES``).
EXIT_CODES = {"ok": 0, "error": 1, "bad_input": 2, "not_found": 3, "conflict": 4, "busy": 5}

#: Environment variable with the store lock timeout in seconds.
LOCK_TIMEOUT_VAR = "CELL_LOCK_TIMEOUT"

F = TypeVar("F", bound=Callable[..., Any])


class CommandError(click.ClickException):
    """An expected failure: printed as one line (or JSON) on stderr with its exit code."""

    def __init__(self, message: str, *, kind: str = "error", as_json: bool = False) -> None:
        super().__init__(message)
        self.kind = kind
        self.exit_code = EXIT_CODES.get(kind, 1)  # type: ignore[misc]
        self.as_json = as_json

    def show(self, file: Any = None) -> None:
        show_error(self.message, self.kind, self.exit_code, self.as_json)


#: Longest error message printed for a person [characters]; the rest is summarised.
MAX_ERROR_CHARS = 600


def capped(message: str, limit: int = MAX_ERROR_CHARS) -> str:
    """``message`` as it is when it has at most ``limit`` characters; a longer one (a list of
    thousands of pauses) is cut there and ends in how much was left out (``--json`` has it
    whole)."""
    if len(message) <= limit:
        return message
    return (f"{message[:limit].rstrip()} ... ({len(message) - limit:,} more characters; "
            "--json has all)")


def show_error(message: str, kind: str, exit_code: int, as_json: bool) -> None:
    """Print an error on stderr: ``error: message`` or a JSON object."""
    if as_json:
        click.echo(json.dumps({"error": message, "kind": kind, "exit_code": exit_code}),
                   err=True)
    else:
        click.echo(f"error: {capped(message)}", err=True)


def error_from_exception(exc: BaseException, as_json: bool) -> CommandError:
    """The :class:`CommandError` for an engine or skills error."""
    if isinstance(exc, EngineError):
        return CommandError(str(exc), kind=exc.kind, as_json=as_json)
    if isinstance(exc, SkillsError):
        return CommandError(str(exc), kind="bad_input", as_json=as_json)
    return CommandError(str(exc), as_json=as_json)


def handle_errors(fn: F) -> F:
    """Turn :class:`EngineError` / :class:`SkillsError` / ``OSError`` into :class:`CommandError`
    (the ``as_json`` keyword of the command selects the format)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        as_json = bool(kwargs.get("as_json", False))
        try:
            return fn(*args, **kwargs)
        except (EngineError, SkillsError) as exc:
            raise error_from_exception(exc, as_json) from None
        except OSError as exc:
            where = f" ({exc.filename})" if exc.filename else ""
            raise CommandError(f"{exc.strerror or exc}{where}", as_json=as_json) from None

    return cast(F, wrapper)


def home_option(fn: F) -> F:
    """``--home DIR`` option (keyword ``home``)."""
    return click.option("--home", type=click.Path(file_okay=False), default=None,
                        help="Cell workspace folder (default: $CELL_HOME or "
                             "~/.local/share/adaptive-cell).")(fn)


def json_option(fn: F) -> F:
    """``--json`` flag (keyword ``as_json``)."""
    return click.option("--json", "as_json", is_flag=True,
                        help="Print one JSON document on stdout.")(fn)


def data_command(fn: F) -> F:
    """``--home`` + ``--json`` + the error policy, for commands that use the store."""
    return home_option(json_option(handle_errors(fn)))


def workspace(home: str | None) -> Workspace:
    """The resolved workspace, created on first use -- except that a command that needs an
    existing one (:data:`console.commands._workspace_use.WORKSPACE_USE`) given a ``--home`` or
    ``$CELL_HOME`` that does not exist raises :class:`NotFound` (exit 3).

    Every command opens its workspace here (:func:`open_store` too), so the table decides it
    for all of them.
    """
    chosen = home or os.environ.get(ENV_VAR)
    if chosen and needs_existing_workspace():
        ws = open_workspace(home, create=False)
        if not ws.root.is_dir():
            where = "--home" if home else f"${ENV_VAR}"
            raise NotFound(f"cell workspace {ws.root} ({where}) does not exist; create it with "
                           f"`cell init --home {shlex.quote(str(ws.root))}`, or check the path")
        return ws
    return open_workspace(home)


#: Image formats the figures are written in (by the file's suffix).
FIGURE_SUFFIXES: tuple[str, ...] = (".png", ".svg", ".pdf")


def check_output(path: str | None, option: str = "--out",
                 suffixes: tuple[str, ...] | None = None) -> None:
    """Refuse an output file before any work (BadInput, one line): its folder must exist and
    be writable, and with ``suffixes`` its name must end in one of them."""
    if path is None:
        return
    p = Path(path).expanduser()
    if suffixes is not None and p.suffix.lower() not in suffixes:
        raise BadInput(f"{option} {path}: expected a file ending in {' or '.join(suffixes)} "
                       f"(the format is taken from it)")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise BadInput(f"{option} {path}: folder {folder} does not exist; create it first")
    if not os.access(folder, os.W_OK):
        raise BadInput(f"{option} {path}: folder {folder} is not writable")
    if p.is_dir():
        raise BadInput(f"{option} {path} is a folder; give a file name")


def open_store(home: str | None) -> SkillStore:
    """The skill store of the workspace; ``$CELL_LOCK_TIMEOUT`` (seconds, default 10) bounds
    the wait for another process's write before exit code 5."""
    raw = os.environ.get(LOCK_TIMEOUT_VAR, "")
    try:
        timeout = float(raw) if raw else 10.0
    except ValueError:
        raise BadInput(f"${LOCK_TIMEOUT_VAR} must be a number of seconds, got {raw!r}") from None
    return SkillStore(workspace(home).store_dir, lock_timeout=timeout)


def emit(data: dict[str, Any], as_json: bool, human: Callable[[], None]) -> None:
    """Print ``data`` as JSON (with ``schema_version``) or call ``human`` to print text."""
    if as_json:
        click.echo(json.dumps({"schema_version": SCHEMA_VERSION, **data},
                              ensure_ascii=False))
    else:
        human()


def or_dash(value: Any, spec: str) -> str:
    """``value`` formatted with ``spec``, or ``-`` when it is None (a missing figure)."""
    return "-" if value is None else format(value, spec)


def print_table(columns: Sequence[str], rows: Sequence[Sequence[str]], *, keys: int = 1,
                title: str = "") -> None:
    """A table on stdout, sized for the terminal: the first ``keys`` columns (names, ids) are
    never cut or wrapped, the other columns wrap (:func:`console.commands._table.table_lines`).
    """
    from ._table import table_lines, terminal_width

    if title:
        click.echo(title)
    click.echo("\n".join(table_lines(columns, rows, keys=keys, width=terminal_width())))


def note(message: str) -> None:
    """A diagnostic line on stderr."""
    click.echo(message, err=True)
