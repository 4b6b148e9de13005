"""Time stepping of the simulated cell: the kinematic fast path and the dynamic steps.

Time passes only in :meth:`Stepper.advance` (called by :class:`~sim.cell.clock.SimClock`).
Two modes, chosen at every advance:

* **kinematic** (the fast path): nothing passive is free, i.e. the tool changer holds nothing,
  a tool, or a part whose brakes/plungers are engaged (then the arm may not move at all,
  interlock 6). The arm is played back along its trajectory with ``resetJointState`` at the
  end of each advance (tools and held parts follow the tool frame); no physics step, since no
  contact is possible (the scene has no contacts) and nothing can fall. Torques reported are
  Pinocchio's RNEA of the commanded motion (model-based, like a robot's torque estimate).
* **dynamic**: the tool changer is latched onto a passive part whose brakes or plungers are
  released (rail carriage, table top, hexapod top plate; :attr:`sim.cell.parts.Latch.dynamic`).
  Full PyBullet dynamics at the fixed step ``physics.time_step`` (default 10 ms, 20 solver
  iterations, global ERP 0.8; chosen with the step study of ``bench/bench_sim.py``: the rail
  push ends within 0.2 mm of the 5 ms result at twice the speed). The arm's joint motors track
  the trajectory (position + velocity targets, gains 1.0/1.0, torques capped at 1.5x the
  datasheet so that the limit check sees an excess); the latch is a ``JOINT_FIXED``
  constraint with ``latch.max_force``; the passive part moves only because the arm moves it; a
  motion ends when the joints settled on its last sample. After **every** physics step: the
  arm's joint torques and velocities against the datasheet limits
  (:meth:`~sim.cell.core.CellCore.arm_limit_stop`), the latched part against being dragged
  (:meth:`~sim.cell.parts.Latch.check_after_step`), and every braked part's own check
  (:meth:`~sim.cell.parts.BrakedPart.check_after_step`: the rail's drag and end stops, the
  table's drag, a released hexapod's leg lengths, joint angles and top rotation with an exact
  conservative bound per step); any violation is a :class:`~engine.errors.ProtectiveStop`
  (the motion FAILS, the arm holds, the brakes engage).
"""

from __future__ import annotations

import numpy as np
import pybullet as p
from numpy.typing import NDArray

from engine.interlocks import ARM
from sim.bullet_fields import JointState

from .core import CellCore
from .parts import StepInfo
from .recording import Telemetry

#: A dynamic motion ends when the joints are within SETTLE_ERROR [rad] of the last sample and
#: slower than SETTLE_SPEED [rad/s], at most SETTLE_TIMEOUT [s] after the trajectory's end.
SETTLE_ERROR = 2e-4
SETTLE_SPEED = 0.01
SETTLE_TIMEOUT = 0.5

FloatArray = NDArray[np.float64]


class Stepper:
    """Advances a :class:`~sim.cell.core.CellCore`'s time (module docstring).

    Parameters
    ----------
    core : CellCore

    Attributes
    ----------
    telemetry : Telemetry or None
        The recording in progress: every dynamic step appends to it.
    """

    def __init__(self, core: CellCore) -> None:
        self._core = core
        self._configured = False
        self._step = StepInfo()
        self.telemetry: Telemetry | None = None

    @property
    def n_steps(self) -> int:
        """Physics steps taken so far."""
        return self._core.world.n_steps

    def advance(self, dt: float) -> None:
        """Let ``dt`` seconds of cell time pass (module docstring)."""
        core = self._core
        end = core.time + float(dt)
        if core.stepping_dynamic:
            h = core.world.time_step
            if not self._configured:
                core.configure_motors()
                self._configured = True
            while core.time + 0.5 * h <= end and core.stepping_dynamic:
                self._dynamic_step(h)
            if not core.stepping_dynamic:
                self._configured = False
                self._kinematic(end)
                core.time = end
        else:
            self._configured = False
            self._kinematic(end)
            core.time = end
        for tm in core.timed:
            tm.advance(core.time)
        core.timed = [tm for tm in core.timed if tm.running]

    def _kinematic(self, end: float) -> None:
        core = self._core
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

    def _dynamic_step(self, h: float) -> None:
        core = self._core
        parts = core.parts
        t = core.time + h
        m = core.motion
        moving = m is not None and m.running
        if moving:
            q_t, qd_t = m.trajectory.sample(t - m.start)  # type: ignore[union-attr]
            core.arm_targets(q_t, qd_t)
        core.world.step()
        core.time = t
        if parts.rack.mounted is not None:
            parts.rack.follow()
        states = [JointState.of(r) for r in p.getJointStates(core.robot.body_id, core.arm_joints,
                                                             physicsClientId=core.cid)]
        qd = np.array([st.velocity for st in states])
        tau = np.array([st.applied_motor_torque for st in states])
        core.last_tau = tau
        rail, table = parts.rail, parts.table
        rail.measure()
        table.measure()
        tel = self.telemetry
        if tel is not None:
            tel.t.append(t)
            tel.tau.append(tau)
            tel.rail.append(rail.measured)
            tel.table.append(table.measured)
        if self._check(qd, tau, moving, tel):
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

    def _check(self, qd: FloatArray, tau: FloatArray, moving: bool,
               tel: Telemetry | None) -> bool:
        """The checks after one physics step, in order: the arm's limits (velocities ``qd``
        (7,) [rad/s], torques ``tau`` (7,) [N m]), the latched part dragged, each braked part's
        own; True when a protective stop was raised."""
        core = self._core
        step = self._step
        step.time = core.time
        step.n_steps = core.world.n_steps
        step.moving = moving
        step.telemetry = tel
        stop = core.arm_limit_stop(qd, tau)
        if stop is None:
            stop = core.latch.check_after_step(step)
        if stop is None:
            for part in core.parts.braked:
                stop = part.check_after_step(step)
                if stop is not None:
                    break
        if stop is None:
            return False
        core.protective_stop(stop.reason, stop.device, **stop.data)
        return True
