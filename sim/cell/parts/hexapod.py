"""A passive hexapod fixture (thesis 2.1.4.3): its top plate, leg brakes, limits and legs.

The top plate is a free single-link body (:mod:`sim.cell.scene`). Engaged leg brakes are a
fixed constraint of the plate to the world; released, the legs carry no load, and the plate
moves only with the arm latched onto it. The leg lengths, joint angles and top rotation
follow from the plate pose (:mod:`sim.hexapod.kinematics`) and are checked after every
physics step while the plate is free (:meth:`HexapodModel.check_after_step`); the leg visuals
are placed from the plate pose before rendering (:meth:`HexapodModel.update_legs`).

Hand guiding (thesis 3.2), latched onto the top plate with the leg brakes released: the plate
follows the flange, the full 6-DoF nudge (the coupling translates by ``[dx, dy, dz]`` and turns
by the rotation vector ``[rx, ry, rz]`` about its own origin, world axes). Before anything
moves, the path of the plate from its pose now to the new pose is checked densely
(:meth:`HexapodModel.guide_step`: every leg length, joint angle and the top rotation of
:func:`~sim.hexapod.kinematics.limit_margins`, the limits (3.7) the per-step check watches,
bounded from the slack at the start when the nudge cannot come near a limit, else sampled no
more than GUIDE_RESOLUTION apart); a nudge that leaves a limit anywhere along it is refused by
rule 10 (:func:`engine.interlocks.check_guided_nudge`), naming the leg and the limit. (A
straight line between two admissible plate poses can leave the limits in between, thesis
3.2.1, Fig. 3.4; the end pose alone is not enough.)
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from engine.interlocks import LimitMargin, PassivePart, hexapod_part
from engine.ports import HexapodState
from sim.conventions import pose7_from_transform, transform_from_pose7
from sim.hexapod.kinematics import check_pose, leg_lengths, limit_margins
from skills.rotations import matrix_from_compact_axis_angle

from ..scene import HexapodBodies
from ..world import BulletWorld
from .base import BrakedPart, GuideStep, StepInfo, Stop
from .latch import Latch

FloatArray = NDArray[np.float64]

#: Force cap of the brake constraint [N].
BRAKE_FORCE = 1e6
#: Plate motion bound below which a reported margin is reused (m or rad).
MARGIN_REUSE = 2e-3
#: Decimation of the recorded leg lengths (telemetry only; the limit check runs every step).
LEG_RECORD_EVERY = 5
#: Largest change of any leg length or joint angle between two samples of the dense check of
#: a guiding nudge (:func:`motion_bound`) [m or rad].
GUIDE_RESOLUTION = 2e-4
#: Plate motion between two "guided" device events [m] (or its rotation [rad]).
GUIDE_EVENT_STEP = 5e-3


def rotation_angle(T0: FloatArray, T: FloatArray) -> float:
    """Angle [rad] of the rotation between the orientations of two (4, 4) poses."""
    cos = (float(np.trace(T0[:3, :3].T @ T[:3, :3])) - 1.0) / 2.0
    return float(np.arccos(min(max(cos, -1.0), 1.0)))


def motion_bound(T0: FloatArray, T: FloatArray, top_radius: float, d_min: float) -> float:
    """Bound on how much any leg length or joint angle changed from T0 to T (m or rad).

    Parameters
    ----------
    T0, T : ndarray, shape (4, 4)
        Two top-plate poses in the hexapod's base frame.
    top_radius : float
        Largest distance of a top joint from the plate centre [m].
    d_min : float
        Shortest leg length [m].

    Returns
    -------
    float
        ``max(b, pi b / (2 d_min) + theta)`` with ``b = |t - t0| + top_radius theta`` (see
        :meth:`HexapodModel.check_after_step`).
    """
    theta = rotation_angle(T0, T)
    b = float(np.linalg.norm(T[:3, 3] - T0[:3, 3])) + top_radius * theta
    return max(b, 0.5 * np.pi * b / d_min + theta)


class HexapodModel(BrakedPart):
    """One hexapod: its plate, brakes (and brake constraint), limit checks and leg visuals.

    Parameters
    ----------
    world : BulletWorld
    bodies : HexapodBodies
        Its geometry, base pose, plate and leg bodies (:func:`sim.cell.scene.build_scene`).
    """

    kind = "hexapod"

    def __init__(self, world: BulletWorld, bodies: HexapodBodies) -> None:
        super().__init__(bodies.name, bodies.name)
        self._world = world
        self.bodies = bodies
        self.geometry = bodies.geometry
        self.coupling2plate = bodies.coupling2plate
        self._coupling2plate_pose = pose7_from_transform(bodies.coupling2plate)
        #: The fixed constraint of the engaged brakes (None while released).
        self.brake_constraint: int | None = None
        #: (top2base, length margin, angle margin) of the last full limit evaluation.
        self.last_check: tuple[FloatArray, float, float] | None = None
        #: How many full limit evaluations the per-step check made.
        self.n_full_checks = 0
        #: (top2base, leg lengths, min margin) of the last reported state.
        self.margin_cache: tuple[FloatArray, FloatArray, float] | None = None
        #: (top2base, length slack, angle slack) at the end of the last guiding nudge: lower
        #: bounds the next nudge starts from (:meth:`guide_step`).
        self.guide_cache: tuple[FloatArray, float, float] | None = None
        #: Plate pose (4, 4) of the last "guided" event (None: none since the release).
        self.guided_at: FloatArray | None = None
        #: Largest distance of a top joint from the plate centre [m].
        self.top_radius = float(np.max(np.linalg.norm(self.geometry.top_joints, axis=1)))

    # ------------------------------------------------------------ the plate
    def plate2world(self) -> FloatArray:
        """(4, 4) world pose of the top plate."""
        return self._world.base_transform(self.bodies.plate)

    def top2base(self) -> FloatArray:
        """(4, 4) top-plate pose in the hexapod's base frame."""
        return self.bodies.world2base @ self.plate2world()

    def plate_pose(self) -> FloatArray:
        """World pose (7,) of the top plate."""
        return self._world.base_pose(self.bodies.plate)

    def margin(self) -> tuple[FloatArray, float]:
        """Leg lengths (6,) and the smallest limit margin.

        Exact (:func:`~sim.hexapod.kinematics.limit_margins`) whenever the plate moved by more
        than MARGIN_REUSE since the last evaluation (:func:`motion_bound`); in between, the
        last exact margin minus that bound: a conservative lower bound at most MARGIN_REUSE
        below the exact value, so a monitor polling every tick stays cheap (the leg lengths
        are then the last evaluated ones, within the bound).
        """
        g = self.geometry
        T = self.top2base()
        cache = self.margin_cache
        if cache is not None:
            bound = motion_bound(cache[0], T, self.top_radius, g.leg_length[0])
            if bound < MARGIN_REUSE:
                return cache[1], cache[2] - bound
        margins = limit_margins(g, T)
        out = (leg_lengths(g, T), min(float(np.min(v)) for v in margins.values()))
        self.margin_cache = (T, out[0], out[1])
        return out

    def state(self) -> HexapodState:
        """Brakes, top-plate pose, leg lengths and the smallest limit margin."""
        legs, margin = self.margin()
        return HexapodState(self.name, self.engaged, self.plate_pose(), legs, margin)

    # ------------------------------------------------------------ the coupling
    def coupling2world(self) -> FloatArray:
        """(4, 4) world pose of the top-plate coupling."""
        return self.plate2world() @ self.coupling2plate

    def coupling_pose(self) -> FloatArray:
        """Pose (7,) of the top-plate coupling (PyBullet's transform arithmetic)."""
        return self._world.compose(self.plate_pose(), self._coupling2plate_pose)

    def passive_part(self) -> PassivePart:
        """The leg brakes."""
        return hexapod_part(self.name, self.engaged)

    def attach(self, latch: Latch, target2world: FloatArray) -> None:
        """The tool frame is joined to the top plate."""
        latch.fix((self.bodies.plate, -1), target2world)

    # ------------------------------------------------------------ brakes
    def engage(self) -> None:
        """Engage the leg brakes: the plate is fixed to the world where it is."""
        if self.brake_constraint is None:
            self.brake_constraint = self._world.fix((self.bodies.plate, -1), None,
                                                    self.plate2world(), BRAKE_FORCE)
        self.engaged = True

    def release(self) -> None:
        """Release the leg brakes (the next step's limit check evaluates in full)."""
        if self.brake_constraint is not None:
            self._world.remove_constraint(self.brake_constraint)
            self.brake_constraint = None
        self.engaged = False
        self.last_check = None
        self.guide_cache = None
        self.guided_at = self.plate2world()

    def check_after_step(self, step: StepInfo) -> Stop | None:
        """Leg-length, joint-angle and top-rotation limits of the released plate, this step.

        Exact and conservative: the full :func:`~sim.hexapod.kinematics.limit_margins` is
        evaluated whenever the plate may have used up half of the last margins. Since the
        last evaluation at pose (R0, t0), a leg's length changed by at most
        ``b = |t - t0| + r_t theta`` (r_t the largest top-joint radius, theta the rotation
        angle between R and R0), a leg's direction by at most ``arcsin(b / d) <= pi b / (2
        d_min)`` and so every joint angle and the top rotation by at most
        ``pi b / (2 d_min) + theta``; if both bounds are below half the margins, no limit can
        have been crossed and the step passes without the full evaluation.
        """
        if self.engaged:
            return None
        g = self.geometry
        T = self.top2base()
        last = self.last_check
        if last is not None:
            T0, m_len, m_ang = last
            theta = rotation_angle(T0, T)
            b = float(np.linalg.norm(T[:3, 3] - T0[:3, 3])) + self.top_radius * theta
            if b < 0.5 * m_len and 0.5 * np.pi * b / g.leg_length[0] + theta < 0.5 * m_ang:
                self._record_legs(T, step, None)
                return None
        margins = limit_margins(g, T)
        m_len = min(float(margins["leg_min"]), float(margins["leg_max"]))
        m_ang = min(float(margins["base_angle"]), float(margins["top_angle"]),
                    float(margins["top_rotation"]))
        self.last_check = (T, m_len, m_ang)
        self.n_full_checks += 1
        worst = min(m_len, m_ang)
        self._record_legs(T, step, worst)
        if worst < 0.0:
            v = check_pose(g, T)[0]
            return Stop(f"{self.name}: {v.describe()}", self.name, {"margin": worst})
        return None

    # ------------------------------------------------------------ guiding
    def guide_step(self, twist: FloatArray) -> GuideStep:
        """The plate follows the flange (module docstring); the limit is the smallest slack
        along the plate's path.

        Along the nudge the coupling moves by at most ``|d|`` and turns by ``theta = |r|``, so
        the plate origin moves by at most ``b = |d| + |o| theta`` (``o`` the plate origin seen
        from the coupling) and, as in :meth:`check_after_step`, every leg length changes by at
        most ``b + r_t theta`` and every joint angle and the top rotation by at most ``pi (b +
        r_t theta) / (2 d_min) + theta``. When the slack at the start exceeds both bounds no
        limit can be reached and the nudge passes without sampling (the slack reported is the
        bounded one); otherwise the path is sampled every GUIDE_RESOLUTION of that bound,
        :func:`~sim.hexapod.kinematics.limit_margins` is evaluated at every sample and the
        smallest slack less half a sample step is reported (no slack can drop more between
        two samples), so the report never exceeds the true slack along the nudge.

        Parameters
        ----------
        twist : ndarray, shape (6,)
            ``[dx, dy, dz, rx, ry, rz]`` of the coupling (world, m and rad).
        """
        g = self.geometry
        world, plate = self._world, self.bodies.plate
        pose0 = world.base_pose(plate)
        plate0 = self.plate2world()
        c0 = plate0 @ self.coupling2plate
        plate2coupling = np.linalg.inv(self.coupling2plate)
        world2base = self.bodies.world2base
        c1 = c0.copy()
        c1[:3, 3] += twist[:3]
        c1[:3, :3] = matrix_from_compact_axis_angle(twist[3:]) @ c0[:3, :3]
        top0, top1 = world2base @ plate0, world2base @ c1 @ plate2coupling
        theta = float(np.linalg.norm(twist[3:]))
        b = (float(np.linalg.norm(twist[:3]))
             + (float(np.linalg.norm(plate2coupling[:3, 3])) + self.top_radius) * theta)
        b_angle = 0.5 * np.pi * b / g.leg_length[0] + theta
        m_len, m_ang = self._guide_margins(top0)
        if b < m_len and b_angle < m_ang:
            limit = (LimitMargin(f"{self.name} leg lengths", m_len - b, "m")
                     if m_len - b < m_ang - b_angle else
                     LimitMargin(f"{self.name} joint angles", m_ang - b_angle, "rad"))
            self.guide_cache = (top1, m_len - b, m_ang - b_angle)
        else:
            n = max(int(np.ceil(max(b, b_angle) / GUIDE_RESOLUTION)), 1)
            u = np.linspace(0.0, 1.0, n + 1)[1:]
            path = np.repeat(c0[None], n, axis=0)
            path[:, :3, 3] += u[:, None] * twist[:3]
            path[:, :3, :3] = matrix_from_compact_axis_angle(u[:, None] * twist[3:]) @ \
                c0[:3, :3]
            limit = self._worst_limit(world2base @ path @ plate2coupling,
                                      0.5 * max(b, b_angle) / n)
        pose1 = pose7_from_transform(c1 @ plate2coupling)

        def apply() -> None:
            world.set_base_pose(plate, pose1)
            self.last_check = None

        def undo() -> None:
            world.set_base_pose(plate, pose0)
            self.last_check = None
            self.guide_cache = None

        return GuideStep(limit, apply, undo)

    def _guide_margins(self, top2base: FloatArray) -> tuple[float, float]:
        """Length and angle slack (m, rad) at the plate pose ``top2base`` (4, 4): the cached
        lower bounds of the last nudge's end when the plate is still there (within
        MARGIN_REUSE, the :func:`motion_bound` subtracted), else evaluated."""
        cache = self.guide_cache
        if cache is not None:
            drift = motion_bound(cache[0], top2base, self.top_radius,
                                 self.geometry.leg_length[0])
            if drift < MARGIN_REUSE:
                return cache[1] - drift, cache[2] - drift
        return self._split(limit_margins(self.geometry, top2base), top2base)

    def _split(self, margins: dict[str, FloatArray], top2base: FloatArray
               ) -> tuple[float, float]:
        """(length slack, angle slack) of :func:`limit_margins` at one pose, cached."""
        m_len = float(min(margins["leg_min"], margins["leg_max"]))
        m_ang = float(min(margins["base_angle"], margins["top_angle"],
                          margins["top_rotation"]))
        self.guide_cache = (top2base, m_len, m_ang)
        return m_len, m_ang

    def _worst_limit(self, tops: FloatArray, between: float) -> LimitMargin:
        """The smallest slack over the path sampled at top-plate poses ``tops`` (N, 4, 4)
        (base frame), less ``between`` (the most any slack can drop between two samples), the
        leg and the limit named; caches the slack at the last pose."""
        g = self.geometry
        by_kind = limit_margins(g, tops)
        self._split({k: v[-1] for k, v in by_kind.items()}, tops[-1])
        margins = np.stack(list(by_kind.values()))
        n = int(np.argmin(np.min(margins, axis=0)))
        worst = float(np.min(margins[:, n]))
        v = max(check_pose(g, tops[n], tol=-worst - 1e-12), key=lambda v: v.excess)
        who = "top plate" if v.leg is None else f"leg {v.leg + 1}"
        unit: Literal["m", "rad"] = "m" if v.limit.startswith("leg") else "rad"
        margin = -v.excess - between
        reach = v.bound + margin if v.limit.endswith("_min") else v.bound - margin
        return LimitMargin(f"{self.name} {who} {v.limit}", margin, unit, reach, v.bound)

    def guided_event(self) -> str | None:
        """``"H1: guided to [x, y, z] m (margin 0.0123)"`` every GUIDE_EVENT_STEP of plate
        motion."""
        T = self.plate2world()
        last = self.guided_at
        if last is not None and float(np.linalg.norm(T[:3, 3] - last[:3, 3])) < \
                GUIDE_EVENT_STEP and rotation_angle(last, T) < GUIDE_EVENT_STEP:
            return None
        self.guided_at = T
        _, margin = self.margin()
        return (f"{self.name}: guided to {np.round(T[:3, 3], 4).tolist()} m (margin "
                f"{margin:.4f})")

    def _record_legs(self, T: FloatArray, step: StepInfo, worst: float | None) -> None:
        """Leg lengths for the plots: every full check and every LEG_RECORD_EVERY-th step."""
        tel = step.telemetry
        if tel is None or (worst is None and step.n_steps % LEG_RECORD_EVERY):
            return
        tel.legs.setdefault(self.name, []).append(leg_lengths(self.geometry, T))
        tel.leg_t.setdefault(self.name, []).append(step.time)
        if worst is not None:
            tel.min_margin[self.name] = min(tel.min_margin.get(self.name, np.inf), worst)

    # ------------------------------------------------------------ visuals
    def update_legs(self) -> None:
        """Place the telescoping leg visuals from the plate pose (before rendering)."""
        hb = self.bodies
        T = self.top2base()
        g = self.geometry
        tops = (T[:3, :3] @ g.top_joints.T).T + T[:3, 3]
        for k, (lower, upper) in enumerate(hb.legs):
            b = hb.base2world @ np.append(g.base_joints[k], 1.0)
            t = hb.base2world @ np.append(tops[k], 1.0)
            d = t[:3] - b[:3]
            z = d / np.linalg.norm(d)
            x = np.cross([0.0, 1.0, 0.0], z) if abs(z[1]) < 0.9 else np.cross([1, 0, 0], z)
            x = x / np.linalg.norm(x)
            R = np.column_stack([x, np.cross(z, x), z])
            Tl = np.eye(4)
            Tl[:3, :3] = R
            Tl[:3, 3] = b[:3]
            self._world.set_base_pose(lower, pose7_from_transform(Tl))
            Tl[:3, 3] = t[:3]
            self._world.set_base_pose(upper, pose7_from_transform(Tl))

    # ------------------------------------------------------------ persistence
    def to_state(self) -> dict[str, Any]:
        """``{"top2base": pose (7,), "brakes_engaged"}`` (:meth:`sim.cell.SimCell.sim_state`)."""
        return {"top2base": pose7_from_transform(self.top2base()).tolist(),
                "brakes_engaged": self.engaged}

    def restore_state(self, state: dict[str, Any]) -> None:
        """Put the plate into a :meth:`to_state` (KeyError, TypeError, ValueError when
        malformed)."""
        T = self.bodies.base2world @ transform_from_pose7(state["top2base"])
        if self.brake_constraint is not None:
            self._world.remove_constraint(self.brake_constraint)
            self.brake_constraint = None
        self._world.set_base_pose(self.bodies.plate, pose7_from_transform(T))
        if bool(state["brakes_engaged"]):
            self.engage()
        else:
            self.engaged = False
