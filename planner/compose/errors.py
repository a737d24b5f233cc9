"""Typed errors of show composition."""

from __future__ import annotations


class ComposeError(Exception):
    """A show cannot be composed as asked (bad input, or no safe plan found); one-line message."""
