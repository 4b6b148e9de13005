"""Hand guiding of a released passive part in the fake cell (thesis 3.2; internal to
:mod:`engine.fake`).

Latched onto a passive part with its brakes (plungers) released, in gravity compensation, a
Cartesian nudge ``[dx, dy, dz, rx, ry, rz]`` (world, m and rad) guides the part and the flange
follows its coupling (the same semantics as the simulated cell, :mod:`sim.cell.devices.guiding`):

* **rail**: the flange is held by the fixed anchor and the carriage slides by the nudge's
  translation along the rail axis ("+x" moves the robot along +x when the rail runs along x);
  the other components are resisted by the rail and ignored; the travel ``rail_range`` is
  rule 10's limit;
* **table**: the translation is projected on the handle's tangent about the table axis and
  turns the table by the arc over the handle radius; no limits;
* **hexapod**: the top plate follows the flange (the full nudge); the plate's path is checked
  against the leg limits (rule 10): bounded from the slack now when the nudge cannot come
  near a limit, else densely (samples whose leg lengths differ by at most
  :data:`LEG_RESOLUTION`, :func:`worst_leg`).

A refused nudge (rule 10, :func:`engine.interlocks.check_guided_nudge`) moves nothing; repeated
refusals at one limit are counted into few "interlock" events
(:class:`engine.interlocks.RefusalTally`), not one per nudge. A "guided" device event is
recorded at most every :data:`EVENT_STEP` of the part's travel (and on arriving at or leaving
a table index), not once per nudge.
"""

from __future__ import annotations

from contextlib import AbstractContextManager

import numpy as np
from numpy.typing import NDArray

from ..interlocks import (
    RAIL,
    TABLE,
    LimitMargin,
    check_guided_nudge,
    hexapod_part,
    rail_part,
    tallied_refusals,
)
from .kinematics import null_space_offset, q_from_flange_in_base
from .poses import compose, invert, pose_error, qmul, quaternion_from_rotvec
from .world import FakeWorld, HexapodModel

FloatArray = NDArray[np.float64]

#: Largest leg-length change between two samples of the dense check of a hexapod nudge [m].
LEG_RESOLUTION = 2e-4
#: Part travel between two "guided" events: rail [m], table [rad], hexapod plate [m].
EVENT_STEP = {"rail": 0.05, "table": float(np.radians(10.0)), "hexapod": 5e-3}


def guided_q(world: FakeWorld, kind: str, v: FloatArray) -> FloatArray:
    """Joint positions (7,) that follow the released part of ``kind`` (``"rail_anchor"``,
    ``"table_handle"``, ``"hexapod"``) latched onto after the nudge ``v`` (6,) guided it
    (module docstring); raises InterlockError (rule 10) before anything moves."""
    base = world.base_position()
    if kind == "rail_anchor":
        s = world.rail_position + float(v[:3] @ world.rail_axis)
        lo, hi = world.config.rail_range
        margin = LimitMargin(f"the rail carriage (travel [{lo:.3f}, {hi:.3f}] m)",
                             min(s - lo, hi - s), "m", s, lo if s - lo < hi - s else hi)
        with _tallied(world, margin):
            check_guided_nudge(rail_part(False), margin)
        base = world.rail_origin + s * world.rail_axis
        flange = world.rail_anchor
    elif kind == "table_handle":
        z = world.table_axis
        r = world.handle_pose(world.table_angle)[:3] - world.table_centre
        r = r - float(r @ z) * z
        flange = world.handle_pose(world.table_angle + float(v[:3] @ np.cross(z, r))
                                   / float(r @ r))
        world.nudge_refusals.flush(world.emit)
    else:
        h = world.hexapods[world.attached]
        c0 = h.coupling()
        worst = worst_leg(h, c0, v)
        with _tallied(world, worst):
            check_guided_nudge(hexapod_part(h.name, h.brakes), worst)
        flange = np.concatenate([c0[:3] + v[:3], qmul(quaternion_from_rotvec(v[3:]), c0[3:])])
    fib = np.concatenate([flange[:3] - base, flange[3:]])
    return q_from_flange_in_base(fib) + null_space_offset(world.q)


def _tallied(world: FakeWorld, margin: LimitMargin) -> AbstractContextManager[None]:
    """Rule 10's refusals of one limit, counted into few events (:class:`RefusalTally`)."""
    return tallied_refusals(world.nudge_refusals, world.emit, world.clock.now(), margin.limit)


def worst_leg(h: HexapodModel, c0: FloatArray, v: FloatArray) -> LimitMargin:
    """The smallest leg-length slack along the nudge ``v`` (6,) of the coupling from ``c0``
    (7,).

    Along the nudge every leg length changes by at most ``b = |d| + (|o| + r_t) theta`` (``d``
    and ``theta`` the nudge's translation and rotation angle, ``o`` the plate origin seen from
    the coupling, ``r_t`` the largest top-anchor radius); when the slack now exceeds ``b`` the
    nudge passes without sampling (the bounded slack is reported), otherwise the path is
    sampled every :data:`LEG_RESOLUTION` of ``b``.
    """
    coupling2top = invert(h.top2coupling)
    r_top = float(np.max(np.linalg.norm(h.top_anchors, axis=1)))
    theta = float(np.linalg.norm(v[3:]))
    bound = float(np.linalg.norm(v[:3])) + (float(np.linalg.norm(coupling2top[:3])) + r_top) \
        * theta
    legs0 = h.leg_lengths(h.top)
    slack0 = float(min((legs0 - h.leg_min).min(), (h.leg_max - legs0).min()))
    if slack0 > bound:
        return LimitMargin(f"{h.name} leg lengths", slack0 - bound, "m")
    u = np.linspace(0.0, 1.0, max(int(np.ceil(bound / LEG_RESOLUTION)), 1) + 1)[1:]
    legs = np.array([h.leg_lengths(compose(np.concatenate(
        [c0[:3] + a * v[:3], qmul(quaternion_from_rotvec(a * v[3:]), c0[3:])]), coupling2top))
        for a in u])
    low, high = legs - h.leg_min, h.leg_max - legs
    slack = np.minimum(low, high)
    n, k = np.unravel_index(int(np.argmin(slack)), slack.shape)
    at_min = bool(low[n, k] < high[n, k])
    return LimitMargin(f"{h.name} leg {k + 1} {'leg_min' if at_min else 'leg_max'}",
                       float(slack[n, k]), "m", float(legs[n, k]),
                       h.leg_min if at_min else h.leg_max)


def guided_event(world: FakeWorld, kind: str) -> tuple[str, str] | None:
    """(device, message) of a "guided" event after a nudge of the part of ``kind``, or None
    (at most one per :data:`EVENT_STEP`, module docstring)."""
    last = world.guided_at
    if kind == "rail_anchor":
        x = world.rail_position
        if RAIL in last and abs(x - last[RAIL][0]) < EVENT_STEP["rail"]:
            return None
        last[RAIL] = np.array([x])
        return RAIL, f"{RAIL}: guided to {x:.3f} m"
    if kind == "table_handle":
        a = world.table_angle
        k = world.table_index()
        code = -1.0 if k is None else float(k)
        if TABLE in last and last[TABLE][1] == code and \
                abs(a - last[TABLE][0]) < EVENT_STEP["table"]:
            return None
        last[TABLE] = np.array([a, code])
        where = "between indices" if k is None else f"index {k}"
        return TABLE, f"{TABLE}: guided to {np.degrees(a):.1f} deg ({where})"
    h = world.hexapods[world.attached]
    if h.name in last and max(pose_error(h.top, last[h.name])) < EVENT_STEP["hexapod"]:
        return None
    last[h.name] = h.top.copy()
    return h.name, (f"{h.name}: guided to {np.round(h.top[:3], 4).tolist()} m (margin "
                    f"{h.margin(h.top):.4f})")
