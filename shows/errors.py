"""Typed errors of the show package."""

from __future__ import annotations


class ShowError(Exception):
    """Base class of every error raised by :mod:`shows`."""


class ShowFileError(ShowError):
    """A show file (or show dict) is malformed; ``field`` names the offending field.

    ``str(error)`` is one line: ``"<field>: <problem>"``.
    """

    def __init__(self, field: str, problem: str) -> None:
        super().__init__(f"{field}: {problem}")
        self.field = field
        self.problem = problem


class UnsupportedVersionError(ShowFileError):
    """The file declares a format or version this reader does not know."""


class ExportError(ShowError):
    """An exporter cannot represent this show (e.g. a Skybrush limit is exceeded)."""
