"""Reading layout input files safely, and the limits every layout input is held to.

Every layout file (problem YAML, solution JSON, mesh STL/OBJ) is read through
:func:`read_capped`: its size is refused before reading when ``stat`` knows it, and a special
file (``/dev/zero``, a pipe) is read with a byte cap. A problem file is parsed by
:func:`yaml_from_text`, which refuses duplicate keys, YAML aliases that expand beyond
:data:`MAX_NODES` values ("billion laughs"), nesting deeper than :data:`MAX_DEPTH` and tags that
are not plain values. Each refusal is a :class:`~sim.layout.errors.ProblemError` of one line.

Limits (:class:`LayoutLimits`; each one can be raised through its environment variable):

========================  ===============================  ==========
limit                     variable                          default
========================  ===============================  ==========
file size                 ``CELL_LAYOUT_MAX_BYTES``          16 MiB
starts K                  ``CELL_LAYOUT_MAX_STARTS``         1000
workpieces M              ``CELL_LAYOUT_MAX_WORKPIECES``     200
hexapods N                ``CELL_LAYOUT_MAX_HEXAPODS``       24
IPOPT iterations          ``CELL_LAYOUT_MAX_ITERATIONS``     100000
time limit (s)            ``CELL_LAYOUT_MAX_TIME_LIMIT``     86400
========================  ===============================  ==========

Physical ranges (fixed; a robot cell is a few metres across): positions, lengths and sizes
within :data:`MAX_LENGTH` m, angles within :data:`MAX_ANGLE` rad. Numbers beyond them are bad
input before they reach CasADi, IPOPT or FCL (FCL crashes on coordinates of 1e200).
"""

from __future__ import annotations

import json
import os
import re
import stat
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from .errors import ProblemError

#: Largest absolute position, length or size of any layout input (m).
MAX_LENGTH = 100.0
#: Largest absolute angle of any layout input (rad).
MAX_ANGLE = 100.0
#: Most values of a problem file after its aliases are expanded.
MAX_NODES = 1_000_000
#: Deepest nesting of a problem or solution file.
MAX_DEPTH = 64

#: libyaml's composer when PyYAML was built with it (same nodes, faster).
_LOADER: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
#: A number in exponent form that YAML 1.1 reads as text (``3e-5``, ``1.5e3``: it wants a dot
#: and a signed exponent); YAML 1.2, JSON and an operator read a number.
EXPONENT_NUMBER = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)[eE][-+]?[0-9]+")
_PLAIN_TAGS = frozenset({"tag:yaml.org,2002:str", "tag:yaml.org,2002:int",
                         "tag:yaml.org,2002:float", "tag:yaml.org,2002:bool",
                         "tag:yaml.org,2002:null"})


@dataclass(frozen=True)
class LayoutLimits:
    """Sizes a layout input may have (see the module docstring for the variables).

    Attributes
    ----------
    max_bytes : int
        Largest problem, solution or mesh file (bytes).
    max_starts : int
        Most starts K of one solve.
    max_workpieces, max_hexapods : int
        Most workpieces M and hexapods N of one problem.
    max_iterations : int
        Largest ``solver.max_iterations``.
    max_time_limit : float
        Largest ``solver.time_limit`` (s).
    """

    max_bytes: int = 16 * 2**20
    max_starts: int = 1000
    max_workpieces: int = 200
    max_hexapods: int = 24
    max_iterations: int = 100_000
    max_time_limit: float = 86_400.0


#: Environment variable of each limit.
LIMIT_VARS = {"max_bytes": "CELL_LAYOUT_MAX_BYTES", "max_starts": "CELL_LAYOUT_MAX_STARTS",
              "max_workpieces": "CELL_LAYOUT_MAX_WORKPIECES",
              "max_hexapods": "CELL_LAYOUT_MAX_HEXAPODS",
              "max_iterations": "CELL_LAYOUT_MAX_ITERATIONS",
              "max_time_limit": "CELL_LAYOUT_MAX_TIME_LIMIT"}


def layout_limits(environ: Mapping[str, str] | None = None) -> LayoutLimits:
    """The limits, raised or lowered by the ``CELL_LAYOUT_MAX_*`` variables of ``environ``.

    Raises
    ------
    ProblemError
        When a variable is not a positive number.
    """
    env = os.environ if environ is None else environ
    values: dict[str, Any] = {}
    for name, var in LIMIT_VARS.items():
        raw = env.get(var, "").strip()
        if not raw:
            continue
        try:
            value = float(raw) if name == "max_time_limit" else int(raw)
        except ValueError:
            value = 0
        if not value > 0 or value != value or value == float("inf"):
            raise ProblemError(f"${var} must be a positive "
                               f"{'number' if name == 'max_time_limit' else 'integer'}, "
                               f"got {raw[:40]!r}")
        values[name] = value
    return LayoutLimits(**values)


def size_text(n_bytes: int) -> str:
    """``16 MiB`` or ``1,234 bytes``."""
    return f"{n_bytes / 2**20:g} MiB" if n_bytes >= 2**20 else f"{n_bytes:,} bytes"


def read_capped(path: str | Path, what: str, max_bytes: int | None = None) -> bytes:
    """The bytes of a file, refused before reading when larger than the limit.

    Parameters
    ----------
    path : str or Path
        The file (symbolic links are followed; a folder is refused).
    what : str
        What the file is, for the messages (``"problem file"``).
    max_bytes : int, optional
        The limit (default :attr:`LayoutLimits.max_bytes` of :func:`layout_limits`).

    Raises
    ------
    ProblemError
        Missing, unreadable, a folder, or larger than the limit (the message names the
        limit and ``$CELL_LAYOUT_MAX_BYTES``).
    """
    p = Path(path)
    limit = layout_limits().max_bytes if max_bytes is None else max_bytes
    raise_it = (f"; raise the limit with ${LIMIT_VARS['max_bytes']} (bytes) if the file is "
                "right")
    try:
        st = p.stat()
        if stat.S_ISDIR(st.st_mode):
            raise ProblemError(f"{p}: expected a {what}, got a folder")
        if stat.S_ISREG(st.st_mode) and st.st_size > limit:
            raise ProblemError(f"{p}: the {what} is {st.st_size:,} bytes, more than the "
                               f"{size_text(limit)} a {what} may have{raise_it}")
        with p.open("rb") as f:
            data = f.read(limit + 1)
    except OSError as exc:
        raise ProblemError(f"{p}: cannot read the {what} "
                           f"({exc.strerror or type(exc).__name__})") from None
    if len(data) > limit:
        raise ProblemError(f"{p}: the {what} is more than the {size_text(limit)} a {what} may "
                           f"have (read stopped there){raise_it}")
    return data


def text_from_bytes(data: bytes, path: str | Path, what: str) -> str:
    """UTF-8 text of a file's bytes (a leading byte-order mark is dropped).

    Raises
    ------
    ProblemError
        When the bytes are not UTF-8 (the message gives the offset).
    """
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ProblemError(f"{path}: the {what} is not UTF-8 text (byte {exc.start}); save it "
                           "as UTF-8") from None


class _Plain:
    """Node-to-value conversion that counts every value it produces (aliases included)."""

    def __init__(self, where: str) -> None:
        self.where = where
        self.nodes = 0
        self.constructor = yaml.SafeLoader("")

    def value(self, node: yaml.Node, depth: int) -> Any:
        self.nodes += 1
        if self.nodes > MAX_NODES or depth > MAX_DEPTH:
            raise ProblemError(
                f"{self.where}: more than {MAX_NODES:,} values or {MAX_DEPTH} levels once its "
                "YAML aliases are expanded; write the problem without recursive or nested "
                "aliases")
        line = node.start_mark.line + 1
        if isinstance(node, yaml.ScalarNode):
            if node.tag not in _PLAIN_TAGS:
                raise ProblemError(f"{self.where}: line {line}: YAML tag {node.tag!r} is not a "
                                   "plain value; write text, a number, true/false or null")
            if node.tag == "tag:yaml.org,2002:str" and not node.style and \
                    EXPONENT_NUMBER.fullmatch(node.value):
                return float(node.value)              # 3e-5: text to YAML 1.1, a number to 1.2
            try:
                return self.constructor.construct_object(node, deep=True)
            except (yaml.YAMLError, ValueError, OverflowError) as exc:
                raise ProblemError(f"{self.where}: line {line}: unreadable value "
                                   f"({str(exc).splitlines()[0][:80]})") from None
        if isinstance(node, yaml.SequenceNode):
            if node.tag != "tag:yaml.org,2002:seq":
                raise ProblemError(f"{self.where}: line {line}: YAML tag {node.tag!r} is not a "
                                   "plain list")
            return [self.value(n, depth + 1) for n in node.value]
        if isinstance(node, yaml.MappingNode):
            if node.tag != "tag:yaml.org,2002:map":
                raise ProblemError(f"{self.where}: line {line}: YAML tag {node.tag!r} is not a "
                                   "plain mapping")
            out: dict[Any, Any] = {}
            for k, v in node.value:
                if not isinstance(k, yaml.ScalarNode) or k.tag == "tag:yaml.org,2002:merge":
                    raise ProblemError(f"{self.where}: line {k.start_mark.line + 1}: expected "
                                       "a plain key (no lists, mappings or '<<' merges as keys)")
                key = self.value(k, depth + 1)
                if key in out:
                    raise ProblemError(f"{self.where}: line {k.start_mark.line + 1}: duplicate "
                                       f"key {str(key)[:40]!r}; each key may appear once")
                out[key] = self.value(v, depth + 1)
            return out
        raise ProblemError(f"{self.where}: line {line}: unsupported YAML node")


def _first_line(message: object) -> str:
    return str(message).strip().splitlines()[0][:200] if str(message).strip() else "?"


def yaml_from_text(text: str, where: str) -> Any:
    """The plain value (dict, list, str, int, float, bool, None) of one YAML document.

    Raises
    ------
    ProblemError
        Not YAML (with the line), several documents, duplicate keys, non-plain tags, or more
        than :data:`MAX_NODES` values / :data:`MAX_DEPTH` levels after alias expansion.
    """
    try:
        node = yaml.compose(text, Loader=_LOADER)
    except yaml.composer.ComposerError as exc:
        raise ProblemError(f"{where}: expected one YAML document, got several "
                           f"({_first_line(getattr(exc, 'problem', None) or exc)})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise ProblemError(f"{where}: not valid YAML{at}: "
                           f"{_first_line(getattr(exc, 'problem', None) or exc)}") from None
    except RecursionError:
        raise ProblemError(f"{where}: nested more than {MAX_DEPTH} levels") from None
    if node is None:
        return None
    try:
        return _Plain(where).value(node, 0)
    except RecursionError:
        raise ProblemError(f"{where}: nested more than {MAX_DEPTH} levels") from None


def read_yaml(path: str | Path, what: str = "problem file") -> Any:
    """:func:`yaml_from_text` of :func:`read_capped` of a UTF-8 file."""
    data = read_capped(path, what)
    return yaml_from_text(text_from_bytes(data, path, what), str(path))


def read_json(path: str | Path, what: str = "solution file") -> Any:
    """The JSON value of a UTF-8 file read through :func:`read_capped`.

    Raises
    ------
    ProblemError
        Unreadable, too large, not UTF-8, not JSON (with the line) or nested too deeply.
    """
    text = text_from_bytes(read_capped(path, what), path, what)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ProblemError(f"{path}: not valid JSON at line {exc.lineno}: {exc.msg}") from None
    except RecursionError:
        raise ProblemError(f"{path}: the {what} is nested too deeply to be JSON we "
                           "wrote") from None
    except ValueError as exc:   # e.g. an integer of thousands of digits
        raise ProblemError(f"{path}: unreadable JSON ({str(exc)[:80]})") from None
