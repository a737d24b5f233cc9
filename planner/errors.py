"""Typed errors of the planner. The CLI turns each into one line and a non-zero exit code."""

from __future__ import annotations


def first_line(exc: BaseException, limit: int = 300) -> str:
    """The first line of an exception's message, at most ``limit`` characters (torch's and json's
    messages run to many lines); the exception's type when it has no message."""
    text = str(exc).strip()
    return (text.splitlines()[0][:limit] if text else "") or type(exc).__name__


class PlannerError(Exception):
    """Base class of every planner error."""


class InvalidInput(PlannerError, ValueError):
    """A word, a setting or a file given by the user is not usable."""


class ScorerError(PlannerError):
    """A scorer spec is unknown or its model cannot be built."""


class UnknownScorer(ScorerError):
    """No registered scorer matches the spec."""


class WeightsUnavailable(ScorerError):
    """Pretrained weights are neither cached nor downloadable from here."""
