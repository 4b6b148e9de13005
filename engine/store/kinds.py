"""Skill kinds: the payload schema of each kind and the codec to and from ``skills`` objects.

A payload is plain JSON (objects, lists, text, finite numbers, true/false/null): never pickle.
For the primitive kinds it is exactly ``obj.to_dict()`` of the ``skills`` class, and
:func:`object_from_payload` returns ``Class.from_dict(payload)``, which round-trips exactly.
Every write checks the payload structurally here (required keys, array shapes, finite numbers,
size) and then by building the object once with its class (:func:`payload_classes`), so
whatever the class refuses is refused at write time too.

Payloads by kind (arrays are nested lists of numbers; ``d`` = degrees of freedom):

``joint_pose``
    ``{"q": [d]}`` — a joint configuration [rad or m].
``cartesian_pose``
    ``{"pose": [7]}`` — ``[x, y, z, qw, qx, qy, qz]`` [m], unit quaternion (norm 1 +- 1e-6).
``ptp``
    A point-to-point move with a profile: ``{"space": "joint" | "cartesian", "goal": [...],
    "profile": "trapezoidal" | "minimum_jerk", "v_max": number or [d], "a_max": number or [d]}``
    for trapezoidal moves (joint space only; see ``skills.ptp.trapezoidal_profile``) or
    ``{..., "profile": "minimum_jerk", "duration": number > 0}``. ``goal`` is ``[d]`` in joint
    space and a 7-pose in Cartesian space. Optional ``"start"`` (same shape as ``goal``) records
    where the move was taught from. ``profile`` defaults to ``trapezoidal`` when ``v_max`` is
    given, else ``minimum_jerk``.
``dmp``
    ``skills.dmp.DMP.to_dict()``: ``weights [N][d]``, ``start [d]``, ``goal [d]``,
    ``duration > 0``, ``alpha_z``, ``beta_z``, ``alpha_x`` (> 0), ``scaling``; optional
    ``start_velocity [d]`` (the velocity a roll-out starts with; missing: from rest).
``cartesian_dmp``
    ``skills.cartesian_dmp.CartesianDMP.to_dict()``: ``weights [N][6]``, ``start [7]``,
    ``goal [7]``, ``duration``, gains, ``scaling``.
``aldmp``
    ``skills.aldmp.ALDMP.to_dict()``: ``weights [N][d]``, ``speed_weights [M]``,
    ``length > 0``, ``start``, ``goal``, ``start_tangent [d]``, ``duration``, gains, ``scaling``.
``family``
    ``skills.family.SkillFamily.to_dict()``: ``primitive_kind`` (aldmp | dmp),
    ``queries [n][m]`` (n >= 2), ``primitives`` (n payloads of that kind), ``demos`` (null or
    n objects ``{"t": [K], "y": [K][d]}``), LWR options.
``reconfiguration``
    A reconfiguration program taught by guidance (thesis 3.2),
    ``engine.programs.taught.TaughtProgram.to_payload()``: ``part`` (``rail``, ``table`` or a
    hexapod's name), ``part_kind`` (rail | table | hexapod), ``coupling``, ``initial`` and
    ``final`` ``{"flange": [7] world pose, "value": [1] rail position or table angle, or [7]
    top-plate pose, "time"}``, ``final_index`` (table), ``approach_distance`` [m], ``speed``.

Payloads may carry ``"kind"``; when they do it must equal the entry's kind. A key a kind does
not know is refused (:data:`PAYLOAD_KEYS`), and numbers must be physical: positions at most
:data:`MAX_COORDINATE` (m or rad), weights at most :data:`MAX_WEIGHT`, durations at most
:data:`MAX_DURATION` (issue 16, section 6).
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any, Literal, get_args

from engine.errors import InvalidSkill, SchemaError, excerpt

if TYPE_CHECKING:
    from skills import ALDMP, DMP, CartesianDMP, SkillFamily

    #: A ``skills`` class that owns a kind's payload (``Class.from_dict(obj.to_dict())``).
    PayloadClass = type[DMP] | type[CartesianDMP] | type[ALDMP] | type[SkillFamily]

Kind = Literal["joint_pose", "cartesian_pose", "ptp", "dmp", "cartesian_dmp", "aldmp", "family",
               "reconfiguration"]
#: Every skill kind.
KINDS: tuple[str, ...] = get_args(Kind)
#: Largest encoded payload (and demonstration) accepted, in bytes (32 MiB).
MAX_PAYLOAD_BYTES = 32 * 1024 * 1024
#: The primitive kinds: each has a ``skills`` class that owns its payload.
PRIMITIVE_KINDS: tuple[str, ...] = ("dmp", "cartesian_dmp", "aldmp", "family")
_SCALINGS = ("none", "amplitude")
_QUAT_TOL = 1e-6
#: Largest position a payload may hold [m or rad] (the same bound as
#: ``skills.validation.MAX_COORDINATE``, not imported: listing the store loads no numpy).
MAX_COORDINATE = 1e6
#: Largest weight of a primitive's forcing term: far beyond any fitted motion (fits give at
#: most ~1e5 for the fastest taught reaches), small enough that roll-outs stay finite.
MAX_WEIGHT = 1e12
#: Longest motion a skill may describe [s] (one hour): a roll-out of a longer one is not a
#: motion an operator taught, and its sample count would not fit in memory.
MAX_DURATION = 3600.0
#: The keys a payload of each kind may hold (``kind`` is allowed in every one); a key outside
#: them is refused, so a misspelt option never passes silently as an ignored one.
PAYLOAD_KEYS: dict[str, frozenset[str]] = {
    "joint_pose": frozenset({"q"}),
    "cartesian_pose": frozenset({"pose"}),
    "ptp": frozenset({"space", "goal", "start", "profile", "v_max", "a_max", "duration"}),
    "dmp": frozenset({"weights", "start", "goal", "start_velocity", "duration", "alpha_z",
                      "beta_z", "alpha_x", "scaling"}),
    "cartesian_dmp": frozenset({"weights", "start", "goal", "duration", "alpha_z", "beta_z",
                                "alpha_x", "scaling"}),
    "aldmp": frozenset({"weights", "speed_weights", "length", "start", "goal", "start_tangent",
                        "duration", "alpha_z", "beta_z", "alpha_x", "scaling"}),
    "family": frozenset({"primitive_kind", "queries", "method", "n_neighbors", "bandwidth",
                         "query_scale", "fit_options", "demos", "primitives"}),
}


@functools.cache
def payload_classes() -> dict[str, PayloadClass]:
    """The class that owns each primitive kind's payload (the other kinds have none).

    The classes are imported on the first call, not with this module, so that a process that
    opens the store or stores poses only does not load scipy with the motion primitives (it
    doubles the start-up time of such a process). An ImportError is raised, never ignored.
    """
    from skills import ALDMP, DMP, CartesianDMP, SkillFamily

    return {"dmp": DMP, "cartesian_dmp": CartesianDMP, "aldmp": ALDMP, "family": SkillFamily}


def check_kind(kind: object) -> str:
    """Raise :class:`InvalidSkill` unless ``kind`` is one of :data:`KINDS`."""
    if kind not in KINDS:
        raise InvalidSkill(f"unknown skill kind {excerpt(kind)}; expected one of {list(KINDS)}")
    return str(kind)


# -- generic JSON checks --------------------------------------------------------------------
def _find_bad_value(value: Any, where: str) -> str | None:
    """Location and description of the first non-JSON or non-finite value, or None."""
    import numpy as np  # here, not with the module: listing the store needs no numpy

    stack: list[tuple[Any, str]] = [(value, where)]
    while stack:
        v, at = stack.pop()
        if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 2**63:
            return (f"{at} is an integer of {len(str(abs(v)))} digits; numbers must fit in "
                    "64 bits")
        if isinstance(v, bool) or v is None or isinstance(v, str | int):
            continue
        if isinstance(v, float):
            if not math.isfinite(v):
                return f"{at} is {v}; only finite numbers can be stored"
        elif isinstance(v, dict):
            for k, item in v.items():
                if not isinstance(k, str):
                    return f"{at} has a non-text key {k!r}"
                stack.append((item, f"{at}.{k}"))
        elif isinstance(v, list | tuple):
            stack.extend((item, f"{at}[{i}]") for i, item in enumerate(v))
        elif isinstance(v, np.ndarray):
            return f"{at} is a numpy array; store plain lists (to_dict() gives them)"
        else:
            return f"{at} is a {type(v).__name__}; only JSON values can be stored"
    return None


def encoded_size(value: Any, where: str, limit: int = MAX_PAYLOAD_BYTES) -> int:
    """Check that ``value`` is finite plain JSON not larger than ``limit`` bytes encoded.

    Returns the encoded size. Raises :class:`InvalidSkill` naming the first bad value.
    """
    bad = _find_bad_value(value, where)
    if bad is not None:
        raise InvalidSkill(bad)
    size = len(json.dumps(value, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
               .encode("utf-8"))
    if size > limit:
        raise InvalidSkill(f"{where} is {size / 2**20:.1f} MiB encoded, more than the limit of "
                           f"{limit / 2**20:.0f} MiB; store fewer samples or weights")
    return size


# -- structural checks ----------------------------------------------------------------------
def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _need(p: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in p:
        raise SchemaError(f"{where} lacks {key!r}")
    return p[key]


def _number(p: Mapping[str, Any], key: str, where: str, *, positive: bool = False,
            optional: bool = False) -> None:
    if optional and p.get(key) is None:
        return
    v = _need(p, key, where)
    if not _is_number(v):
        raise SchemaError(f"{where}.{key} must be a number, got {excerpt(v)}")
    if positive and not v > 0:
        raise SchemaError(f"{where}.{key} must be > 0, got {excerpt(v)}")


def _vector(p: Mapping[str, Any], key: str, where: str, size: int | None = None, *,
            bound: float = MAX_COORDINATE) -> int:
    v = _need(p, key, where)
    if not isinstance(v, list) or not v or not all(_is_number(x) for x in v):
        raise SchemaError(f"{where}.{key} must be a non-empty list of numbers, got "
                          f"{_short(v)}")
    if size is not None and len(v) != size:
        raise SchemaError(f"{where}.{key} must have {size} numbers, got {len(v)}")
    _bounded(v, f"{where}.{key}", bound)
    return len(v)


def _bounded(values: list[Any], where: str, bound: float) -> None:
    big = max(abs(float(x)) for x in values)
    if big > bound:
        unit = " (positions in m or rad)" if bound == MAX_COORDINATE else ""
        raise SchemaError(f"{where} holds {big:.7g}; at most {bound:g} is accepted{unit}")


def _duration(p: Mapping[str, Any], where: str, *, optional: bool = False) -> None:
    _number(p, "duration", where, positive=True, optional=optional)
    v = p.get("duration")
    if v is not None and v > MAX_DURATION:
        raise SchemaError(f"{where}.duration is {v:.3g} s; a skill lasts at most "
                          f"{MAX_DURATION:g} s (one hour)")


def _only(p: Mapping[str, Any], kind: str, where: str) -> None:
    allowed = PAYLOAD_KEYS.get(kind)
    if allowed is None:
        return
    extra = sorted(set(p) - allowed - {"kind"})
    if extra:
        raise SchemaError(f"{where} has the unknown key {excerpt(extra[0])}"
                          + (f" (and {len(extra) - 1} more)" if len(extra) > 1 else "")
                          + f"; a {kind} payload holds {', '.join(sorted(allowed))}")


def _matrix(p: Mapping[str, Any], key: str, where: str, cols: int | None = None, *,
            bound: float = MAX_COORDINATE) -> tuple[int, int]:
    v = _need(p, key, where)
    if not isinstance(v, list) or not v or not all(isinstance(r, list) for r in v):
        raise SchemaError(f"{where}.{key} must be a non-empty list of rows, got {_short(v)}")
    width = len(v[0])
    if width == 0 or any(len(r) != width for r in v) or \
            not all(_is_number(x) for r in v for x in r):
        raise SchemaError(f"{where}.{key} must be a rectangular array of numbers")
    if cols is not None and width != cols:
        raise SchemaError(f"{where}.{key} must have {cols} columns, got {width}")
    _bounded([x for r in v for x in r], f"{where}.{key}", bound)
    return len(v), width


def _option(p: Mapping[str, Any], key: str, where: str, valid: tuple[str, ...]) -> str:
    v = _need(p, key, where)
    if v not in valid:
        raise SchemaError(f"{where}.{key} must be one of {list(valid)}, got {excerpt(v)}")
    return str(v)


def _pose(p: Mapping[str, Any], key: str, where: str) -> None:
    _vector(p, key, where, 7)
    norm = math.sqrt(sum(float(x) ** 2 for x in p[key][3:]))
    if abs(norm - 1.0) > _QUAT_TOL:
        raise SchemaError(f"{where}.{key}[3:] must be a unit quaternion [qw, qx, qy, qz], "
                          f"got norm {norm:.6g}")


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _gains(p: Mapping[str, Any], where: str) -> None:
    for key in ("alpha_z", "beta_z", "alpha_x"):
        _number(p, key, where, positive=True)
    _option(p, "scaling", where, _SCALINGS)


def _check_joint_pose(p: Mapping[str, Any], where: str) -> None:
    _vector(p, "q", where)


def _check_cartesian_pose(p: Mapping[str, Any], where: str) -> None:
    _pose(p, "pose", where)


def _check_ptp(p: Mapping[str, Any], where: str) -> None:
    space = _option(p, "space", where, ("joint", "cartesian"))
    if space == "cartesian":
        _pose(p, "goal", where)
        if "start" in p:
            _pose(p, "start", where)
    else:
        d = _vector(p, "goal", where)
        if "start" in p:
            _vector(p, "start", where, d)
    profile = p.get("profile", "trapezoidal" if "v_max" in p else "minimum_jerk")
    if profile not in ("trapezoidal", "minimum_jerk"):
        raise SchemaError(f"{where}.profile must be 'trapezoidal' or 'minimum_jerk', got "
                          f"{profile!r}")
    if profile == "minimum_jerk":
        _duration(p, where)
        return
    if space == "cartesian":
        raise SchemaError(f"{where}: a Cartesian move needs profile 'minimum_jerk' with a "
                          "duration")
    for key in ("v_max", "a_max"):
        v = _need(p, key, where)
        if _is_number(v):
            _number(p, key, where, positive=True)
        else:
            _vector(p, key, where, len(p["goal"]))
            if not all(x > 0 for x in v):
                raise SchemaError(f"{where}.{key} must be > 0 for every joint")


def _check_dmp(p: Mapping[str, Any], where: str) -> None:
    _, d = _matrix(p, "weights", where, bound=MAX_WEIGHT)
    _vector(p, "start", where, d)
    _vector(p, "goal", where, d)
    if "start_velocity" in p:
        _vector(p, "start_velocity", where, d)
    _duration(p, where)
    _gains(p, where)


def _check_cartesian_dmp(p: Mapping[str, Any], where: str) -> None:
    _matrix(p, "weights", where, 6, bound=MAX_WEIGHT)
    _pose(p, "start", where)
    _pose(p, "goal", where)
    _duration(p, where)
    _gains(p, where)


def _check_aldmp(p: Mapping[str, Any], where: str) -> None:
    _, d = _matrix(p, "weights", where, bound=MAX_WEIGHT)
    _vector(p, "speed_weights", where, bound=MAX_WEIGHT)
    _number(p, "length", where, positive=True)
    _bounded([p["length"]], f"{where}.length", MAX_COORDINATE)
    for key in ("start", "goal", "start_tangent"):
        _vector(p, key, where, d)
    _duration(p, where, optional=True)
    _gains(p, where)


def _check_family(p: Mapping[str, Any], where: str) -> None:
    kind = _option(p, "primitive_kind", where, ("aldmp", "dmp"))
    n, _ = _matrix(p, "queries", where)
    if n < 2:
        raise SchemaError(f"{where}.queries must hold at least 2 query points, got {n}")
    prims = _need(p, "primitives", where)
    if not isinstance(prims, list) or len(prims) != n:
        raise SchemaError(f"{where}.primitives must be a list of {n} {kind} payloads (one per "
                          "query)")
    for i, prim in enumerate(prims):
        check_payload(kind, prim, f"{where}.primitives[{i}]", build=False)
    demos = p.get("demos")
    if demos is not None:
        if not isinstance(demos, list) or len(demos) != n:
            raise SchemaError(f"{where}.demos must be null or a list of {n} demonstrations")
        for i, demo in enumerate(demos):
            at = f"{where}.demos[{i}]"
            if not isinstance(demo, dict):
                raise SchemaError(f"{at} must be an object {{t, y}}")
            k = _vector(demo, "t", at)
            rows, _ = _matrix(demo, "y", at)
            if rows != k:
                raise SchemaError(f"{at}: t has {k} samples but y has {rows} rows")


def _check_reconfiguration(p: Mapping[str, Any], where: str) -> None:
    from engine.errors import BadInput
    from engine.programs.taught import TaughtProgram  # numpy: loaded when one is written

    try:
        TaughtProgram.from_payload(p)
    except BadInput as exc:
        raise SchemaError(f"{where}: {exc}") from None


_CHECKS: dict[str, Callable[[Mapping[str, Any], str], None]] = {
    "joint_pose": _check_joint_pose,
    "cartesian_pose": _check_cartesian_pose,
    "ptp": _check_ptp,
    "dmp": _check_dmp,
    "cartesian_dmp": _check_cartesian_dmp,
    "aldmp": _check_aldmp,
    "family": _check_family,
    "reconfiguration": _check_reconfiguration,
}


def check_payload(kind: str, payload: Any, where: str = "payload", *, build: bool = True
                  ) -> None:
    """Check a payload of ``kind`` (see the module docstring).

    Parameters
    ----------
    kind : str
        One of :data:`KINDS`.
    payload : dict
        The payload; must already be known to be finite plain JSON (:func:`encoded_size`).
    where : str
        Name used in messages.
    build : bool
        Also build the object with its class's ``from_dict`` (:data:`PRIMITIVE_KINDS`;
        False only where the caller builds it anyway, as a family builds its primitives).

    Raises
    ------
    SchemaError
        Missing key, wrong shape or type, or the class rejects it.
    """
    check_kind(kind)
    if not isinstance(payload, dict):
        raise SchemaError(f"{where} of a {kind} skill must be an object, got "
                          f"{type(payload).__name__}")
    if "kind" in payload and payload["kind"] != kind:
        raise SchemaError(f"{where}.kind is {payload['kind']!r} but the skill is a {kind}")
    _only(payload, kind, where)
    _CHECKS[kind](payload, where)
    if build:
        object_from_payload(kind, payload)


def object_from_payload(kind: str, payload: dict[str, Any]) -> Any:
    """The ``skills`` object of a payload (``Class.from_dict``), or for kinds without a class:
    ``joint_pose`` -> ndarray (d,), ``cartesian_pose`` -> ndarray (7,), ``ptp`` -> the dict,
    ``reconfiguration`` -> :class:`engine.programs.taught.TaughtProgram`."""
    import numpy as np

    if kind == "reconfiguration":
        from engine.programs.taught import program_from_payload

        return program_from_payload(payload, "the reconfiguration payload")

    if kind == "joint_pose":
        return np.asarray(payload["q"], dtype=np.float64)
    if kind == "cartesian_pose":
        return np.asarray(payload["pose"], dtype=np.float64)
    if kind not in PRIMITIVE_KINDS:
        return dict(payload)
    cls = payload_classes()[kind]
    data = dict(payload)
    data.setdefault("kind", kind)
    try:
        return cls.from_dict(data)
    except ValueError as exc:  # skills.errors.SkillsError is a ValueError
        raise SchemaError(f"the {kind} payload is not accepted by {cls.__name__}: {exc}") \
            from None


def payload_from_object(obj: Any) -> tuple[str, dict[str, Any]]:
    """``(kind, payload)`` of a ``skills`` primitive (one of :func:`payload_classes`)."""
    for kind, cls in payload_classes().items():
        if isinstance(obj, cls):
            return kind, obj.to_dict()
    raise InvalidSkill(f"cannot store a {type(obj).__name__}: it is none of the primitive kinds "
                       f"{list(PRIMITIVE_KINDS)}; pass a kind and a payload instead")
