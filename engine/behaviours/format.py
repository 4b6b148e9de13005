"""Read behaviour files (format in :mod:`engine.behaviours.schema`) with line numbers.

The file is composed into YAML nodes (which keep their marks), then converted by hand, so every
problem names ``file:line`` and the fix. Parsing collects every structural problem it can and
raises one :class:`~engine.behaviours.schema.BehaviourError`; it never lets a YAML or Python
exception escape for any input text.

>>> tree = load_tree(ws.behaviours_dir / "headlight_x07.yaml")        # doctest: +SKIP
>>> tree.states["approach"].transitions                                  # doctest: +SKIP
{'done': 'pick', 'failed': 'failed'}
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

from ..errors import excerpt
from ._parser import _LOADER, Abort, Parser
from .schema import (
    NAME_RE,
    SUB_BEHAVIOUR,
    Behaviour,
    BehaviourError,
    BehaviourNotFound,
    Problem,
    Where,
)
from .values import coerce_param, is_bad_ref, param_fix, param_value_problem, ref_or_value

__all__ = ["MAX_FILE_BYTES", "coerce_param", "find_behaviour", "is_bad_ref", "load_tree",
           "param_fix", "param_value_problem", "parse_behaviour", "read_behaviour",
           "ref_or_value"]

#: Largest behaviour file read [bytes].
MAX_FILE_BYTES = 2_000_000


def parse_behaviour(text: str, path: str | os.PathLike[str] = "<text>") -> Behaviour:
    """Parse one behaviour document (no sub-behaviours resolved).

    Raises
    ------
    BehaviourError
        Listing every structural problem with file, line and fix.
    """
    p = Path(path)
    parser = Parser(p)
    try:
        nodes = list(yaml.compose_all(text, Loader=_LOADER))
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else 1
        what = exc.problem or exc.context or "not valid YAML"
        raise BehaviourError([Problem(Where(p, line), f"not valid YAML: {what}",
                                      "fix the YAML syntax (indentation, ':' after keys, "
                                      "closing brackets and quotes)")]) from None
    except (yaml.YAMLError, ValueError, RecursionError) as exc:
        raise BehaviourError([Problem(Where(p, 1), f"not valid YAML: {exc}",
                                      "fix the YAML syntax")]) from None
    nodes = [n for n in nodes if n is not None]
    if len(nodes) != 1:
        msg = "the file is empty" if not nodes else f"the file holds {len(nodes)} documents"
        line = nodes[1].start_mark.line + 1 if len(nodes) > 1 else 1
        raise BehaviourError([Problem(Where(p, line), msg,
                                      "write exactly one behaviour per file")])
    try:
        result = parser.document(nodes[0], _stem_name(p))
    except Abort as exc:
        parser.problems.append(exc.problem)
        result = None
    except RecursionError:
        parser.problem(nodes[0], "the file is nested too deeply", "write plain, shallow values")
        result = None
    if parser.problems or result is None:
        raise BehaviourError(parser.problems or [Problem(Where(p, 1), "unreadable behaviour",
                                                         "see the format in `cell check -h`")])
    return result


def _stem_name(path: Path) -> str:
    stem = path.stem
    return stem if NAME_RE.match(stem) else "behaviour"


def read_behaviour(path: str | os.PathLike[str]) -> Behaviour:
    """Parse the behaviour file at ``path`` (no sub-behaviours resolved)."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise BehaviourError([Problem(Where(p), f"the file is {size} bytes; the limit is "
                                          f"{MAX_FILE_BYTES}", "split it into sub-behaviours")])
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise BehaviourError([Problem(Where(p), "no such behaviour file",
                                      "check the name; `ls` the workspace's behaviours/ "
                                      "folder")]) from None
    except UnicodeDecodeError as exc:
        raise BehaviourError([Problem(Where(p), f"the file is not UTF-8 text ({exc.reason})",
                                      "save it as UTF-8")]) from None
    except OSError as exc:
        raise BehaviourError([Problem(Where(p), f"cannot read the file ({exc.strerror})",
                                      "check the path and its permissions")]) from None
    return parse_behaviour(text, p)


def find_behaviour(name: str, folder: str | os.PathLike[str]) -> Path:
    """File of behaviour ``name``: a path to a file, or ``<folder>/NAME.yaml`` (or ``.yml``)."""
    as_path = Path(name)
    if as_path.suffix in (".yaml", ".yml") and as_path.is_file():
        return as_path
    for ext in (".yaml", ".yml"):
        candidate = Path(folder) / f"{name}{ext}"
        if candidate.is_file():
            return candidate
    known = sorted(p.stem for p in Path(folder).glob("*.y*ml")) if Path(folder).is_dir() else []
    raise BehaviourNotFound([Problem(Where(Path(folder) / f"{name}.yaml"),
                                     f"no behaviour named {excerpt(name)}",
                                     f"use one of {known}" if known else
                                     "write the file, or run `cell init` for the examples")])


def load_tree(path: str | os.PathLike[str], folder: str | os.PathLike[str] | None = None
              ) -> Behaviour:
    """Parse a behaviour and, recursively, every sub-behaviour it includes.

    Sub-behaviour ``NAME`` is ``<folder>/NAME.yaml`` (default: the folder of ``path``); each
    is parsed once and shared in :attr:`Behaviour.subs` of every behaviour that includes it.
    Inclusion cycles are problems.
    """
    root_path = Path(path)
    base = Path(folder) if folder is not None else root_path.parent
    cache: dict[str, Behaviour] = {}
    problems: list[Problem] = []
    root = read_behaviour(root_path)
    cache[root.name] = root

    def visit(b: Behaviour, chain: tuple[str, ...]) -> None:
        for spec in b.states.values():
            if spec.type != SUB_BEHAVIOUR or not spec.behaviour:
                continue
            name = spec.behaviour
            if name in chain:
                problems.append(Problem(spec.at("behaviour"), f"behaviour {excerpt(name)} includes "
                                        f"itself ({' -> '.join((*chain, name))})",
                                        "break the inclusion cycle"))
                continue
            sub = cache.get(name)
            if sub is None:
                try:
                    sub = read_behaviour(find_behaviour(name, base))
                except BehaviourError as exc:
                    first = exc.problems[0]
                    problems.append(Problem(spec.at("behaviour"), f"state {spec.name!r} "
                                            f"includes behaviour {name!r}: {first.message} "
                                            f"({first.where})", first.fix))
                    continue
                cache[name] = sub
                visit(sub, (*chain, name))
            b.subs[name] = sub

    visit(root, (root.name,))
    if problems:
        raise BehaviourError(problems)
    return root
