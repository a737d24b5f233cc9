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


class SkybFormatError(ShowError):
    """A Skybrush binary show file (.skyb) is malformed: marker, version, checksum or a block. One line,
    naming the byte offset."""


class SettingError(ShowError, ValueError):
    """A setting (a config dataclass field, or the command-line flag made from it) is out of range.

    ``name`` is the field (or, once a command knows it, the flag); ``str(error)`` is one line:
    ``"<name>: <problem>"``, e.g. ``"--dt-s: must be > 0 and <= 0.5 s, got nan"``.
    """

    def __init__(self, name: str, problem: str) -> None:
        super().__init__(f"{name}: {problem}")
        self.name = name
        self.problem = problem


class OutputError(ShowError, OSError):
    """An output path cannot be written as asked (a special file, a folder where a file is wanted,
    a folder holding files that are not ours, an unwritable parent). One line naming the path."""


class OutputPathError(OutputError):
    """The output path itself is wrong (bad input, exit 2): a device, FIFO or socket, a folder where a
    file goes or the reverse, a folder holding files the command did not write, an unwritable folder."""
