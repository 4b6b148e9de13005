"""The Teach screen's glue: the cell driver's snapshots and recordings become the engine's
captures (:class:`engine.demonstration.Capture`), and a reconfiguration program's teaching
(:class:`engine.operations.teach_program.ProgramTeaching`) becomes what the teach mode's panel
shows. Teaching itself (capture -> skill, teaching -> program) is :mod:`engine.operations.teach`
and :mod:`engine.operations.teach_program`; the wrist vocabulary is
:mod:`engine.operations.wrist`."""

from __future__ import annotations

import dataclasses
import datetime as dt
import itertools

import numpy as np

from engine.demonstration import Capture, check_recording
from engine.operations.teach_program import ProgramTeaching
from engine.programs.taught import TaughtPose

from .cell_driver import CellSnapshot, Recording
from .widgets.program_teach import ProgramView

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


def _recorded(teaching: ProgramTeaching, pose: TaughtPose | None) -> str:
    """The part's recorded state in one short line (a top plate by its position [mm])."""
    if pose is None:
        return "-"
    if pose.value.shape == (7,):
        return " ".join(f"{v:.1f}" for v in pose.value[:3] * 1e3) + " mm"
    return teaching.describe(pose.value)


def program_view(teaching: ProgramTeaching) -> ProgramView:
    """What the teach mode's panel shows of ``teaching`` now (reads the cell: call it where
    the cell is driven, the cell driver's thread)."""
    step = teaching.step()
    return ProgramView(teaching.part, step.key, step.title, step.instruction, step.can_save,
                       _recorded(teaching, teaching.initial), _recorded(teaching, teaching.final))

