"""Fitting text into a box's columns (shared by the widgets that draw their own lines)."""

from __future__ import annotations


def cut(text: str, width: int | None) -> str:
    """``text`` in at most ``width`` columns, its end replaced by "…" when it is longer
    (``None``: unbounded, ``text`` as it is)."""
    if width is None or len(text) <= width:
        return text
    return text[:max(0, width - 1)] + "…"
