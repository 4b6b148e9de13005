"""The Teach screen's glue: the cell driver's snapshots and recordings become the engine's
captures (:class:`engine.demonstration.Capture`). Teaching itself (capture -> skill) is
:mod:`engine.operations.teach`; the wrist vocabulary is :mod:`engine.operations.wrist`."""

from __future__ import annotations

import dataclasses
import datetime as dt
import itertools

import numpy as np

from engine.demonstration import Capture, check_recording

from .cell_driver import CellSnapshot, Recording

#: Running capture numbers of this console process.
_ids = itertools.count(1)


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
        Fewer than 3 samples or shorter than :data:`engine.demonstration.MIN_RECORDING_S`.
    """
    check_recording(rec.t)
    t = np.asarray(rec.t, dtype=float)
    return Capture(id=next(_ids), type="recording", taken_at=_utc_now(),
                   cell_time=float(t[0]), tool=snap.attached, q=np.asarray(rec.q[-1]),
                   tool_pose=np.asarray(rec.tool_pose[-1]), cell_state=snap.cell_state(),
                   source=source, user=user, t=t - t[0], y=np.vstack(rec.q),
                   poses=np.vstack(rec.tool_pose))


def renumbered(capture: Capture) -> Capture:
    """``capture`` (kept from an earlier console) with a running number of this console."""
    return dataclasses.replace(capture, id=next(_ids))
