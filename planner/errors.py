"""Typed errors of the planner. The CLI turns each into one line and a non-zero exit code."""

from __future__ import annotations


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
