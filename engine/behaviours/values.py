"""Values in behaviour files: ``$param`` / ``$userdata`` references and typed parameters."""

from __future__ import annotations

from typing import Any

from engine.errors import BadInput

from .schema import REF_RE, ParamSpec, Ref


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
            return f"expected a number, got {value!r}"
        if spec.min is not None and value < spec.min:
            return f"{value!r} is below the minimum {spec.min:g}"
        if spec.max is not None and value > spec.max:
            return f"{value!r} is above the maximum {spec.max:g}"
    elif t == "bool":
        if not isinstance(value, bool):
            return f"expected true or false, got {value!r}"
    elif t == "enum":
        if value not in spec.choices:
            return f"{value!r} is not one of {list(spec.choices)}"
    elif not isinstance(value, str):
        return f"expected text, got {value!r}"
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
            raise BadInput(f"--param {spec.name}={raw}: expected a number") from None
        if value.is_integer() and "." not in raw and "e" not in raw.lower():
            value = int(value)
    elif spec.type == "bool":
        table = {"true": True, "yes": True, "1": True, "on": True,
                 "false": False, "no": False, "0": False, "off": False}
        if raw.lower() not in table:
            raise BadInput(f"--param {spec.name}={raw}: expected true or false")
        value = table[raw.lower()]
    msg = param_value_problem(spec, value)
    if msg:
        raise BadInput(f"--param {spec.name}={raw}: {msg}; {param_fix(spec)}")
    return value
