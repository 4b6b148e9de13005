"""Errors raised by the motion-skill library.

Every error is a :class:`SkillsError`, which is a :class:`ValueError`, so callers that only
care about "bad input" can catch one type. Messages say what was expected, what came, and,
where it helps, how to fix it.
"""

from __future__ import annotations


class SkillsError(ValueError):
    """Base class of every error raised by :mod:`skills`."""


class ShapeError(SkillsError):
    """An array has the wrong number of dimensions or the wrong size."""


class NonFiniteError(SkillsError):
    """An array holds NaN or infinite values."""


class TimeError(SkillsError):
    """Time stamps are not strictly increasing or a duration is not positive."""


class TooFewSamplesError(SkillsError):
    """A demonstration has fewer samples than the fit needs."""


class ZeroLengthError(SkillsError):
    """A path has (numerically) zero length, so it cannot be parametrised by arc length."""


class PauseError(SkillsError):
    """A demonstration stops in the middle (speed ~ 0), so it is not a regular curve (3.3.1)."""


class UnknownOptionError(SkillsError):
    """A string option is not one of the valid choices."""


class OutOfRegionError(SkillsError):
    """A generalisation query lies outside the region covered by the demonstrations."""


class NotFittedError(SkillsError):
    """A model is used before it was trained."""


class RotationError(SkillsError):
    """A quaternion is not of unit length or a matrix is not a rotation (within tolerance)."""


class LimitError(SkillsError):
    """A velocity or acceleration limit is not a positive finite number."""
