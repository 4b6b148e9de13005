"""Results of a layout search: summary (best placement, improvement), heat maps (Fig. 3.5).

The best placement is the successful one of least cycle time (ties: least total sum of
torques (3.24)); the improvement is measured against the current placement, offset (0, 0).
Heat maps show one cell per placement (x offset across, y offset up) for cycle time and for the
normalised total sum of torques (Fig. 3.5b normalises by the largest value); failed placements
are marked ``x`` (PNG: hatched grey) with their reason listed under the table.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .spec import SearchSpec

__all__ = ["heat_map_png", "heat_map_text", "summarise"]

_METRICS = (("cycle_time", "cycle time [s]"), ("torque_sum", "normalised total sum of torques"))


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


def heat_map_png(doc: dict[str, Any], path: str | Path) -> Path:
    """Write the two heat maps (cycle time, normalised torque sum) to a PNG; returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, (key, label) in zip(axes, _METRICS, strict=True):
        xs, ys, z = _grid(doc, key)
        if key == "torque_sum" and np.any(np.isfinite(z)):
            z = z / np.nanmax(z)
        ax.set_facecolor("#bbbbbb")
        extent = _extent(xs), _extent(ys)
        im = ax.imshow(np.ma.masked_invalid(z), origin="lower", cmap="viridis", aspect="auto",
                       extent=(*extent[0], *extent[1]))
        fig.colorbar(im, ax=ax, label=label)
        for r in doc["rows"]:
            x, y = r["offset"]
            if not r["ok"]:
                ax.plot(x, y, "rx", ms=12, mew=2)
            elif r[key] is not None:
                ax.plot(x, y, "o", mfc="none", mec="red", ms=6)
        if doc.get("best"):
            bx, by = doc["best"]["offset"]
            ax.plot(bx, by, "*", color="white", ms=14, mec="black")
        ax.set_xlabel("x offset [m]")
        ax.set_ylabel("y offset [m]")
        ax.set_title(f"{label.split(' [')[0]} ({doc['component']})")
    fig.suptitle(f"layout search {doc['search']}: {doc['sequence']} "
                 f"({doc['succeeded']}/{doc['placements']} placements ok; x = failed)")
    fig.tight_layout()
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
    shade (dark = low) or ``"red"`` for a failed placement (text ``"x"``)."""
    xs, ys, z = _grid(doc, key)
    lo, hi = (float(np.nanmin(z)), float(np.nanmax(z))) if np.any(np.isfinite(z)) else (0, 1)
    failed = {(float(r["offset"][0]), float(r["offset"][1])) for r in doc["rows"] if not r["ok"]}
    out = []
    for j in reversed(range(len(ys))):
        row = []
        for i in range(len(xs)):
            if np.isfinite(z[j, i]):
                u = 0.0 if hi <= lo else (z[j, i] - lo) / (hi - lo)
                row.append((f"{z[j, i]:.4g}", _SHADES[min(int(u * len(_SHADES)), 7)]))
            elif (xs[i], ys[j]) in failed:
                row.append(("x", "red"))
            else:
                row.append(("", "default"))
        out.append(row)
    return out
