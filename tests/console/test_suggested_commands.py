"""Every ``cell ...`` command a message suggests names one that works (issue 13).

Seen: "recompute the plan from the current layout (cell layout plan)", where ``cell layout
plan`` needs a problem and a solution file and cannot start from the current plates. This test
reads every string literal of ``engine/``, ``sim/``, ``console/`` and ``skills/`` (f-strings with
their interpolated values as ``<value>``), takes each command written in backticks, quotes or
parentheses (``"`cell layout accept JOB`"``, ``"(cell server stop)"``) and checks it against the
real click group of :mod:`console.cli`: the command path exists, click's parser accepts every
option, the positional arguments fit (every required one is written -- a placeholder in
capitals or ``<angle>`` stands for a value, ``...`` for arguments left out -- and no more), and
literal values convert. Docstrings are for developers and are skipped, except those of click
commands (they are the ``--help`` text). ``cell init --force`` (it overwrites the operator's
cell.yaml) is never suggested.
"""

from __future__ import annotations

import ast
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from console.cli import cell
from engine.behaviours.library import STATE_TYPES

ROOT = Path(__file__).resolve().parents[2]
SOURCE_PACKAGES = ("engine", "sim", "console", "skills")

#: Phrases in parentheses or quotes that start with "cell" but are prose, not commands.
NOT_COMMANDS = ("cell seconds", "cell time", "cell busy")

#: A token that stands for a value: JOB, FILE, N, RUN_ID, FILE..., <run>, <value>.
_PLACEHOLDER = re.compile(r"^(?:[A-Z][A-Z0-9_]*(?:\.\.\.)?|<[^<>]+>)$")
#: Where a command ends inside its delimiters: a shell redirect, a pipe, or the prose after it.
_COMMAND_END = re.compile(r"\s(?:>|\||&&|;)\s|[,;]\s")
_SPANS = (re.compile(r"(`+)(cell(?:\s[^`]*)?)\1"),
          re.compile(r"'(cell\s[^']*)'"),
          re.compile(r"\((cell\s[^()`']*)\)"))


def _cli() -> click.Group:
    """The real ``cell`` group."""
    return cell


def problem_of(command: str, cli: click.Group | None = None) -> str | None:
    """Why ``command`` (``"cell layout accept JOB"``) does not work, or None when it does.

    The path is resolved through the groups' ``get_command`` (commands load lazily); the rest
    goes through the command's own click parser (``make_parser``), which knows its options and
    arguments.
    Literal values are converted by their parameter's type; placeholders are not.
    """
    group = _cli() if cli is None else cli
    try:
        tokens = shlex.split(command)
    except ValueError:
        tokens = command.split()
    elided = "..." in tokens
    tokens = [t for t in tokens if t != "..."]
    if not tokens or tokens[0] != "cell":
        return "does not start with `cell`"
    cmd: click.Command = group
    ctx = click.Context(group, info_name="cell", **group.context_settings)
    path = ["cell"]
    rest = tokens[1:]
    while isinstance(cmd, click.Group) and rest and not rest[0].startswith("-"):
        sub = cmd.get_command(ctx, rest[0])
        if sub is None:
            return (f"`{' '.join(path)}` has no command {rest[0]!r} "
                    f"(it has {', '.join(cmd.list_commands(ctx))})")
        cmd = sub
        path.append(rest.pop(0))
        ctx = click.Context(cmd, info_name=path[-1], parent=ctx, **cmd.context_settings)
    name = " ".join(path)
    if isinstance(cmd, click.Group) and not cmd.invoke_without_command and not rest \
            and not elided:
        return (f"`{name}` is a group, not a command (name one of "
                f"{', '.join(cmd.list_commands(ctx))})")
    try:
        raw, extra, _ = cmd.make_parser(ctx).parse_args(list(rest))
    except click.UsageError as exc:
        return f"`{name}`: {exc.format_message()}"
    if extra:
        return f"too many arguments ({' '.join(map(str, extra))}) for `{name}`"
    if any(t in cmd.get_help_option_names(ctx) for t in rest):
        return None
    missing: list[str] = []
    for param in cmd.params:
        value = raw.get(param.name)
        if not (isinstance(value, (str, tuple, bool)) and value != ()):
            if isinstance(param, click.Argument) and param.required and not elided:
                missing.append(param.human_readable_name)
            continue
        values = value if isinstance(value, tuple) else (value,)
        if any(isinstance(v, str) and _PLACEHOLDER.match(v) for v in values):
            continue
        try:
            param.type_cast_value(ctx, value)
        except click.BadParameter as exc:
            return f"`{name}` {param.get_error_hint(ctx)}: {exc.format_message()}"
    return f"`{name}` needs {' '.join(missing)}" if missing else None


def commands_in(text: str) -> list[str]:
    """The ``cell ...`` commands written in ``text`` (in backticks, quotes or parentheses)."""
    found: list[tuple[int, str]] = []
    taken: list[tuple[int, int]] = []
    for pattern in _SPANS:
        for match in pattern.finditer(text):
            start, end = match.span()
            if any(a <= start < b for a, b in taken):
                continue
            taken.append((start, end))
            body = " ".join(match.group(match.lastindex or 1).split())
            body = _COMMAND_END.split(body, maxsplit=1)[0].strip()
            if not body.startswith(NOT_COMMANDS):
                found.append((start, body))
    return [body for _, body in sorted(found)]


@dataclass(frozen=True)
class Suggestion:
    """One command written in the source."""

    file: str
    line: int
    command: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: `{self.command}`"


def _docstrings(tree: ast.AST) -> set[int]:
    """ids of the docstring nodes in ``tree`` other than those of click commands (help)."""
    skipped: set[int] = set()
    for node in ast.walk(tree):
        if not isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef,
                                 ast.AsyncFunctionDef)):
            continue
        body = node.body
        if not (body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            continue
        if isinstance(node, ast.FunctionDef) and any(_is_click_command(d)
                                                     for d in node.decorator_list):
            continue
        skipped.add(id(body[0].value))
    return skipped


def _is_click_command(decorator: ast.expr) -> bool:
    func = decorator.func if isinstance(decorator, ast.Call) else decorator
    name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
    return name in ("command", "group")


def _text_of(node: ast.JoinedStr) -> str:
    parts: list[str] = []
    for value in node.values:
        if isinstance(value, ast.Constant):
            parts.append(str(value.value))
        else:
            parts.append("<value>")
    return "".join(parts)


def _line_of(lines: list[str], node: ast.expr, command: str) -> int:
    """The source line of ``command`` in the (possibly multi-line) literal ``node``."""
    words = command.split()
    needle = " ".join(words[:2])
    end = node.end_lineno or node.lineno
    for number in range(node.lineno, end + 1):
        if needle in lines[number - 1]:
            return number
    for number in range(node.lineno, end + 1):
        if words[-1] in lines[number - 1]:
            return number
    return node.lineno


def suggestions(root: Path = ROOT) -> list[Suggestion]:
    """Every ``cell ...`` command in a string literal of :data:`SOURCE_PACKAGES` and in their
    YAML files (the example behaviours ``cell init`` copies to the operator)."""
    found: list[Suggestion] = []
    for package in SOURCE_PACKAGES:
        for file in sorted((root / package).rglob("*.py")):
            source = file.read_text(encoding="utf-8")
            tree = ast.parse(source, filename=str(file))
            lines = source.splitlines()
            skipped = _docstrings(tree)
            inner = {id(v) for n in ast.walk(tree) if isinstance(n, ast.JoinedStr)
                     for v in ast.walk(n) if v is not n}
            for node in ast.walk(tree):
                if id(node) in skipped or id(node) in inner:
                    continue
                if isinstance(node, ast.JoinedStr):
                    text = _text_of(node)
                elif isinstance(node, ast.Constant) and isinstance(node.value, str):
                    text = node.value
                else:
                    continue
                rel = file.relative_to(root).as_posix()
                found.extend(Suggestion(rel, _line_of(lines, node, c), c)
                             for c in commands_in(text))
        for file in sorted((root / package).rglob("*.yaml")):     # e.g. the example behaviours
            rel = file.relative_to(root).as_posix()
            for number, line in enumerate(file.read_text(encoding="utf-8").splitlines(), 1):
                found.extend(Suggestion(rel, number, c) for c in commands_in(line))
    return sorted(found, key=lambda s: (s.file, s.line, s.command))


@pytest.fixture(scope="module")
def suggested() -> list[Suggestion]:
    return suggestions()


@pytest.mark.parametrize("command", [
    "cell layout accept JOB",
    "cell jobs watch <id>",
    "cell skills undelete <value>",
    "cell run NAME --repeat N",
    "cell run headlight_x07 --autonomy full",
    "cell layout plan ... --json",
    "cell skills fit ...",
    "cell sim ...",
    "cell server stop",
    "cell --help",
    "cell check -h",
    "cell recover --dry-run",
    "cell recover --yes",
])
def test_a_working_command_passes(command: str) -> None:
    assert problem_of(command) is None


@pytest.mark.parametrize(("command", "why"), [
    ("cell layout plan", "needs PROBLEM SOLUTION"),
    ("cell layout plan X82", "needs SOLUTION"),
    ("cell nosuch", "no command 'nosuch'"),
    ("cell jobs ls --bogus", "No such option"),
    ("cell jobs show A B", "too many arguments"),
    ("cell jobs watch JOB --interval", "requires an argument"),
    ("cell run x82 --autonomy sometimes", "sometimes"),
    ("cell sim", "is a group"),
    ("cell recover --force", "No such option"),
])
def test_a_broken_command_is_refused_with_its_reason(command: str, why: str) -> None:
    problem = problem_of(command)
    assert problem is not None and why in problem, problem


def test_the_commands_are_found_in_backticks_quotes_and_parentheses() -> None:
    text = ("recompute the plan (cell layout plan); move the rail first (cell sim rail --to X), "
            "run 'cell init --home <value>' first, `cell layout plan ... --json > FILE` "
            "(`cell layout accept JOB` for a job's layout), rate (cell seconds per second)")
    assert commands_in(text) == ["cell layout plan", "cell sim rail --to X",
                                 "cell init --home <value>", "cell layout plan ... --json",
                                 "cell layout accept JOB"]


def test_the_source_suggests_commands(suggested: list[Suggestion]) -> None:
    commands = {s.command for s in suggested}
    assert len(suggested) > 30
    assert {"cell jobs ls", "cell server stop", "cell skills store recover"} <= commands
    assert any(s.file.startswith("console/") for s in suggested)
    assert any(s.file.startswith("sim/") for s in suggested)
    assert any(s.file.endswith(".yaml") for s in suggested)


def _broken(suggested: list[Suggestion]) -> list[str]:
    return [f"{s}: {problem}" for s in suggested if (problem := problem_of(s.command))]


def test_every_suggested_command_works(suggested: list[Suggestion]) -> None:
    bad = _broken(suggested)
    assert not bad, "commands suggested that do not work:\n" + "\n".join(bad)


def test_cell_init_force_is_never_suggested(suggested: list[Suggestion]) -> None:
    """``cell init --force`` overwrites the operator's cell.yaml; a cell in a bad state is
    brought back with ``cell recover``."""
    forced = [str(s) for s in suggested
              if s.command.split()[:2] == ["cell", "init"] and "--force" in s.command.split()]
    assert not forced, "suggests overwriting cell.yaml:\n" + "\n".join(forced)


def test_cell_check_help_lists_every_state_type() -> None:
    """The parser's hints for a state without a type say "see `cell check --help`"."""
    result = CliRunner().invoke(cell, ["check", "--help"], terminal_width=80)
    assert result.exit_code == 0
    listed = result.stdout.split("STATE_TYPE:", 1)[1]
    names = {n.strip(" ,\n") for n in listed.split()}
    assert names >= set(STATE_TYPES), sorted(set(STATE_TYPES) - names)
    assert max(map(len, result.stdout.splitlines()[-5:])) <= 80
