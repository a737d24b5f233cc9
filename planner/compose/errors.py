"""Typed errors of show composition."""

from __future__ import annotations

from planner.errors import PlannerError


class ComposeError(PlannerError):
    """A show cannot be composed (no safe plan found, or bad input); one-line message."""


class ComposeInputError(ComposeError):
    """The formations or settings given cannot be used (the CLI exits 2)."""
