"""Typed errors of the SITL package."""

from __future__ import annotations


class SitlError(Exception):
    """Base class of every error raised by ``sitl``."""


class ConfigError(SitlError):
    """A bad option, file or value given by the user (the CLI exits with code 2)."""


class SigningKeyError(ConfigError):
    """The signing key file is missing or not 64 hexadecimal characters."""


class FaultSpecError(ConfigError):
    """A fault-injection entry that cannot be understood."""


class ModelLoadError(SitlError):
    """JSBSim could not load the aircraft model."""


class SigningStateError(ConfigError):
    """The vehicles' persisted signing state (stream timestamps) cannot be read or written."""


class ParamRefused(SitlError):
    """A PARAM_SET the vehicle refuses (unknown, read-only, not finite or out of range); ``reason`` says why."""

    def __init__(self, name: str, value: float, reason: str) -> None:
        self.name, self.value, self.reason = name, value, reason
        super().__init__(f"Param denied {name}: {reason}")


class ShowFileError(SitlError):
    """A ``.skyb`` show file the vehicle cannot load (bad header, CRC, truncated block or segment)."""
