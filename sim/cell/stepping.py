"""Time stepping of the simulated cell: the kinematic fast path, the dynamic steps and the
limit checks after every physics step (see :mod:`sim.cell.core` for the design).

Functions of a :class:`~sim.cell.core.CellCore`; the core's ``advance`` and
``hexapod_margin`` delegate here.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pybullet as p
from numpy.typing import NDArray

from sim.bullet_fields import JointState
from sim.hexapod.geometry import HexapodGeometry
from sim.hexapod.kinematics import check_pose, leg_lengths, limit_margins

from .state import HexapodModel, Telemetry

if TYPE_CHECKING:
    from .core import CellCore

FloatArray = NDArray[np.float64]

ARM, RAIL, TABLE = "arm", "rail", "table"
#: Deviation of a braked part from its held position that counts as being dragged.
DRAG_POSITION = 1e-3   # m
DRAG_ANGLE = 2e-3      # rad
#: A dynamic motion ends when the joints are within SETTLE_ERROR [rad] of the last sample and
#: slower than SETTLE_SPEED [rad/s], at most SETTLE_TIMEOUT [s] after the trajectory's end.
SETTLE_ERROR = 2e-4
SETTLE_SPEED = 0.01
SETTLE_TIMEOUT = 0.5
#: Distance from a hard rail end at which a push counts as hitting the end stop [m].
END_STOP = 2e-3
#: Plate motion bound below which a reported hexapod margin is reused (m or rad).
MARGIN_REUSE = 2e-3
#: Decimation of the recorded leg lengths (telemetry only; the limit check runs every step).
LEG_RECORD_EVERY = 5


def advance(core: CellCore, dt: float) -> None:
    """Let ``dt`` seconds of cell time pass (module docstring)."""
    end = core.time + float(dt)
    if core.stepping_dynamic:
        h = core.world.time_step
        if not core._dynamic_configured:
            core.configure_motors()
            core._dynamic_configured = True
        while core.time + 0.5 * h <= end and core.stepping_dynamic:
            dynamic_step(core, h)
        if not core.stepping_dynamic:
            core._dynamic_configured = False
            kinematic_advance(core, end)
            core.time = end
    else:
        core._dynamic_configured = False
        kinematic_advance(core, end)
        core.time = end
    for tm in core.timed:
        tm.advance(core.time)
    core.timed = [tm for tm in core.timed if tm.running]

def kinematic_advance(core: CellCore, end: float) -> None:
    m = core.motion
    if m is None or not m.running:
        return
    el = end - m.start
    if m.collide_at is not None and el >= m.collide_at * m.duration:
        q, _ = m.trajectory.sample(m.collide_at * m.duration)
        core.reset_arm(q)
        core.follow_attachments()
        core.time = end
        core.protective_stop("collision: contact force above the threshold during the arm "
                             "motion (injected fault); move the arm clear and reset the "
                             "protective stop", fault="collision")
        return
    q, qd = m.trajectory.sample(el)
    core.qd_kin = qd
    core.qdd_kin = m.trajectory.acceleration(el)
    core.reset_arm(q, qd)
    core.follow_attachments()
    m.update_progress(end)
    if el >= m.duration - 1e-12:
        core.qd_kin = np.zeros(7)
        core.qdd_kin = np.zeros(7)
        core.reset_arm(q)
        m.succeed()
        core.emit(ARM, "motion_done", f"arm: {m.kind} motion done", duration=m.duration)

def dynamic_step(core: CellCore, h: float) -> None:
    t = core.time + h
    m = core.motion
    robot = core.robot
    cid = core.cid
    moving = m is not None and m.running
    if moving:
        q_t, qd_t = m.trajectory.sample(t - m.start)  # type: ignore[union-attr]
        core.arm_targets(q_t, qd_t)
    core.world.step()
    core.time = t
    if core.tool_on_flange:
        core.follow_attachments()
    states = [JointState.of(r) for r in p.getJointStates(robot.body_id, core.arm_joints,
                                                         physicsClientId=cid)]
    qd = np.array([st.velocity for st in states])
    tau = np.array([st.applied_motor_torque for st in states])
    core.last_tau = tau
    rail = JointState.of(p.getJointState(robot.body_id, core.scene.carriage_joint,
                                         physicsClientId=cid)).position
    table = JointState.of(p.getJointState(core.scene.table, core.scene.table_joint,
                                          physicsClientId=cid)).position
    tel = core.telemetry
    if tel is not None:
        tel.t.append(t)
        tel.tau.append(tau)
        tel.rail.append(rail)
        tel.table.append(table)
    if check_step(core, qd, tau, rail, table, moving, tel):
        return
    if m is not None and m.running:
        m.update_progress(t)
        if m.collide_at is not None and m.progress >= m.collide_at:
            core.protective_stop("collision: contact force above the threshold during the "
                                 "arm motion (injected fault)", fault="collision")
        elif t - m.start >= m.duration - 1e-9:
            q = np.array([st.position for st in states])
            err = float(np.max(np.abs(q - m.trajectory.q[-1])))
            if (err < SETTLE_ERROR and float(np.max(np.abs(qd))) < SETTLE_SPEED) or \
                    t - m.start >= m.duration + SETTLE_TIMEOUT:
                m.succeed()
                core.emit(ARM, "motion_done", f"arm: {m.kind} motion done (settled to "
                          f"{err:.1e} rad after {t - m.start - m.duration:.2f} s)",
                          duration=m.duration, tracking_error=err)

def check_step(core: CellCore, qd: FloatArray, tau: FloatArray, rail: float, table: float,
                moving: bool, tel: Telemetry | None) -> bool:
    """Limit checks after one physics step; True when a protective stop was raised."""
    over = np.abs(tau) - core.effort
    if over.max() > 0.0:
        k = int(np.argmax(over))
        core.protective_stop(
            f"torque limit: joint {k + 1} reached |tau| = {abs(tau[k]):.1f} N m > "
            f"{core.effort[k]:.1f} N m; slow the motion down", joint=k + 1,
            tau=float(tau[k]), limit=float(core.effort[k]))
        return True
    vover = np.abs(qd) - core.vmax
    if vover.max() > 0.0:
        k = int(np.argmax(vover))
        core.protective_stop(f"velocity limit: joint {k + 1} at {abs(qd[k]):.2f} rad/s > "
                             f"{core.vmax[k]:.2f} rad/s", joint=k + 1)
        return True
    if moving and core.locked and core.attached and core.part_fixed(core.attached):
        core.protective_stop(f"the arm would drag {core.attached}, whose brakes are "
                             f"engaged; stopped", device=core.attached)
        return True
    if core.rail_brakes:
        if abs(rail - core.rail_hold) > DRAG_POSITION:
            core.protective_stop(f"rail carriage dragged {1000 * (rail - core.rail_hold):.1f}"
                                 f" mm with its brakes engaged", device=RAIL)
            return True
    elif moving and (rail < END_STOP or rail > core.rail_length - END_STOP):
        core.protective_stop(f"rail end stop reached at {rail:.3f} m (travel [0, "
                             f"{core.rail_length}] m)", device=RAIL, position=rail)
        return True
    if core.table_plungers and abs(table - core.table_hold) > DRAG_ANGLE:
        core.protective_stop("table turned with its plungers engaged", device=TABLE)
        return True
    for name, h in core.hexapods.items():
        if not h.brakes and check_hexapod(core, name, h, tel):
            return True
    return False

def check_hexapod(core: CellCore, name: str, h: HexapodModel, tel: Telemetry | None) -> bool:
    """Leg-length, joint-angle and top-rotation limits of a released hexapod, this step.

    Exact and conservative: the full :func:`~sim.hexapod.kinematics.limit_margins` is
    evaluated whenever the plate may have used up half of the last margins. Since the
    last evaluation at pose (R0, t0), a leg's length changed by at most
    ``b = |t - t0| + r_t theta`` (r_t the largest top-joint radius, theta the rotation
    angle between R and R0), a leg's direction by at most ``arcsin(b / d) <= pi b / (2
    d_min)`` and so every joint angle and the top rotation by at most
    ``pi b / (2 d_min) + theta``; if both bounds are below half the margins, no limit can
    have been crossed and the step passes without the full evaluation.
    """
    g = h.bodies.geometry
    T = core.top2base(name)
    last = h.last_check
    if last is not None:
        T0, m_len, m_ang = last
        cos = (float(np.trace(T0[:3, :3].T @ T[:3, :3])) - 1.0) / 2.0
        theta = float(np.arccos(min(max(cos, -1.0), 1.0)))
        b = float(np.linalg.norm(T[:3, 3] - T0[:3, 3])) + h.top_radius * theta
        if b < 0.5 * m_len and 0.5 * np.pi * b / g.leg_length[0] + theta < 0.5 * m_ang:
            record_legs(core, name, g, T, tel, None)
            return False
    margins = limit_margins(g, T)
    m_len = min(float(margins["leg_min"]), float(margins["leg_max"]))
    m_ang = min(float(margins["base_angle"]), float(margins["top_angle"]),
                float(margins["top_rotation"]))
    h.last_check = (T, m_len, m_ang)
    h.n_full_checks += 1
    worst = min(m_len, m_ang)
    record_legs(core, name, g, T, tel, worst)
    if worst < 0.0:
        v = check_pose(g, T)[0]
        core.protective_stop(f"{name}: {v.describe()}", device=name, margin=worst)
        return True
    return False

def record_legs(core: CellCore, name: str, g: HexapodGeometry, T: FloatArray,
                 tel: Telemetry | None, worst: float | None) -> None:
    """Leg lengths for the plots: every full check and every LEG_RECORD_EVERY-th step."""
    if tel is None or (worst is None and core.world.n_steps % LEG_RECORD_EVERY):
        return
    tel.legs.setdefault(name, []).append(leg_lengths(g, T))
    tel.leg_t.setdefault(name, []).append(core.time)
    if worst is not None:
        tel.min_margin[name] = min(tel.min_margin.get(name, np.inf), worst)

def hexapod_margin(core: CellCore, name: str) -> tuple[FloatArray, float]:
    """Leg lengths (6,) and the smallest limit margin of hexapod ``name``.

    Exact (:func:`~sim.hexapod.kinematics.limit_margins`) whenever the plate moved by more
    than MARGIN_REUSE since the last evaluation (the bound of :func:`check_hexapod`); in
    between, the last exact margin minus that bound: a conservative lower bound at most
    MARGIN_REUSE below the exact value, so a monitor polling every tick stays cheap (the
    leg lengths are then the last evaluated ones, within the bound).
    """
    h = core.hexapods[name]
    g = h.bodies.geometry
    T = core.top2base(name)
    cache = h.margin_cache
    if cache is not None:
        bound = motion_bound(cache[0], T, h)
        if bound < MARGIN_REUSE:
            return cache[1], cache[2] - bound
    margins = limit_margins(g, T)
    out = (leg_lengths(g, T), min(float(np.min(v)) for v in margins.values()))
    h.margin_cache = (T, out[0], out[1])
    return out

def motion_bound(T0: FloatArray, T: FloatArray, h: HexapodModel) -> float:
    """Bound on how much any leg length or joint angle changed from T0 to T (m or rad)."""
    cos = (float(np.trace(T0[:3, :3].T @ T[:3, :3])) - 1.0) / 2.0
    theta = float(np.arccos(min(max(cos, -1.0), 1.0)))
    b = float(np.linalg.norm(T[:3, 3] - T0[:3, 3])) + h.top_radius * theta
    return max(b, 0.5 * np.pi * b / h.bodies.geometry.leg_length[0] + theta)
