"""Typed errors of the training pipeline."""

from __future__ import annotations

from planner.errors import PlannerError


class TrainingError(PlannerError):
    """Base class of the training pipeline's errors."""


class DataError(TrainingError):
    """The icon data cannot be installed, read or rendered."""
