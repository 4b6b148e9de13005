"""How job figures read: significant digits, never a fixed number of decimals.

An objective of 0.00148 is "0.00148", not "0" (``f"{x:.2f}"``) and not cut off by a column:
every figure of a job's progress, summary and result that the CLI and the console show goes
through :func:`figure`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

#: Significant digits of a figure.
DIGITS = 3


def figure(value: Any, digits: int = DIGITS) -> str:
    """``value`` with ``digits`` significant digits (``"-"`` for None, ``"nan"``/``"inf"`` as
    such; booleans, integers and text as they are).

    >>> figure(0.00148234), figure(1234.5), figure(None), figure(12)
    ('0.00148', '1.23e+03', '-', '12')
    """
    if value is None:
        return "-"
    if isinstance(value, bool | int | str):
        return str(value)
    try:
        x = float(value)
    except (TypeError, ValueError):
        return str(value)
    if not math.isfinite(x):
        return str(x)
    return f"{x:.{digits}g}"


def summary_text(summary: Mapping[str, Any]) -> str:
    """``status optimal, objective 0.00148, iterations 41`` of a job's summary."""
    return ", ".join(f"{k.replace('_', ' ')} {figure(v)}" for k, v in summary.items())


def progress_text(progress: Mapping[str, Any] | None) -> str:
    """``40% it 41 f 0.00148 viol 1.2e-09`` of a progress record (``-`` when there is none)."""
    p = progress or {}
    parts = []
    if p.get("fraction") is not None:
        parts.append(f"{100 * p['fraction']:.0f}%")
    if p.get("iteration") is not None:
        parts.append(f"it {p['iteration']}")
    if p.get("objective") is not None:
        parts.append(f"f {figure(p['objective'])}")
    if p.get("violation") is not None:
        parts.append(f"viol {float(p['violation']):.1e}")
    return " ".join(parts) or "-"
