"""Injected faults of the simulated cell (tests and operator training).

``inject(kind, device, count)`` arms the next ``count`` matching actions; ``take(kind, device)``
consumes one when the action happens. An empty ``device`` matches every device.

Where each kind strikes: ``lock_fails`` -> :meth:`ToolChanger.lock` raises DeviceFault (the
latch stays open); ``brake_fails`` -> ``engage_brakes``/``engage_plungers`` raise DeviceFault
(the part stays free; the arm keeps holding it); ``gripper_slips`` -> the next gripper close
FAILS with DeviceFault (nothing held); ``screw_short`` -> the next screw program stalls short
of its torque and FAILS; ``collision`` -> the next arm motion stops half-way with a
ProtectiveStop.
"""

from __future__ import annotations

from engine.errors import BadInput
from engine.ports import FAULT_KINDS, FaultKind


class FaultBook:
    """Pending injected faults: ``(kind, device) -> count``."""

    def __init__(self) -> None:
        self._pending: dict[tuple[str, str], int] = {}

    def inject(self, kind: FaultKind, device: str = "", count: int = 1) -> None:
        """Arm ``count`` faults of ``kind`` on ``device`` ("" = any device).

        Raises
        ------
        BadInput
            For an unknown kind or a count below 1.
        """
        if kind not in FAULT_KINDS:
            raise BadInput(f"Expected a fault kind in {list(FAULT_KINDS)}, got {kind!r}")
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise BadInput(f"Expected a fault count >= 1, got {count!r}")
        key = (kind, device)
        self._pending[key] = self._pending.get(key, 0) + count

    def take(self, kind: str, device: str) -> bool:
        """Consume one pending fault of ``kind`` for ``device`` (exact name first, then any)."""
        for key in ((kind, device), (kind, "")):
            n = self._pending.get(key, 0)
            if n > 0:
                if n == 1:
                    del self._pending[key]
                else:
                    self._pending[key] = n - 1
                return True
        return False

    def pending(self) -> dict[str, int]:
        """``"kind@device" -> count`` (JSON-friendly)."""
        return {f"{k}@{d or '*'}": n for (k, d), n in sorted(self._pending.items())}
