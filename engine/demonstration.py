"""What an operator teaches from: demonstrations (recorded motions) and the captures of the
console's teach buffer (marks and recordings), as plain values.

Files and the cell produce them (``console.csvio`` parses a demonstration CSV, the console's
cell driver records a capture); :mod:`engine.operations.teach` turns them into skills.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import BadInput

FloatArray = NDArray[np.float64]
Space = Literal["joint", "cartesian"]
CaptureType = Literal["mark", "recording"]

#: Column names of a pose demonstration (the position [m] and the unit quaternion).
POSE_COLUMNS: tuple[str, ...] = ("x", "y", "z", "qw", "qx", "qy", "qz")
#: Shortest recording that can be fitted [s] (Helping Hand rejects holds under 1 s).
MIN_RECORDING_S = 0.5


def joint_columns(n: int) -> tuple[str, ...]:
    """``q1..qn``."""
    return tuple(f"q{i}" for i in range(1, n + 1))


def space_of_columns(columns: Sequence[str], source: str) -> Space:
    """``joint`` for ``q1..qn`` and ``cartesian`` for ``x,y,z,qw,qx,qy,qz``; BadInput names
    ``source`` and the header otherwise."""
    if tuple(columns) == POSE_COLUMNS:
        return "cartesian"
    if columns and tuple(columns) == joint_columns(len(columns)):
        return "joint"
    raise BadInput(f"{source}: header must be t,q1,...,qn (joints) or t,x,y,z,qw,qx,qy,qz "
                   f"(poses), got {','.join(['t', *columns])}")


@dataclass(frozen=True, eq=False)
class Demonstration:
    """A recorded motion, the input of a fit.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Time stamps [s], strictly increasing.
    y : ndarray, shape (K, d)
        Samples: joints [rad or m] (``space="joint"``) or poses ``[x, y, z, qw, qx, qy, qz]``
        in the world frame [m] (``space="cartesian"``).
    space : {"joint", "cartesian"}
    columns : tuple of str
        Names of the columns of ``y`` (``q1..qn`` or :data:`POSE_COLUMNS`).
    source : str
        Where it came from, for messages (a file name, ``capture 3``).

    Two demonstrations are equal only when they are the same object (arrays inside).
    """

    t: FloatArray
    y: FloatArray
    space: Space
    columns: tuple[str, ...]
    source: str = "demonstration"

    @classmethod
    def of_joints(cls, t: ArrayLike, y: ArrayLike, source: str = "demonstration"
                  ) -> Demonstration:
        """A joint demonstration ``t`` (K,), ``y`` (K, n) with columns ``q1..qn``."""
        y_arr = np.atleast_2d(np.asarray(y, dtype=np.float64))
        return cls(np.asarray(t, dtype=np.float64), y_arr, "joint",
                   joint_columns(y_arr.shape[1]), source)

    @classmethod
    def of_poses(cls, t: ArrayLike, poses: ArrayLike, source: str = "demonstration"
                 ) -> Demonstration:
        """A pose demonstration ``t`` (K,), ``poses`` (K, 7)."""
        return cls(np.asarray(t, dtype=np.float64), np.asarray(poses, dtype=np.float64),
                   "cartesian", POSE_COLUMNS, source)

    @property
    def duration(self) -> float:
        """``t[-1] - t[0]`` [s] (0 for fewer than 2 samples)."""
        return float(self.t[-1] - self.t[0]) if self.t.size >= 2 else 0.0

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON form stored with a skill (``columns``, ``t``, ``y``, ``space``)."""
        return {"columns": list(self.columns), "t": self.t.tolist(), "y": self.y.tolist(),
                "space": self.space}

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "demonstration") -> Demonstration:
        """Inverse of :meth:`to_dict` (``space`` is inferred when missing); BadInput naming
        ``source`` when ``d`` is not a demonstration (``t`` (K,), ``y`` (K, d), ``columns``
        (d,), finite numbers)."""
        try:
            columns = tuple(str(c) for c in d["columns"])
            t = np.asarray(d["t"], dtype=np.float64)
            y = np.asarray(d["y"], dtype=np.float64)
            if not columns or t.ndim != 1 or y.size != t.size * len(columns):
                raise ValueError("t, y and columns do not match")
            y = y.reshape(t.size, len(columns))
            if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
                raise ValueError("not finite")
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            what = f"lacks {exc}" if isinstance(exc, KeyError) else f"is malformed ({exc})"
            raise BadInput(f"the stored demonstration of {source} {what}; expected t [K], "
                           "y [K][d] and columns [d]: re-teach it or import it again") from None
        space: Space = "cartesian" if columns == POSE_COLUMNS else "joint"
        return cls(t, y, space, columns, source)


@dataclass(frozen=True, eq=False)
class Capture:
    """One entry of the console's capture buffer: a mark or a recording, with when, where and
    by whom it was taken (Helping Hand's buffer table: review before commit).

    Attributes
    ----------
    id : int
        Running number within the console.
    type : {"mark", "recording"}
    taken_at : str
        UTC ISO 8601 time.
    cell_time : float
        Cell clock [s] at the mark or at the start of the recording.
    tool : str
        Attached tool or part.
    q : ndarray, shape (n_joints,)
        Configuration at the mark (end of a recording) [rad].
    tool_pose : ndarray, shape (7,)
        Flange pose in the world frame at the mark (end of a recording) [m].
    cell_state : dict
        Provenance cell state (tool, rail position, table index, hexapods).
    source, user : str
        Who took it: ``keyboard``/``wrist`` and the operator.
    t : ndarray, shape (K,), or None
        Sample times of a recording [s], starting at 0.
    y : ndarray, shape (K, n_joints), or None
        Joint samples of a recording [rad].
    poses : ndarray, shape (K, 7), or None
        Flange poses of a recording (world frame).

    Two captures are equal only when they are the same object (arrays inside).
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

    def demonstration(self, space: Space = "joint") -> Demonstration:
        """The recording as a demonstration in joint space or of flange poses (BadInput for
        a mark)."""
        if self.t is None or self.y is None:
            raise BadInput(f"capture {self.id} is a mark; only a recording has samples to fit")
        if space == "cartesian":
            if self.poses is None:
                raise BadInput(f"capture {self.id} has no flange poses to fit")
            return Demonstration.of_poses(self.t, self.poses, f"capture {self.id}")
        return Demonstration.of_joints(self.t, self.y, f"capture {self.id}")


def check_recording(t: ArrayLike, source: str = "the recording") -> None:
    """BadInput unless a recording has at least 3 samples over :data:`MIN_RECORDING_S`."""
    t_arr = np.asarray(t, dtype=np.float64)
    span = float(t_arr[-1] - t_arr[0]) if t_arr.size else 0.0
    if t_arr.size < 3 or span < MIN_RECORDING_S:
        raise BadInput(f"{source} is too short ({t_arr.size} samples, {span:.2f} s); record "
                       f"at least {MIN_RECORDING_S} s while guiding the arm")
