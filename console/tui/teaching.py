"""Teaching logic behind the Teach screen (no Textual here; the screen only shows and asks).

* The wrist vocabulary (thesis 2.3.1, Fig. 2.12): switch 1 toggles gravity compensation,
  switch 2 locks/unlocks the tool changer, button A (blue) marks the current configuration,
  button B (green) toggles the tool changer's air. The console keys ``1``, ``2``, ``a``, ``b``
  and the real inputs go through the same :func:`apply_wrist`.
* A capture buffer: every mark and every recording with its time, tool and cell state, as
  Helping Hand's buffer table (review before commit).
* Saving a capture as a named skill (:func:`skill_from_capture`); the store never overwrites
  silently: the caller passes the version it replaces (``expected_version``).
"""

from __future__ import annotations

import datetime as dt
import itertools
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from engine.errors import BadInput, DeviceError
from engine.events import WristEvent, WristInput
from engine.ports import Cell
from engine.provenance import Provenance
from engine.store import Skill
from skills import ALDMP, DMP, SkillFamily
from skills.arclength import PAUSE_SPEED_FRACTION

from .cell_driver import CellSnapshot, Recording

FloatArray = NDArray[np.float64]

CaptureType = Literal["mark", "recording"]
#: Kinds a mark can be saved as (first is the default).
MARK_KINDS: tuple[str, ...] = ("joint_pose", "cartesian_pose")
#: Kinds a recording can be saved as (first is the default).
TRAJECTORY_KINDS: tuple[str, ...] = ("aldmp", "dmp", "family")
#: What each wrist input does, for the wrist panel and the help text.
WRIST_LABELS: dict[str, str] = {
    "switch1": "gravity compensation", "switch2": "tool changer lock",
    "button_a": "mark configuration", "button_b": "air",
}
#: Shortest recording that can be fitted [s] (Helping Hand rejects holds under 1 s).
MIN_RECORDING_S = 0.5
_ids = itertools.count(1)


@dataclass(frozen=True)
class Capture:
    """One entry of the capture buffer.

    Attributes
    ----------
    id : int
        Running number within this console.
    type : {"mark", "recording"}
    taken_at : str
        UTC ISO 8601 time.
    cell_time : float
        Cell clock [s] at the mark or at the start of the recording.
    tool : str
        Attached tool or part.
    q : ndarray, shape (n_joints,)
        Configuration at the mark (end of a recording).
    tool_pose : ndarray, shape (7,)
        Flange pose in the world frame at the mark (end of a recording).
    cell_state : dict
        Provenance cell state (tool, rail position, table index, hexapods).
    source, user : str
        Who took it: ``keyboard``/``wrist`` and the operator.
    t : ndarray, shape (K,), or None
        Sample times [s] of a recording, starting at 0.
    y : ndarray, shape (K, n_joints), or None
        Joint samples of a recording [rad].
    poses : ndarray, shape (K, 7), or None
        Flange poses of a recording.
    """

    id: int
    type: CaptureType
    taken_at: str
    cell_time: float
    tool: str
    q: FloatArray
    tool_pose: FloatArray
    cell_state: dict[str, Any] = field(default_factory=dict)
    source: str = "keyboard"
    user: str = ""
    t: FloatArray | None = None
    y: FloatArray | None = None
    poses: FloatArray | None = None

    @property
    def duration(self) -> float:
        """Length of a recording [s] (0 for a mark)."""
        return 0.0 if self.t is None or self.t.size == 0 else float(self.t[-1] - self.t[0])

    def summary(self) -> str:
        """One line for the buffer table."""
        if self.type == "mark":
            p = self.tool_pose
            return f"mark [{p[0]:.2f} {p[1]:.2f} {p[2]:.2f}]"
        n = 0 if self.t is None else self.t.size
        return f"rec {self.duration:.1f} s {n} smp"


def _utc_now() -> str:
    return dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def capture_from_snapshot(snap: CellSnapshot, *, source: str, user: str) -> Capture:
    """A mark of the configuration in ``snap`` (wrist button A)."""
    return Capture(id=next(_ids), type="mark", taken_at=_utc_now(), cell_time=snap.time,
                   tool=snap.attached, q=snap.q.copy(), tool_pose=snap.tool_pose.copy(),
                   cell_state=snap.cell_state(), source=source, user=user)


def capture_from_recording(rec: Recording, snap: CellSnapshot, *, source: str,
                           user: str) -> Capture:
    """A recording capture from the driver's samples (times shifted to start at 0).

    Raises
    ------
    BadInput
        Fewer than 3 samples or shorter than :data:`MIN_RECORDING_S`.
    """
    if len(rec.t) < 3 or rec.t[-1] - rec.t[0] < MIN_RECORDING_S:
        span = rec.t[-1] - rec.t[0] if rec.t else 0.0
        raise BadInput(f"the recording is too short ({len(rec.t)} samples, {span:.2f} s); "
                       f"record at least {MIN_RECORDING_S} s while guiding the arm")
    t = np.asarray(rec.t, dtype=float)
    return Capture(id=next(_ids), type="recording", taken_at=_utc_now(),
                   cell_time=float(t[0]), tool=snap.attached, q=np.asarray(rec.q[-1]),
                   tool_pose=np.asarray(rec.tool_pose[-1]), cell_state=snap.cell_state(),
                   source=source, user=user, t=t - t[0], y=np.vstack(rec.q),
                   poses=np.vstack(rec.tool_pose))


# -- wrist ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class WristOutcome:
    """What a wrist input did: ``ok`` False when the cell refused (interlock, fault)."""

    event: WristEvent
    ok: bool
    message: str
    mark: bool = False


def wrist_value(cell: Cell, which: WristInput) -> bool:
    """The state a press of ``which`` moves to (the opposite of the current one)."""
    if which == "switch1":
        return not cell.arm.state().gravity_compensation
    if which == "switch2":
        return not cell.tool_changer.state().locked
    if which == "button_b":
        return not cell.tool_changer.state().air
    return True


def apply_wrist(cell: Cell, event: WristEvent) -> WristOutcome:
    """Carry out one wrist input on the cell (runs on the cell driver's thread).

    ``event.value`` is the switch position asked for (True: on / locked); buttons toggle.
    Refusals are reported, never raised; the switch LEDs always show the real device state.
    """
    which = event.input
    try:
        if which == "switch1":
            cell.arm.set_gravity_compensation(event.value)
            msg = "gravity compensation " + ("on" if event.value else "off")
        elif which == "switch2":
            if event.value:
                cell.tool_changer.lock()
                attached = cell.tool_changer.state().attached
                msg = "tool changer locked" + (f" onto {attached}" if attached else "")
            else:
                cell.tool_changer.unlock()
                msg = "tool changer unlocked"
        elif which == "button_b":
            air = not cell.tool_changer.state().air
            cell.tool_changer.set_air(air)
            msg = "air " + ("on" if air else "off")
        else:
            return WristOutcome(event, True, "configuration marked", mark=True)
        ok = True
    except DeviceError as exc:
        ok, msg = False, f"refused: {exc}"
    _sync_leds(cell)
    return WristOutcome(event, ok, msg)


def _sync_leds(cell: Cell) -> None:
    try:
        cell.wrist.set_led("switch1", bool(cell.arm.state().gravity_compensation))
        tc = cell.tool_changer.state()
        cell.wrist.set_led("switch2", bool(tc.locked))
        cell.wrist.set_led("button_b", bool(tc.air))
    except DeviceError:
        pass


# -- saving ---------------------------------------------------------------------------------
def remove_pauses(t: FloatArray, y: FloatArray, speed_fraction: float = PAUSE_SPEED_FRACTION
                  ) -> tuple[FloatArray, FloatArray, float]:
    """Cut the standstills out of a keyboard-guided demonstration.

    Guiding from the keyboard moves in presses, with the arm at rest between them; the AL-DMP
    needs a regular curve (3.3.1, no interior pauses). Every sample interval whose speed is
    below ``speed_fraction`` of the peak is removed and the later samples are shifted back in
    time, so the motion keeps its speeds and loses only the waits.

    Parameters
    ----------
    t : ndarray, shape (K,)
        Strictly increasing times [s].
    y : ndarray, shape (K, d)
        Samples.

    Returns
    -------
    t, y : ndarray
        The demonstration without standstills (t starts at 0).
    removed : float
        Seconds of standstill removed.
    """
    dt_ = np.diff(t)
    speed = np.linalg.norm(np.diff(y, axis=0), axis=1) / dt_
    peak = float(speed.max()) if speed.size else 0.0
    if peak <= 0.0:
        return t - t[0], y, 0.0
    moving = speed > speed_fraction * peak
    keep = np.concatenate([[True], moving])
    new_t = np.concatenate([[0.0], np.cumsum(np.where(moving, dt_, 0.0))])[keep]
    return new_t, y[keep], float(np.sum(dt_[~moving]))


def default_kind(capture: Capture) -> str:
    """Default skill kind of a capture: joint pose for a mark, AL-DMP for a recording."""
    return MARK_KINDS[0] if capture.type == "mark" else TRAJECTORY_KINDS[0]


def kinds_for(capture: Capture) -> tuple[str, ...]:
    """Kinds a capture can be saved as."""
    return MARK_KINDS if capture.type == "mark" else TRAJECTORY_KINDS


def demonstration_of(capture: Capture, kind: str = "aldmp") -> dict[str, Any] | None:
    """The demonstration ``{"columns", "t", "y"}`` a recording is fitted from (standstills
    removed for AL-DMPs, see :func:`remove_pauses`); None for a mark."""
    if capture.t is None or capture.y is None:
        return None
    t, y = capture.t, capture.y
    if kind == "aldmp":
        t, y, _ = remove_pauses(t, y)
    cols = [f"q{i + 1}" for i in range(y.shape[1])]
    return {"columns": cols, "t": t.tolist(), "y": y.tolist()}


def skill_from_capture(capture: Capture, name: str, kind: str, *, robot: str = "",
                       family_members: list[Capture] | None = None) -> Skill:
    """Fit (for trajectories) and package a capture as a :class:`Skill` named ``name``.

    Parameters
    ----------
    capture : Capture
    name : str
    kind : str
        One of :func:`kinds_for` ``(capture)``.
    robot : str
        Robot model for the provenance.
    family_members : list of Capture, optional
        For ``family``: the recordings that make the family (the selected one included), at
        least 2; each one's query is the final flange position ``[x, y, z]`` [m] (3.63).

    Raises
    ------
    BadInput
        Unknown kind for this capture, or too few recordings for a family.
    """
    if kind not in kinds_for(capture):
        raise BadInput(f"a {capture.type} can be saved as {list(kinds_for(capture))}, "
                       f"not {kind!r}")
    prov = Provenance.now("teach", robot=robot,
                          cell_state={**capture.cell_state, "captured_at": capture.taken_at,
                                      "capture_source": capture.source})
    if kind == "joint_pose":
        return Skill(name, kind, {"q": capture.q.tolist()}, prov)
    if kind == "cartesian_pose":
        pose = capture.tool_pose.copy()
        pose[3:] /= np.linalg.norm(pose[3:])
        return Skill(name, kind, {"pose": pose.tolist()}, prov)
    if capture.t is None or capture.y is None:
        raise BadInput(f"capture {capture.id} has no samples to fit")
    if kind == "aldmp":
        t, y, _ = remove_pauses(capture.t, capture.y)
        return Skill.from_object(name, ALDMP.fit(t, y), provenance=prov)
    if kind == "dmp":
        return Skill.from_object(name, DMP.fit(capture.t, capture.y), provenance=prov)
    members = [c for c in (family_members or []) if c.type == "recording"]
    if capture not in members:
        members.insert(0, capture)
    if len(members) < 2:
        raise BadInput("a skill family needs at least 2 recordings in the capture buffer "
                       "(record the motion again towards other goals, then save as family)")
    demos = [remove_pauses(c.t, c.y)[:2] for c in members if c.t is not None and c.y is not None]
    queries = np.array([c.tool_pose[:3] for c in members])
    fam = SkillFamily.fit(demos, queries, kind="aldmp")
    return Skill.from_object(name, fam, provenance=prov)
