"""Values in behaviour files: ``$param`` / ``$userdata`` references and typed parameters.

A ``file`` parameter's value (its default, a ``--param``, or an argument of an including
state) that is a relative path means a path relative to the folder of the behaviour file the
value is written for: :func:`resolve_file_param` is the one rule, used by the validator and the
executor alike, so a workspace's ``behaviours/`` folder can be moved or copied with its files.
Absolute paths (and ``~``) are kept as they are.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from engine.errors import BadInput, excerpt

from .schema import REF_RE, Behaviour, ParamSpec, Ref


def ref_or_value(value: Any) -> Any:
    """A :class:`Ref` for ``$param.X`` / ``$userdata.K``; ``$$text`` -> ``$text``; else as is."""
    if isinstance(value, str) and value.startswith("$"):
        if value.startswith("$$"):
            return value[1:]
        m = REF_RE.match(value)
        if m:
            return Ref(m.group(1), m.group(2))  # type: ignore[arg-type]
        return _BadRef(value)
    return value


class _BadRef(str):
    """A ``$...`` string that is not a valid reference (reported by validation)."""


def is_bad_ref(value: Any) -> bool:
    """Whether an argument value is a malformed ``$`` reference."""
    return isinstance(value, _BadRef)


def param_value_problem(spec: ParamSpec, value: Any) -> str:
    """Why ``value`` is not acceptable for parameter ``spec`` ("" when it is)."""
    t = spec.type
    if t == "number":
        if isinstance(value, bool) or not isinstance(value, int | float):
            return f"expected a number, got {excerpt(value)}"
        if spec.min is not None and value < spec.min:
            return f"{excerpt(value)} is below the minimum {spec.min:g}"
        if spec.max is not None and value > spec.max:
            return f"{excerpt(value)} is above the maximum {spec.max:g}"
    elif t == "bool":
        if not isinstance(value, bool):
            return f"expected true or false, got {excerpt(value)}"
    elif t == "enum":
        if value not in spec.choices:
            return f"{excerpt(value)} is not one of {list(spec.choices)}"
    elif not isinstance(value, str):
        return f"expected text, got {excerpt(value)}"
    return ""


def param_fix(spec: ParamSpec) -> str:
    """How to write a valid value of ``spec``."""
    if spec.type == "enum":
        return f"use one of {list(spec.choices)}"
    if spec.type == "number":
        lo = "" if spec.min is None else f" >= {spec.min:g}"
        hi = "" if spec.max is None else f" <= {spec.max:g}"
        return f"write a number{lo}{hi}".replace(f"{lo} <=", f"{lo} and <=")
    if spec.type == "bool":
        return "write true or false"
    return "write text (quote it if it looks like a number)"


def coerce_param(spec: ParamSpec, raw: str) -> Any:
    """Value of a ``--param NAME=TEXT`` given on the command line (typed by the parameter)."""
    value: Any = raw
    if spec.type == "number":
        try:
            value = float(raw)
        except ValueError:
            raise BadInput(f"--param {spec.name}={excerpt(raw, quote=False)}: expected a "
                           "number") from None
        if value.is_integer() and "." not in raw and "e" not in raw.lower():
            value = int(value)
    elif spec.type == "bool":
        table = {"true": True, "yes": True, "1": True, "on": True,
                 "false": False, "no": False, "0": False, "off": False}
        if raw.lower() not in table:
            raise BadInput(f"--param {spec.name}={excerpt(raw, quote=False)}: expected true "
                           "or false")
        value = table[raw.lower()]
    msg = param_value_problem(spec, value)
    if msg:
        raise BadInput(f"--param {spec.name}={excerpt(raw, quote=False)}: {msg}; {param_fix(spec)}")
    return value


def resolve_file_param(value: str | os.PathLike[str], behaviour_file: str | os.PathLike[str]
                       ) -> Path:
    """Absolute path of a ``file`` parameter value.

    Parameters
    ----------
    value : str or path
        As written (default, ``--param`` or state argument); ``~`` is expanded.
    behaviour_file : str or path
        The behaviour file the value belongs to: a relative ``value`` is taken from its folder.

    Returns
    -------
    Path
        ``value`` when absolute, else ``<folder of behaviour_file>/value`` (made absolute, not
        normalised: symbolic links are kept).
    """
    p = Path(value).expanduser()
    if p.is_absolute():
        return p
    return Path(behaviour_file).parent.absolute() / p


def resolve_file_params(behaviour: Behaviour, values: Mapping[str, Any],
                        behaviour_file: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """``values`` with every non-empty text value of a ``file`` parameter of ``behaviour``
    replaced by its absolute path (:func:`resolve_file_param`, as ``str``).

    ``behaviour_file`` is the file the values are written in (default ``behaviour.path``; an
    including behaviour's file for the literal arguments of its state). Other values, unknown
    names and absolute paths pass through unchanged, so resolving twice changes nothing.
    """
    base = behaviour.path if behaviour_file is None else behaviour_file
    out = dict(values)
    for name, value in values.items():
        spec = behaviour.parameters.get(name)
        if spec is not None and spec.type == "file" and isinstance(value, str) and value:
            out[name] = str(resolve_file_param(value, base))
    return out
