"""Errors raised by the hexapod model.

:class:`HexapodError` is a :class:`ValueError`, so callers that only care about "bad input" can
catch one type. Messages say what was expected, what came and how to fix it.
"""

from __future__ import annotations


class HexapodError(ValueError):
    """Base class of every error raised by :mod:`sim.hexapod`."""


class GeometryError(HexapodError):
    """A hexapod geometry is malformed (wrong shape, empty or reversed limit interval, ...)."""
