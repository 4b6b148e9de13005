"""Results of a layout search: summary (best placement, improvement), heat maps (Fig. 3.5).

The best placement is the successful one of least cycle time (ties: least total sum of
torques (3.24)); the improvement is measured against the current placement, offset (0, 0).
Heat maps show one cell per placement (x offset across, y offset up) for cycle time and for the
normalised total sum of torques (Fig. 3.5b normalises by the largest value); failed placements
are grey cells marked with a red ``x`` and the kind of failure (:func:`failure_kind`: e.g.
``unreachable``), and the PNG lists each kind with one full reason under the maps.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .spec import SearchSpec

__all__ = ["FAILURE_KINDS", "failure_kind", "failure_legend", "heat_map_png", "heat_map_text",
           "summarise"]

_METRICS = (("cycle_time", "cycle time [s]"), ("torque_sum", "normalised total sum of torques"))

#: Kinds of failure, with the short label the terminal heat map shows, and the reason text
#: (lower case) that identifies each; checked in this order, the first match wins (a reason
#: starts with the stage or state that failed: ``config:``, ``build:``, ``teach:``, ``run:``,
#: ``torques:`` or the behaviour state's name).
FAILURE_KINDS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("config", "config", ("config:",)),                 # the placed cell config is invalid
    ("build", "build", ("build:",)),
    ("unreachable", "reach", ("reach",)),
    ("joint speed", "speed", ("rad/s",)),
    ("joint range", "range", ("outside [",)),
    ("collision", "collide", ("collision", "collides")),
    ("interlock", "interlock", ("interlock", "refus")),
    ("cancelled", "cancel", ("cancelled",)),
    ("worker died", "died", ("worker died",)),
    ("teach", "teach", ("teach:",)),
)
_SHORT = {kind: short for kind, short, _ in FAILURE_KINDS}


def failure_kind(reason: str) -> str:
    """The kind of a failed placement from its reason text (:data:`FAILURE_KINDS`), e.g.
    ``"unreachable"`` for "... the Cartesian path leaves the arm's reach ..."; ``"failed"``
    when no kind matches."""
    text = reason.lower()
    for kind, _, needles in FAILURE_KINDS:
        if any(n in text for n in needles):
            return kind
    return "failed"


def _kind(row: dict[str, Any]) -> str:
    return str(row.get("failure") or failure_kind(str(row.get("reason", ""))))


def failure_legend(doc: dict[str, Any], width: int = 110) -> list[str]:
    """One line per kind of failure: ``kind (n): first reason`` (truncated to ``width``)."""
    seen: dict[str, list[dict[str, Any]]] = {}
    for r in doc["rows"]:
        if not r["ok"]:
            seen.setdefault(_kind(r), []).append(r)
    lines = []
    for kind, rows in seen.items():
        first = rows[0]
        line = (f"{kind} ({len(rows)}x, e.g. at ({first['offset'][0]:+.2f}, "
                f"{first['offset'][1]:+.2f}) m): {first['reason']}")
        lines.append(line if len(line) <= width else line[: width - 3] + "...")
    return lines


def summarise(spec: SearchSpec, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The search document: ``rows``, ``best``, ``current``, ``improvement`` (s and %)."""
    ok = [r for r in rows if r["ok"]]
    current = next((r for r in rows if abs(r["offset"][0]) < 1e-12
                    and abs(r["offset"][1]) < 1e-12), None)
    best = min(ok, key=lambda r: (r["cycle_time"], r["torque_sum"])) if ok else None
    improvement: dict[str, Any] | None = None
    if best is not None and current is not None and current["ok"]:
        dt = current["cycle_time"] - best["cycle_time"]
        de = current["torque_sum"] - best["torque_sum"]
        improvement = {"cycle_time": dt, "cycle_time_percent": 100.0 * dt / current["cycle_time"],
                       "torque_sum": de, "torque_sum_percent": 100.0 * de / current["torque_sum"]}
    return {"search": spec.name, "sequence": spec.sequence, "component": spec.component,
            "xs": list(spec.xs), "ys": list(spec.ys), "placements": len(rows),
            "succeeded": len(ok), "rows": rows, "best": best, "current": current,
            "improvement": improvement}


def _grid(doc: dict[str, Any], key: str) -> tuple[list[float], list[float], np.ndarray]:
    xs = sorted({float(r["offset"][0]) for r in doc["rows"]})
    ys = sorted({float(r["offset"][1]) for r in doc["rows"]})
    z = np.full((len(ys), len(xs)), np.nan)
    for r in doc["rows"]:
        if r["ok"] and r[key] is not None:
            z[ys.index(float(r["offset"][1])), xs.index(float(r["offset"][0]))] = r[key]
    return xs, ys, z


#: PNG size (inches) without the failure legend, and the legend's line pitch (inches).
_WIDTH, _HEIGHT, _PITCH = 10.0, 4.2, 0.18
_LEGEND_LINES = 8


def heat_map_png(doc: dict[str, Any], path: str | Path) -> Path:
    """Write the two heat maps (cycle time, normalised torque sum) to a PNG; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(_WIDTH, _HEIGHT))
    for ax, (key, label) in zip(axes, _METRICS, strict=True):
        xs, ys, z = _grid(doc, key)
        if key == "torque_sum" and np.any(np.isfinite(z)):
            z = z / np.nanmax(z)
        ax.set_facecolor("#bbbbbb")
        extent = _extent(xs), _extent(ys)
        im = ax.imshow(np.ma.masked_invalid(z), origin="lower", cmap="viridis", aspect="auto",
                       extent=(*extent[0], *extent[1]))
        fig.colorbar(im, ax=ax, label=label)
        dense = len(xs) > 5 or len(ys) > 5      # short labels (the terminal's) in small cells
        for r in doc["rows"]:
            x, y = r["offset"]
            if not r["ok"]:
                ax.plot(x, y, "rx", ms=8 if dense else 10, mew=2)
                mark = _SHORT.get(_kind(r), "failed") if dense else _kind(r)
                ax.annotate(mark, (x, y), xytext=(0, -7 if dense else -11),
                            textcoords="offset points", ha="center", va="top",
                            fontsize=6 if dense else 8, color="darkred")
            elif r[key] is not None:
                ax.plot(x, y, "o", mfc="none", mec="red", ms=6)
        if doc.get("current"):
            cx, cy = doc["current"]["offset"]
            ax.plot(cx, cy, "s", mfc="none", mec="white", ms=16, mew=1.5)
        if doc.get("best"):
            bx, by = doc["best"]["offset"]
            ax.plot(bx, by, "*", color="white", ms=14, mec="black")
        ax.set_xlabel("x offset [m]")
        ax.set_ylabel("y offset [m]")
        ax.set_title(f"{label.split(' [')[0]} ({doc['component']})")
    fig.suptitle(f"layout search {doc['search']}: {doc['sequence']} "
                 f"({doc['succeeded']}/{doc['placements']} placements ok; x = failed, "
                 f"square = current, star = best)")
    legend = failure_legend(doc, width=170)[:_LEGEND_LINES]
    if legend:  # one line per kind of failure under the maps (inches: fixed line pitch)
        height = _HEIGHT + _PITCH * (len(legend) + 0.5)
        fig.set_size_inches(_WIDTH, height)
        for i, line in enumerate(legend):
            fig.text(0.01, _PITCH * (len(legend) - i - 0.5) / height, f"x {line}",
                     fontsize=7, color="darkred", va="bottom")
    bottom = _PITCH * (len(legend) + 0.5) / (_HEIGHT + _PITCH * (len(legend) + 0.5)) \
        if legend else 0.0
    fig.tight_layout(rect=(0.0, bottom, 1.0, 1.0))
    out = Path(path)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def _extent(v: list[float]) -> tuple[float, float]:
    if len(v) == 1:
        return v[0] - 0.5, v[0] + 0.5
    h = 0.5 * min(np.diff(v))
    return v[0] - h, v[-1] + h


_SHADES = ("#0d0887", "#5302a3", "#8b0aa5", "#b83289", "#db5c68", "#f48849", "#febd2a",
           "#f0f921")


def heat_map_text(doc: dict[str, Any], key: str = "cycle_time") -> list[list[tuple[str, str]]]:
    """Terminal heat map: rows (top = largest y) of ``(text, colour)`` cells, colour a hex
    shade (dark = low) or ``"red"`` for a failed placement (text ``"x <short kind>"``, e.g.
    ``"x reach"``; :data:`FAILURE_KINDS`)."""
    xs, ys, z = _grid(doc, key)
    lo, hi = (float(np.nanmin(z)), float(np.nanmax(z))) if np.any(np.isfinite(z)) else (0, 1)
    failed = {(float(r["offset"][0]), float(r["offset"][1])): _SHORT.get(_kind(r), "failed")
              for r in doc["rows"] if not r["ok"]}
    out = []
    for j in reversed(range(len(ys))):
        row = []
        for i in range(len(xs)):
            if np.isfinite(z[j, i]):
                u = 0.0 if hi <= lo else (z[j, i] - lo) / (hi - lo)
                row.append((f"{z[j, i]:.4g}", _SHADES[min(int(u * len(_SHADES)), 7)]))
            elif (xs[i], ys[j]) in failed:
                row.append((f"x {failed[xs[i], ys[j]]}", "red"))
            else:
                row.append(("", "default"))
        out.append(row)
    return out
