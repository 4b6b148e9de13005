"""What a reconfiguration program did: steps with times, checks with margins.

:class:`ProgramRun` wraps each step: on a :class:`~engine.errors.DeviceError` it records the
failed step, calls ``cell.safe_stop()`` (arm holding, brakes and plungers engaged where
possible; the tool changer stays latched so nothing falls) and re-raises an error of the same
class whose message names the program and the step.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from typing import Any

from ..errors import DeviceError, DeviceFault
from ..ports import Cell


@dataclass
class StepRecord:
    """One step: name, cell-clock start and end [s], success and a detail line."""

    name: str
    start: float
    end: float
    ok: bool = True
    detail: str = ""


@dataclass
class CheckRecord:
    """One check: measured ``value`` against ``limit`` (both in ``unit``); ``margin`` is
    ``limit - value`` for an upper limit, ``value - limit`` for a lower one (>= 0 passes)."""

    name: str
    value: float
    limit: float
    margin: float
    unit: str = ""

    @property
    def ok(self) -> bool:
        return self.margin >= 0.0


@dataclass
class ProgramReport:
    """Result of one program run (``ok`` False and ``error`` set when it failed)."""

    program: str
    steps: list[StepRecord] = field(default_factory=list)
    checks: list[CheckRecord] = field(default_factory=list)
    ok: bool = False
    error: str = ""

    @property
    def duration(self) -> float:
        """Cell time from the first step's start to the last step's end [s]."""
        return self.steps[-1].end - self.steps[0].start if self.steps else 0.0

    def check(self, name: str) -> CheckRecord:
        """The last check called ``name`` (KeyError if none)."""
        for c in reversed(self.checks):
            if c.name == name:
                return c
        raise KeyError(f"No check {name!r}; checks: {[c.name for c in self.checks]}")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON (for ``--json`` output and journals)."""
        return {"program": self.program, "ok": self.ok, "error": self.error,
                "duration": self.duration, "steps": [asdict(s) for s in self.steps],
                "checks": [{**asdict(c), "ok": c.ok} for c in self.checks]}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ProgramReport:
        """Inverse of :meth:`to_dict`."""
        return cls(d["program"], [StepRecord(**s) for s in d["steps"]],
                   [CheckRecord(c["name"], c["value"], c["limit"], c["margin"], c["unit"])
                    for c in d["checks"]], d["ok"], d["error"])

    def lines(self) -> list[str]:
        """Human-readable summary, one line per step and check."""
        out = [f"{self.program}: {'ok' if self.ok else 'FAILED ' + self.error}"]
        out += [f"  step {s.name:<28} {s.start:8.2f}-{s.end:8.2f} s  "
                f"{'ok' if s.ok else 'FAILED'} {s.detail}".rstrip() for s in self.steps]
        out += [f"  check {c.name:<27} {c.value:.4g} {c.unit} (limit {c.limit:.4g}, margin "
                f"{c.margin:.4g}) {'ok' if c.ok else 'FAILED'}" for c in self.checks]
        return out


class ProgramRun:
    """Runs the steps of one program into a :class:`ProgramReport`."""

    def __init__(self, cell: Cell, program: str, report: ProgramReport | None = None) -> None:
        self.cell = cell
        self.report = report if report is not None else ProgramReport(program)
        self.report.program = program

    @contextmanager
    def step(self, name: str) -> Iterator[StepRecord]:
        """Record a step; on failure make the cell safe and re-raise with context."""
        rec = StepRecord(name, self.cell.clock.now(), self.cell.clock.now())
        self.report.steps.append(rec)
        try:
            yield rec
        except DeviceError as err:
            raise self._failed(rec, err) from err
        except Exception as err:          # anything else: make safe, then let it through
            self._fail(rec, str(err))
            raise
        rec.end = self.cell.clock.now()

    def _fail(self, rec: StepRecord, message: str) -> None:
        rec.ok = False
        rec.end = self.cell.clock.now()
        rec.detail = message
        self.cell.safe_stop()
        k = len(self.report.steps)
        self.report.error = f"step {k} '{rec.name}': {message}"

    def _failed(self, rec: StepRecord, err: DeviceError) -> DeviceError:
        self._fail(rec, str(err))
        msg = f"{self.report.program}: {self.report.error}"
        return type(err)(msg, device=err.device)

    def check(self, name: str, value: float, limit: float, unit: str = "", *,
              at_least: bool = False, required: bool = True, device: str = "") -> CheckRecord:
        """Record ``value <= limit`` (``value >= limit`` with ``at_least``); a failed required
        check raises a DeviceFault (the caller's step then makes the cell safe)."""
        margin = float(value) - float(limit) if at_least else float(limit) - float(value)
        rec = CheckRecord(name, float(value), float(limit), margin, unit)
        self.report.checks.append(rec)
        if required and not rec.ok:
            word = "is below" if at_least else "exceeds"
            raise DeviceFault(f"check {name!r} failed: {value:.4g} {unit} {word} {limit:.4g} "
                              f"{unit}", device=device)
        return rec

    def done(self) -> ProgramReport:
        """Mark the report successful and return it."""
        self.report.ok = True
        return self.report
