"""Errors raised by the fixture layout optimiser.

:class:`ProblemError` is a :class:`ValueError`; its message is one line that names the
offending key (e.g. ``workpieces[1].anchors[0].pose``), says what was expected and what came.
"""

from __future__ import annotations


class LayoutError(ValueError):
    """Base class of every error raised by :mod:`sim.layout`."""


class ProblemError(LayoutError):
    """A problem or solution file is malformed; the message names the key."""
