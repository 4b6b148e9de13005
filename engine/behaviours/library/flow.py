"""Flow states: wait, operator confirmation, set userdata, measure a KPI.

(Running a sub-behaviour is the executor's ``behaviour`` state type, see
:mod:`engine.behaviours`.)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from ...capabilities import MeasuringStation
from ..schema import Ref
from ..state import ArgSpec, Context
from ._base import LibraryState


class Wait(LibraryState):
    """Let ``seconds`` of cell time pass (the executor's clock; never blocks).

    Lifecycle: ``on_enter`` notes the clock; ``update`` reports ``done`` once the time has
    passed. Loop-safe (may sit in a polling cycle). Outcomes: ``done``, ``failed``.
    """

    LOOP_SAFE = True
    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "seconds": ArgSpec("number", doc="time to wait [s] (>= 0)"),
    }

    def __init__(self, name: str, args: Any) -> None:
        super().__init__(name, args)
        self._until = 0.0

    @classmethod
    def loop_safe(cls, args: Mapping[str, Any], parameters: Mapping[str, Any]) -> bool:
        """Only a wait that is surely longer than zero guards a cycle: a number > 0, or a
        ``$param`` whose declared minimum is > 0 (``wait {seconds: 0}`` in a cycle would spin
        at one instant of cell time)."""
        seconds = args.get("seconds")
        if isinstance(seconds, Ref):
            spec = parameters.get(seconds.key) if seconds.source == "param" else None
            low = getattr(spec, "min", None)
            return isinstance(low, int | float) and low > 0
        return isinstance(seconds, int | float) and not isinstance(seconds, bool) and seconds > 0

    def on_enter(self, ctx: Context) -> None:
        super().on_enter(ctx)
        self._until = ctx.cell.clock.now() + max(float(self.args["seconds"]), 0.0)

    def update(self, ctx: Context) -> str | None:
        return "done" if ctx.cell.clock.now() >= self._until - 1e-9 else None


class Confirm(LibraryState):
    """Ask the operator to confirm ``message`` and wait for the answer.

    Lifecycle: ``on_enter`` opens the request (``ctx.operator.request_confirmation``);
    ``update`` polls ``ctx.operator.answer``. Without a terminal the operator object refuses at
    once (answer False), so a headless run never hangs here. Loop-safe.
    Outcomes: ``confirmed``, ``rejected``, ``failed``.
    """

    LOOP_SAFE = True
    OUTCOMES = ("confirmed", "rejected")
    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "message": ArgSpec("text", doc="what the operator is asked"),
    }

    def __init__(self, name: str, args: Any) -> None:
        super().__init__(name, args)
        self._request = ""

    def on_enter(self, ctx: Context) -> None:
        super().on_enter(ctx)
        self._request = ctx.operator.request_confirmation(str(self.args["message"]))

    def update(self, ctx: Context) -> str | None:
        answer = ctx.operator.answer(self._request)
        if answer is None:
            return None
        return "confirmed" if answer else "rejected"


class SetUserdata(LibraryState):
    """Write ``values`` (a mapping) into the behaviour's userdata.

    Outcomes: ``done``, ``failed``.
    """

    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "values": ArgSpec("any", doc="mapping of userdata keys to values"),
    }

    def update(self, ctx: Context) -> str | None:
        values = self.args["values"]
        if not isinstance(values, dict):
            return self._fail_now(ctx, f"values must be a mapping of keys to values, got "
                                       f"{type(values).__name__}")
        ctx.userdata.update(values)
        return "done"


#: Where a measure state reads its value.
MEASURE_SOURCES = ("value", "flange_x", "flange_y", "flange_z", "gripper_width",
                   "screw_torque", "screw_angle", "userdata", "station_height", "station_seated")


def _read_station(ctx: Context, source: str, feature: str, datum: str | None
                  ) -> tuple[Any, str]:
    """The measuring station's reading and, when the part is not seated, the reason."""
    cell = ctx.cell
    pose = None
    if datum:
        _, _, pose = ctx.skills.load(datum)
    if isinstance(cell, MeasuringStation):
        reading = cell.measure_seated(feature, pose)
        if source == "station_seated":
            return reading.seated, reading.reason
        return reading.height, reading.reason
    # a cell without a station (the fake cell): the ideal station, the flange geometry
    if source == "station_seated":
        return True, ""
    z = float(np.asarray(cell.arm.state().tool_pose)[2])
    return (z - float(np.asarray(pose, dtype=np.float64)[2]) if pose is not None else 0.0), ""


def _read_source(ctx: Context, source: str, key: str | None, datum: str | None) -> Any:
    cell = ctx.cell
    if source.startswith("flange_"):
        axis = "xyz".index(source[-1])
        value = float(np.asarray(cell.arm.state().tool_pose)[axis])
        if datum:
            _, _, pose = ctx.skills.load(datum)
            value -= float(np.asarray(pose, dtype=np.float64)[axis])
        return value
    if source == "gripper_width":
        return float(cell.gripper.state().width)
    if source == "screw_torque":
        return float(cell.screwdriver.state().torque)
    if source == "screw_angle":
        return float(cell.screwdriver.state().angle)
    if key is None:
        raise KeyError("key")
    found: Any = ctx.userdata
    for part in key.split("."):
        found = found[part]
    return found


class Measure(LibraryState):
    """Record a named KPI (thesis 4.1.3, Table 4.3) with its specification limits.

    The value is ``scale * raw + offset`` where ``raw`` comes from ``source``: ``value`` (the
    ``value`` argument, e.g. a reference to a parameter), ``flange_x|y|z`` (the flange position
    [m]; minus that coordinate of the taught pose ``datum`` when given, e.g. the height of the
    flange above a housing's reference surface), ``gripper_width`` [m], ``screw_torque``
    [N m], ``screw_angle`` [rad], ``userdata``
    (``key``, dotted for nested keys, e.g. ``screw_result.angle``), or the cell's measuring
    station (:class:`engine.capabilities.MeasuringStation`) reading the part ``feature``
    inserted last at the tool frame: ``station_height`` (height [m] of its top above the
    housing's reference pose ``datum`` as the assembly came out, e.g. displaced by the run's
    tolerances) or ``station_seated`` (OK when it went in undamaged). A station NOK records its
    ``reason`` (e.g. "missed the seat by 1.2 mm"). On a cell without a station (the fake cell)
    the station is ideal: the flange height above ``datum``, always seated. A boolean value is a
    binary OK/NOK KPI (the LWR drive and bulb holder of Table 4.3): it is recorded with
    ``binary: true`` and passes when true. Otherwise it passes when ``lsl <= value <= usl``
    (a missing limit is not checked).

    The record goes to the journal as ``kpi`` with ``name, value, lsl, usl, target, unit,
    binary, ok, state``; :mod:`engine.kpi` computes Run@Rate statistics from it (4.1, 4.2).
    Outcomes: ``ok``, ``nok`` (out of specification), ``failed`` (the source has no value).
    """

    OUTCOMES = ("ok", "nok")
    ARGS: ClassVar[dict[str, ArgSpec]] = {
        "kpi": ArgSpec("text", doc="KPI name, e.g. heat_shield_height"),
        "source": ArgSpec("enum", required=False, default="value", choices=MEASURE_SOURCES,
                          doc="where the value comes from"),
        "value": ArgSpec("any", required=False, doc="the value (source: value)"),
        "key": ArgSpec("text", required=False, doc="userdata key (source: userdata)"),
        "datum": ArgSpec("skill", required=False, kinds=("cartesian_pose",),
                         doc="reference pose subtracted from a flange coordinate"),
        "feature": ArgSpec("text", required=False, default="part",
                           doc="the inserted part the station measures (source: station_*)"),
        "scale": ArgSpec("number", required=False, default=1.0, doc="unit conversion factor"),
        "offset": ArgSpec("number", required=False, default=0.0, doc="added after scaling"),
        "lsl": ArgSpec("number", required=False, doc="lower specification limit"),
        "usl": ArgSpec("number", required=False, doc="upper specification limit"),
        "target": ArgSpec("number", required=False, doc="process target"),
        "unit": ArgSpec("text", required=False, default="", doc="unit of the recorded value"),
    }

    def update(self, ctx: Context) -> str | None:
        source = str(self.arg("source"))
        reason = ""
        try:
            if source == "value":
                raw = self.args.get("value")
            elif source.startswith("station_"):
                raw, reason = _read_station(ctx, source, str(self.arg("feature")),
                                            self.args.get("datum"))
            else:
                raw = _read_source(ctx, source, self.args.get("key"), self.args.get("datum"))
        except (KeyError, IndexError, TypeError):
            raw = None
        if raw is None:
            return self._fail_now(ctx, f"KPI {self.args['kpi']!r}: no value from source "
                                       f"{source!r}" + (f" (userdata key {self.args.get('key')!r})"
                                                        if source == "userdata" else ""))
        lsl, usl = self.args.get("lsl"), self.args.get("usl")
        record: dict[str, Any] = {"name": str(self.args["kpi"]), "state": self.name,
                                  "unit": str(self.arg("unit") or ""),
                                  "lsl": None if lsl is None else float(lsl),
                                  "usl": None if usl is None else float(usl),
                                  "target": None if self.args.get("target") is None
                                  else float(self.args["target"])}
        if isinstance(raw, bool | np.bool_):
            ok = bool(raw)
            record.update(value=1.0 if ok else 0.0, binary=True, ok=ok)
        else:
            try:
                value = float(raw) * float(self.arg("scale")) + float(self.arg("offset"))
            except (TypeError, ValueError):
                value = math.nan
            if not math.isfinite(value):
                return self._fail_now(ctx, f"KPI {self.args['kpi']!r}: value {raw!r} is not a "
                                           "finite number")
            ok = (lsl is None or value >= float(lsl)) and (usl is None or value <= float(usl))
            record.update(value=value, binary=False, ok=ok)
        if reason:              # the station found the part damaged or not seated
            ok = False
            record.update(ok=False, reason=reason)
        ctx.journal.record("kpi", **record)
        ctx.userdata.setdefault("kpis", {})[record["name"]] = record["value"]
        return "ok" if ok else "nok"
