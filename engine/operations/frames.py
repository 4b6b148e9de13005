"""Component frames: nominal (as installed, from the cell) or calibrated (versioned in the
store, every replaced calibration kept in the history), thesis 3.2.

A frame is the pose ``[x, y, z, qw, qx, qy, qz]`` (world frame, metres, unit quaternion) of a
component's coupling. The cell starts from the nominal frames of its configuration; calibration
by guidance (latch onto the coupling, read the flange pose) replaces one. Whichever way a frame
is calibrated, it is written here, in the store's versioned table ``frames``, and then set on
the cell (``cell.frames``):

* on the Teach screen (key ``c``: the pose of the flange latched onto the component):
  :meth:`CalibratedFrames.find` for the overwrite question, then :meth:`CalibratedFrames.put`
  with the version the operator agreed to replace, then :func:`apply_frame` on the cell;
* by the engine program :func:`engine.programs.calibrate_component` (a script, a job):
  :func:`calibrate_by_guidance` runs it with a ``store_frame`` that writes the store and then
  the cell, so the console's overwrite question and :func:`list_frames` see that calibration
  too. Whether the frame may be replaced is decided before the arm moves.

Design: the program stays a program over the ports and takes the callable that stores the
frame (default ``cell.frames.set``); the store is the engine's, so the operation passes one that
writes the store first. A store-backed ``ComponentFrames`` handed to the cell by the composition
would also work, but the cell lives in the cell server's process while the store belongs to the
workspace: keeping the write in the operation keeps the cell free of the store.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import BadInput, Conflict, NotFound, excerpt
from ..ports import Cell, ComponentFrames, check_frame_pose
from ..programs import calibrate_component
from ..programs.report import ProgramReport
from ..provenance import write_stamp
from ..store import Record, SkillStore, VersionedTable

FloatArray = NDArray[np.float64]
#: How a frame was calibrated: the Teach screen, the engine program, a behaviour state.
Method = Literal["teach", "program", "behaviour"]
METHODS: tuple[str, ...] = get_args(Method)
#: Versioned table of the calibrated frames.
FRAMES_TABLE = "frames"
#: Largest distance [m] and angle [rad] at which the cell's frame counts as the stored one.
SYNC_TOLERANCE = 1e-6


@dataclass(frozen=True)
class CalibratedFrame:
    """One stored calibration of a component frame.

    Attributes
    ----------
    name : str
        Component.
    pose : ndarray, shape (7,)
        Frame ``[x, y, z, qw, qx, qy, qz]`` in the world frame [m].
    version : int
        1, 2, ... (replaced versions stay in :meth:`CalibratedFrames.history`).
    written_by, written_at : str
        ``user@host`` and UTC ISO 8601 time of the calibration.
    method : str
        One of :data:`METHODS`; "" for a calibration stored without one.
    """

    name: str
    pose: FloatArray
    version: int
    written_by: str
    written_at: str
    method: str = ""

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON form."""
        return {"name": self.name, "pose": self.pose.tolist(), "version": self.version,
                "written_by": self.written_by, "written_at": self.written_at,
                "method": self.method}


@dataclass(frozen=True)
class FrameEntry:
    """One line of :func:`list_frames`.

    Attributes
    ----------
    name : str
    pose : ndarray, shape (7,)
        The frame the cell uses now.
    calibration : CalibratedFrame or None
        The current calibration; None for a nominal frame.
    """

    name: str
    pose: FloatArray
    calibration: CalibratedFrame | None

    @property
    def calibrated(self) -> bool:
        """True when the store holds a calibration of this frame."""
        return self.calibration is not None

    @property
    def in_sync(self) -> bool:
        """False when the cell uses another frame than the stored calibration (set on the cell
        by something that did not go through this module)."""
        if self.calibration is None:
            return True
        return bool(np.allclose(self.pose, self.calibration.pose, rtol=0.0,
                                atol=SYNC_TOLERANCE))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON form."""
        return {"name": self.name, "pose": self.pose.tolist(), "calibrated": self.calibrated,
                "in_sync": self.in_sync, "calibration": None if self.calibration is None
                else self.calibration.to_dict()}


class CalibratedFrames:
    """The calibrated component frames of a workspace (versioned, with history).

    Parameters
    ----------
    store : SkillStore
        The workspace's store (the frames live in its database, beside the skills).
    stamp : callable
        ``() -> (user@host, UTC ISO 8601 time)`` of a write; injectable for tests.
    """

    def __init__(self, store: SkillStore,
                 stamp: Callable[[], tuple[str, str]] = write_stamp) -> None:
        self._table = VersionedTable(store.db, FRAMES_TABLE, stamp, noun="frame")

    def find(self, name: str) -> CalibratedFrame | None:
        """The current calibration of ``name``, or None when its frame is nominal."""
        try:
            return self.get(name)
        except NotFound:
            return None

    def get(self, name: str) -> CalibratedFrame:
        """The current calibration of ``name`` (NotFound when there is none)."""
        return _frame(self._table.get(name))

    def history(self, name: str) -> list[CalibratedFrame]:
        """Replaced calibrations of ``name``, oldest first."""
        return [_frame(r) for r in self._table.history(name)]

    def all(self) -> list[CalibratedFrame]:
        """Every current calibration, sorted by name."""
        return [_frame(r) for r in self._table.records()]

    def put(self, name: str, pose: ArrayLike, *, expected_version: int | None,
            method: Method = "teach") -> CalibratedFrame:
        """Store a calibration of ``name``.

        Parameters
        ----------
        name : str
            Component.
        pose : array-like, shape (7,)
            The calibrated frame (world frame, [m], unit quaternion).
        expected_version : int or None
            The version the operator agreed to replace; None: ``name`` has no calibration yet.
        method : {"teach", "program", "behaviour"}
            How it was calibrated.

        Raises
        ------
        Conflict
            The current version is not ``expected_version`` (a frame calibrated meanwhile):
            ask again.
        BadInput
            Not a pose, or an empty name.
        """
        if not isinstance(name, str) or not name:
            raise BadInput(f"Expected a component name, got {excerpt(name)}")
        if method not in METHODS:
            raise BadInput(f"Expected a calibration method in {list(METHODS)}, got "
                           f"{excerpt(method)}")
        p = check_frame_pose(pose, name)
        rec = self._table.put(name, {"pose": p.tolist(), "method": method},
                              expected_version=expected_version)
        return _frame(rec)


def _frame(rec: Record) -> CalibratedFrame:
    return CalibratedFrame(rec.key, np.asarray(rec.body["pose"], dtype=np.float64),
                           rec.version, rec.written_by, rec.written_at,
                           str(rec.body.get("method", "")))


def apply_frame(cell: Cell, frame: CalibratedFrame) -> None:
    """Set a stored calibration on the cell (run where the cell is driven)."""
    cell.frames.set(frame.name, frame.pose)


def list_frames(frames: CalibratedFrames, cell_frames: ComponentFrames
                ) -> list[FrameEntry]:
    """Every frame the cell knows and every stored calibration, sorted by name: which are
    calibrated (version, by whom, when, how) and which are nominal.

    A stored calibration of a component the cell does not know is listed with its stored pose.
    """
    stored = {f.name: f for f in frames.all()}
    on_cell = set(cell_frames.names())
    out = []
    for name in sorted(on_cell | set(stored)):
        cal = stored.get(name)
        pose = cell_frames.get(name) if name in on_cell or cal is None else cal.pose
        out.append(FrameEntry(name, np.asarray(pose, dtype=np.float64), cal))
    return out


def calibrate_by_guidance(cell: Cell, frames: CalibratedFrames, name: str, *,
                          expected_version: int | None = None, overwrite: bool = False,
                          unlatch: bool = True, report: ProgramReport | None = None
                          ) -> tuple[ProgramReport, CalibratedFrame]:
    """Run :func:`engine.programs.calibrate_component` with the calibration stored in the
    store (method ``program``) and then set on the cell.

    Parameters
    ----------
    cell : Cell
    frames : CalibratedFrames
    name : str
        Component to calibrate (its coupling within reach of the flange).
    expected_version : int or None
        The calibration the operator agreed to replace (None: the frame is nominal).
    overwrite : bool
        Replace whatever calibration is current (a script that does not ask).
    unlatch, report
        See :func:`engine.programs.calibrate_component`.

    Returns
    -------
    report : ProgramReport
    frame : CalibratedFrame
        The stored calibration.

    Raises
    ------
    Conflict
        The frame has another calibration than ``expected_version`` says; checked before the
        arm moves (and again when storing, for a calibration made meanwhile).
    """
    current = frames.find(name)
    if not overwrite and (None if current is None else current.version) != expected_version:
        raise _unexpected(name, current, expected_version)
    expected = (None if current is None else current.version) if overwrite else expected_version
    stored: list[CalibratedFrame] = []

    def store_frame(component: str, pose: FloatArray) -> None:
        frame = frames.put(component, pose, expected_version=expected, method="program")
        stored.append(frame)
        apply_frame(cell, frame)

    result = calibrate_component(cell, name, unlatch=unlatch, report=report,
                                 store_frame=store_frame)
    return result, stored[-1]


def _unexpected(name: str, current: CalibratedFrame | None, expected: int | None) -> Conflict:
    if current is None:
        return Conflict(f"frame {excerpt(name)} was expected at version {expected} but is nominal "
                        "(no calibration stored); reload and retry", name=name,
                        expected=expected)
    what = ("is calibrated already" if expected is None
            else f"is at version {current.version}, not {expected} as expected")
    return Conflict(f"frame {excerpt(name)} {what} (version {current.version} by "
                    f"{current.written_by or 'unknown'} at {current.written_at or 'unknown time'}"
                    f"); pass expected_version={current.version} (or overwrite) to replace it",
                    name=name, expected=expected, current=current.version,
                    written_by=current.written_by, written_at=current.written_at)
