"""Teaching: a capture (a marked configuration, a recorded motion, a demonstration file) becomes
a named skill of any kind (thesis 2.3.1-2.3.2, 3.3).

One pipeline for every front end, in two phases so that every check that can fail happens
before the operator is asked whether to overwrite:

1. ``prepare_*`` (:func:`prepare_capture` for the console's capture buffer,
   :func:`prepare_demonstration` / :func:`prepare_family` / :func:`prepare_generalized` for the
   command line) fits and validates everything: the kind suits the capture, a recording is long
   enough and moves, the fit succeeds, the payload passes the store's kind validation, the name
   is valid. It writes nothing and reports the current entry under the name, if any
   (:attr:`Prepared.existing`).
2. :func:`commit` stores the prepared skill as the new version of the name, replacing the
   version the operator agreed to (``expected_version``); a write that lost a race is a
   :class:`~engine.errors.Conflict`, which the console answers by asking again
   (:func:`refresh`).

Pauses (the arm at rest between presses when it is guided from the keyboard, a hand that stops
or hesitates) are one option of the fit, :attr:`FitOptions.pauses`, with the meaning and the one
implementation of :mod:`skills.pauses`: ``"remove"`` (the default of both front ends, the
console's Teach screen and ``cell skills fit``) cuts the standstills out of the time law
(:func:`skills.pauses.remove_standstills`) before any kind is fitted; ``"refuse"`` fits the
samples as recorded, where an AL-DMP refuses a demonstration that stops inside (3.3.1) and the
refusal says when it stops; ``"split"`` fits a demonstration without pauses and otherwise
refuses it naming the regular segments it splits into (one skill holds one primitive). Noisy
samples are low-passed by the skills' speed estimate (:mod:`skills.arclength`).

>>> prepared = prepare_demonstration(store, "approach", "aldmp", demo,        # doctest: +SKIP
...                                  provenance=Provenance.now("teach"))
>>> if prepared.existing is None or operator_agrees(prepared.existing):
...     commit(store, prepared, None if prepared.existing is None
...            else prepared.existing.version)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from skills.errors import PauseError, SkillsError

from ..demonstration import Capture, Demonstration, Space, check_recording
from ..errors import BadInput, InvalidSkill, NotFound, excerpt
from ..provenance import Provenance
from ..store import Skill, SkillInfo, SkillStore, check_name, check_payload
from ..store.entries import MAX_DESCRIPTION_LENGTH
from ..store.kinds import check_kind, encoded_size

FloatArray = NDArray[np.float64]
Pauses = Literal["remove", "refuse", "split"]
#: Valid :attr:`FitOptions.pauses` (the order ``cell skills fit --pauses`` offers them).
PAUSE_OPTIONS: tuple[str, ...] = ("remove", "refuse", "split")
PrimitiveKind = Literal["aldmp", "dmp"]

#: Kinds a mark (one configuration) can be saved as; the first is the default.
MARK_KINDS: tuple[str, ...] = ("joint_pose", "cartesian_pose")
#: Kinds fitted to one demonstration; the first is the default.
DEMONSTRATION_KINDS: tuple[str, ...] = ("aldmp", "dmp", "cartesian_dmp", "ptp")
#: Kinds a recording in the capture buffer can be saved as (a family takes several).
RECORDING_KINDS: tuple[str, ...] = (*DEMONSTRATION_KINDS, "family")
#: Primitives a family is made of (3.3.5).
FAMILY_KINDS: tuple[str, ...] = ("aldmp", "dmp")
#: Spaces each fitted kind accepts.
KIND_SPACES: dict[str, tuple[Space, ...]] = {
    "aldmp": ("joint",), "dmp": ("joint",), "cartesian_dmp": ("cartesian",),
    "ptp": ("joint", "cartesian"), "family": ("joint",)}


def kinds_for(capture: Capture) -> tuple[str, ...]:
    """Kinds a capture can be saved as (the first is the default)."""
    return MARK_KINDS if capture.type == "mark" else RECORDING_KINDS


@dataclass(frozen=True)
class FitOptions:
    """How a demonstration is fitted.

    Attributes
    ----------
    n_weights, n_speed_weights : int
        Kernels per dimension of the path and of the AL-DMP speed profile.
    v_max, a_max : float or None
        ``ptp`` in joint space: a trapezoidal profile with these limits (both or neither);
        without them, minimum-jerk timing with the demonstrated duration.
    pauses : {"remove", "refuse", "split"}
        What to do where the demonstration stops (module docstring); default "remove".
    family_kind : {"aldmp", "dmp"}
        Primitive of a family.
    """

    n_weights: int = 20
    n_speed_weights: int = 20
    v_max: float | None = None
    a_max: float | None = None
    pauses: Pauses = "remove"
    family_kind: PrimitiveKind = "aldmp"


@dataclass(frozen=True)
class Prepared:
    """A skill fitted and checked, not stored yet.

    Attributes
    ----------
    skill : Skill
        Name, kind, payload, provenance and description (version 0).
    demonstration : Demonstration or None
        What was fitted (standstills removed when asked), stored with the skill for plots.
    existing : SkillInfo or None
        The current entry under the name when prepared: the overwrite question shows it.
    standstill_seconds : float
        Seconds of standstill cut out before fitting.
    """

    skill: Skill
    demonstration: Demonstration | None
    existing: SkillInfo | None
    standstill_seconds: float = 0.0


# -- the pipeline ---------------------------------------------------------------------------
def prepare_capture(store: SkillStore, name: str, kind: str, capture: Capture, *,
                    members: Sequence[Capture] = (), robot: str = "",
                    options: FitOptions = FitOptions(),
                    description: str = "") -> Prepared:
    """Prepare a capture of the console's buffer as skill ``name`` of ``kind``.

    Parameters
    ----------
    store : SkillStore
    name : str
    kind : str
        One of :func:`kinds_for` ``(capture)``: a pose kind for a mark, a fitted kind or
        ``family`` for a recording (``cartesian_dmp`` is fitted to the flange poses).
    capture : Capture
    members : sequence of Capture
        For ``family``: the recordings of the buffer (the selected one is added when missing),
        at least 2; each one's query is its final flange position ``[x, y, z]`` [m] (3.63).
    robot : str
        Robot model for the provenance.
    options : FitOptions
        Default: standstills removed (guiding from the keyboard moves in presses).

    Raises
    ------
    BadInput, InvalidSkill
        The kind does not suit the capture, the recording is too short or does not move, the
        fit fails, the payload or the name is not valid; nothing is written.
    """
    _check_entry(name, description)
    if kind not in kinds_for(capture):
        raise BadInput(f"a {capture.type} can be saved as {list(kinds_for(capture))}, "
                       f"not {excerpt(kind)}")
    prov = Provenance.now("teach", robot=robot, cell_state={
        **capture.cell_state, "captured_at": capture.taken_at,
        "capture_source": capture.source})
    if kind == "joint_pose":
        return _prepared(store, Skill(name, kind, {"q": capture.q.tolist()}, prov, description),
                         None)
    if kind == "cartesian_pose":
        pose = capture.tool_pose.copy()
        pose[3:] /= np.linalg.norm(pose[3:])
        return _prepared(store, Skill(name, kind, {"pose": pose.tolist()}, prov, description),
                         None)
    if kind != "family":
        demo = capture.demonstration("cartesian" if kind == "cartesian_dmp" else "joint")
        check_recording(demo.t, demo.source)
        return prepare_demonstration(store, name, kind, demo, provenance=prov, options=options,
                                     description=description)
    recordings = [c for c in members if c.type == "recording"]
    if capture not in recordings:
        recordings.insert(0, capture)
    if len(recordings) < 2:
        raise BadInput("a skill family needs at least 2 recordings in the capture buffer "
                       "(record the motion again towards other goals, then save as family)")
    demos = [c.demonstration("joint") for c in recordings]
    for d in demos:
        check_recording(d.t, d.source)
    queries = np.array([c.tool_pose[:3] for c in recordings])
    return prepare_family(store, name, demos, queries, provenance=prov, options=options,
                          description=description)


def prepare_demonstration(store: SkillStore, name: str, kind: str, demo: Demonstration, *,
                          provenance: Provenance, options: FitOptions = FitOptions(),
                          description: str = "") -> Prepared:
    """Fit one demonstration as skill ``name`` of ``kind`` (one of
    :data:`DEMONSTRATION_KINDS`) and check it (see the module docstring).

    Raises
    ------
    BadInput, InvalidSkill
        The kind does not accept the demonstration's space, a demonstration that stops inside
        for an AL-DMP (with the times of the stops), any other failed fit, a bad name or
        payload.
    """
    _check_entry(name, description)
    if kind not in DEMONSTRATION_KINDS:
        raise BadInput(f"a demonstration is fitted as one of {list(DEMONSTRATION_KINDS)}, not "
                       f"{excerpt(kind)}")
    _check_space(demo, kind)
    fitted, removed = _standstills(demo, options.pauses)
    _check_length(fitted, kind, options, removed)
    payload = _fit(fitted, kind, options)
    return _prepared(store, Skill(name, kind, payload, provenance, description), fitted,
                     removed)


def prepare_family(store: SkillStore, name: str, demos: Sequence[Demonstration],
                   queries: ArrayLike, *, provenance: Provenance,
                   options: FitOptions = FitOptions(), description: str = "") -> Prepared:
    """Learn a skill family (3.3.5) from joint demonstrations and their queries ``(n, m)``
    (one row per demonstration), primitive :attr:`FitOptions.family_kind`, and check it."""
    _check_entry(name, description)
    if len(demos) < 2:
        raise BadInput(f"a skill family needs at least 2 demonstrations, got {len(demos)}")
    Q = np.atleast_2d(np.asarray(queries, dtype=np.float64))
    if Q.shape[0] != len(demos):
        raise BadInput(f"{Q.shape[0]} query rows for {len(demos)} demonstrations; give one row "
                       "per demonstration")
    fitted = []
    removed = 0.0
    for demo in demos:
        _check_space(demo, "family")
        d, r = _standstills(demo, options.pauses)
        _check_length(d, options.family_kind, options, r)
        fitted.append(d)
        removed += r
    try:
        from skills import SkillFamily

        fam = SkillFamily.fit([(d.t, d.y) for d in fitted], Q, kind=options.family_kind,
                              n_weights=options.n_weights,
                              n_speed_weights=options.n_speed_weights)
    except PauseError as exc:
        paused = next((d for d in fitted if _pauses(d)), fitted[0])
        raise BadInput(_pause_message(paused, options.pauses, exc)) from None
    except SkillsError as exc:
        raise BadInput(f"cannot learn a family of {options.family_kind} primitives from "
                       f"{len(fitted)} demonstrations: {exc}") from None
    skill = Skill.from_object(name, fam, provenance=provenance, description=description)
    return _prepared(store, skill, None, removed)


def generalize_family(store: SkillStore, family: str, query: ArrayLike
                      ) -> tuple[Skill, dict[str, Any]]:
    """The stored family ``family`` and the payload of its primitive at ``query`` (3.64).

    Raises
    ------
    NotFound
        No skill ``family``.
    BadInput
        It is not a family.
    skills.errors.OutOfRegionError
        The query lies outside the taught region (the message names the nearest
        demonstrations).
    """
    fam_skill = store.get(family)
    if fam_skill.kind != "family":
        raise BadInput(f"{family} is a {fam_skill.kind}, not a family")
    prim = fam_skill.to_object().generalize(np.asarray(query, dtype=np.float64))
    return fam_skill, prim.to_dict()


def prepare_generalized(store: SkillStore, name: str, family: str, query: ArrayLike, *,
                        description: str = "") -> Prepared:
    """Generalise the stored family to ``query`` and prepare the primitive as skill ``name``
    (provenance ``learned``, origin: the family, its version and the query)."""
    _check_entry(name, description)
    fam_skill, payload = generalize_family(store, family, query)
    origin = {"family": family, "version": fam_skill.version,
              "query": np.asarray(query, dtype=np.float64).tolist()}
    prov = Provenance.now("learned", robot=fam_skill.provenance.robot
                          if fam_skill.provenance else "", origin=origin)
    return _prepared(store, Skill(name, str(payload["kind"]), payload, prov, description), None)


def refresh(store: SkillStore, prepared: Prepared) -> Prepared:
    """``prepared`` with the entry now current under its name (after a lost race)."""
    return dataclasses.replace(prepared, existing=_existing(store, prepared.skill.name))


def commit(store: SkillStore, prepared: Prepared, expected_version: int | None) -> Skill:
    """Store a prepared skill as the new version of its name.

    Parameters
    ----------
    expected_version : int or None
        The version the operator agreed to replace; None: the name must not exist.

    Raises
    ------
    Conflict
        The current version is not ``expected_version`` (message: who wrote it and when).
    """
    demo = prepared.demonstration
    return store.put(prepared.skill, expected_version,
                     demonstration=None if demo is None else demo.to_dict())


# -- steps ----------------------------------------------------------------------------------
def _check_entry(name: str, description: str) -> None:
    """The cheap checks first: a valid name and description (before any fit)."""
    check_name(name)
    if not isinstance(description, str) or len(description) > MAX_DESCRIPTION_LENGTH:
        raise InvalidSkill(f"description must be text of at most {MAX_DESCRIPTION_LENGTH} "
                           "characters")


def _prepared(store: SkillStore, skill: Skill, demo: Demonstration | None,
              removed: float = 0.0) -> Prepared:
    """Every check the store makes on a write, without writing; and the current entry."""
    _check_entry(skill.name, skill.description)
    check_kind(skill.kind)
    encoded_size(skill.payload, "payload", store.max_payload_bytes)
    check_payload(skill.kind, skill.payload)
    if demo is not None:
        encoded_size(demo.to_dict(), "demonstration", store.max_payload_bytes)
    return Prepared(skill, demo, _existing(store, skill.name), removed)


def _existing(store: SkillStore, name: str) -> SkillInfo | None:
    try:
        return store.info(name)
    except NotFound:
        return None


def _check_space(demo: Demonstration, kind: str) -> None:
    spaces = KIND_SPACES[kind]
    if demo.space not in spaces:
        held = "poses" if demo.space == "cartesian" else "joints"
        other = [k for k, s in KIND_SPACES.items() if demo.space in s and k != "family"]
        raise BadInput(f"{demo.source} holds {held}; {kind} is fitted to "
                       f"{' or '.join(spaces)} samples: use {' or '.join(other)} for {held}")


def min_samples(kind: str, options: FitOptions) -> int:
    """Fewest samples a demonstration fitted as ``kind`` must have: one per kernel of the path
    (and of the AL-DMP speed profile), at least 3; 2 for a point-to-point move."""
    if kind == "ptp":
        return 2
    if kind == "aldmp":
        return max(options.n_weights, options.n_speed_weights, 3)
    return max(options.n_weights, 3)


def _check_length(demo: Demonstration, kind: str, options: FitOptions, removed: float) -> None:
    """BadInput, saying how much motion to record, when ``demo`` (standstills already cut out)
    has fewer samples than a fit as ``kind`` needs (:func:`min_samples`)."""
    need = min_samples(kind, options)
    n = demo.t.size
    if n >= need:
        return
    span = float(demo.t[-1] - demo.t[0]) if n else 0.0
    about = f" (about {need * span / (n - 1):.1f} s at this rate)" if n > 1 and span > 0 else ""
    cut = f" after cutting {removed:.1f} s of standstill out" if removed > 0 else ""
    raise BadInput(f"{demo.source} is too short to save as {kind}: {n} samples ({span:.2f} s) "
                   f"of motion{cut}; record at least {need} samples{about} of motion while "
                   "guiding the arm, or save it as ptp")


def _standstills(demo: Demonstration, how: str) -> tuple[Demonstration, float]:
    """``demo`` with its standstills cut out (:func:`skills.pauses.remove_standstills`) when
    ``how`` is "remove", and the seconds cut."""
    if how not in PAUSE_OPTIONS:
        raise BadInput(f"pauses must be one of {list(PAUSE_OPTIONS)}, got {excerpt(how)}")
    if how != "remove":
        return demo, 0.0
    from skills.pauses import standstill_removal
    from skills.rotations import make_quaternions_continuous

    y = demo.y
    if demo.space == "cartesian":   # still: position and quaternion (1 counts as 1 m) both
        y = np.concatenate([y[:, :3], make_quaternions_continuous(y[:, 3:])], axis=1)
    try:
        keep, t = standstill_removal(demo.t, y)
    except SkillsError as exc:
        raise BadInput(f"{demo.source}: {exc}") from None
    t = t - t[0]
    removed = max(demo.duration - float(t[-1]), 0.0)
    kept = demo.y[keep]
    if t.size < 3 or not np.any(kept != kept[0]):
        raise BadInput(f"{demo.source} does not move ({demo.duration:.2f} s recorded, "
                       f"{t.size} samples after cutting the standstills out); guide the arm "
                       "while recording")
    return dataclasses.replace(demo, t=t, y=kept), removed


def _pauses(demo: Demonstration) -> list[tuple[float, float]]:
    """The pauses :meth:`ALDMP.fit` refuses (same definition: :func:`find_pauses`)."""
    from skills.pauses import find_pauses

    return find_pauses(demo.t, demo.y)


def _pause_message(demo: Demonstration, how: str, exc: PauseError) -> str:
    """The refusal of an AL-DMP fit (3.3.1) for the operator: when it stops and what to do."""
    pauses = _pauses(demo)
    if not pauses:
        return f"{demo.source}: {exc}"
    when = ", ".join(f"t = {a:.3g} s" + ("" if a == b else f" to {b:.3g} s") for a, b in pauses)
    if how == "refuse":
        return (f"{demo.source} stops at {when}; an AL-DMP needs a motion without stops (a "
                "regular curve, thesis 3.3.1): pass --pauses remove to cut the standstills "
                "out, or record it without stopping")
    if how == "split":
        from skills.pauses import split_at_pauses

        spans = ", ".join(f"{ts[0]:.3g}-{ts[-1]:.3g} s" for ts, _ in split_at_pauses(demo.t,
                                                                                    demo.y))
        return (f"{demo.source} stops at {when} and splits into the regular segments {spans}; "
                "a skill holds one primitive: save each segment from its own recording, or "
                "pass --pauses remove to cut the standstills out")
    return (f"{demo.source} reverses or stops at {when} even with its standstills cut out; an "
            "AL-DMP needs a regular curve (thesis 3.3.1): record it in one sweep, or save it "
            "as a dmp")


def _fit(demo: Demonstration, kind: str, options: FitOptions) -> dict[str, Any]:
    if kind == "ptp":
        return _ptp_payload(demo, options.v_max, options.a_max)
    from skills import ALDMP, DMP, CartesianDMP  # scipy: loaded when a skill is fitted

    try:
        obj: ALDMP | DMP | CartesianDMP
        if kind == "aldmp":
            obj = ALDMP.fit(demo.t, demo.y, options.n_weights, options.n_speed_weights)
        elif kind == "dmp":
            obj = DMP.fit(demo.t, demo.y, options.n_weights)
        else:
            obj = CartesianDMP.fit(demo.t, demo.y, options.n_weights)
        _check_reproduction(demo, kind, obj)
        return obj.to_dict()
    except PauseError as exc:
        raise BadInput(_pause_message(demo, options.pauses, exc)) from None
    except SkillsError as exc:
        raise BadInput(f"{demo.source} cannot be fitted as {kind}: {exc}") from None


#: A fitted primitive must end within this fraction of the demonstration's extent of its goal
#: (at least GOAL_FLOOR [m or rad]) and never leave the demonstrated box by more than it.
REPRODUCTION_TOLERANCE = 0.05
GOAL_FLOOR = 1e-3


def _check_reproduction(demo: Demonstration, kind: str, obj: Any) -> None:
    """BadInput when the fitted primitive does not reproduce ``demo``: its roll-out ends
    farther from the demonstrated goal, or strays farther outside the demonstrated range, than
    :data:`REPRODUCTION_TOLERANCE` of the demonstration's extent. Whatever the fit's numerics
    did, a skill that would carry the robot elsewhere is never stored."""
    cols = 3 if kind == "cartesian_dmp" else demo.y.shape[1]
    y = demo.y[:, :cols]
    extent = float(np.max(np.ptp(y, axis=0))) if y.size else 0.0
    tol = max(GOAL_FLOOR, REPRODUCTION_TOLERANCE * extent)
    dt = float(np.clip(np.median(np.diff(demo.t)), 1e-3, 0.02)) if demo.t.size > 1 else 0.01
    _, rep = obj.rollout(dt)
    rep = np.asarray(rep)[:, :cols]
    if not np.all(np.isfinite(rep)):
        raise BadInput(f"{demo.source}: the fitted {kind} does not reproduce the demonstration "
                       "(its roll-out is not finite); record the motion again more smoothly, "
                       "or save it as ptp")
    miss = float(np.linalg.norm(rep[-1] - y[-1]))
    stray = float(np.max(np.maximum(rep - y.max(axis=0), y.min(axis=0) - rep)))
    if miss > tol or stray > tol:
        what = (f"ends {miss:.3g} from the demonstrated goal" if miss > tol else
                f"strays {stray:.3g} outside the demonstrated range")
        raise BadInput(f"{demo.source}: the fitted {kind} does not reproduce the demonstration "
                       f"(it {what}; accepted: {tol:.3g}); record the motion again more "
                       "smoothly, or save it as ptp")


def _ptp_payload(demo: Demonstration, v_max: float | None, a_max: float | None
                 ) -> dict[str, Any]:
    """A point-to-point move from the demonstration's first to its last sample."""
    payload: dict[str, Any] = {"kind": "ptp", "space": demo.space, "goal": demo.y[-1].tolist(),
                               "start": demo.y[0].tolist()}
    if demo.space == "cartesian":
        for key in ("goal", "start"):
            q = np.asarray(payload[key][3:])
            payload[key] = payload[key][:3] + (q / np.linalg.norm(q)).tolist()
    if (v_max is None) != (a_max is None):
        raise BadInput("a trapezoidal move needs both v_max and a_max (--v-max and --a-max)")
    if v_max is not None:
        if demo.space == "cartesian":
            raise BadInput("v_max/a_max apply to joint moves; Cartesian moves use minimum-jerk "
                           "timing with the demonstrated duration")
        payload.update(profile="trapezoidal", v_max=v_max, a_max=a_max)
    else:
        payload.update(profile="minimum_jerk", duration=demo.duration)
    return payload
