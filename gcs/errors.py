"""Typed errors of the ground station; every message names the vehicle and, where relevant, the command."""

from __future__ import annotations


class GcsError(Exception):
    """Base class of every error raised by ``gcs``."""


class ConfigError(GcsError):
    """A bad option, fleet spec, key file or value given by the user (the CLI exits with code 2)."""


class SigningKeyError(ConfigError):
    """The signing key file is missing or not 64 hexadecimal characters."""


class LinkTimeout(GcsError):
    """A vehicle was not heard from in time."""

    def __init__(self, sysid: int, what: str, timeout_s: float) -> None:
        self.sysid, self.what, self.timeout_s = sysid, what, timeout_s
        super().__init__(f"vehicle sysid {sysid}: no {what} within {timeout_s:g} s")


class CommandError(GcsError):
    """A command to a vehicle failed (base of rejected and timed-out commands)."""

    def __init__(self, sysid: int, command: str, detail: str) -> None:
        self.sysid, self.command, self.detail = sysid, command, detail
        super().__init__(f"vehicle sysid {sysid}: {command} {detail}")


class CommandRejected(CommandError):
    """The vehicle answered a command with a COMMAND_ACK other than ACCEPTED."""

    def __init__(self, sysid: int, command: str, result: str, statustext: str = "") -> None:
        self.result, self.statustext = result, statustext
        why = f" ({statustext})" if statustext else ""
        super().__init__(sysid, command, f"rejected: {result}{why}")


class CommandTimeout(CommandError):
    """No COMMAND_ACK after every retry."""

    def __init__(self, sysid: int, command: str, attempts: int, timeout_s: float) -> None:
        self.attempts = attempts
        super().__init__(sysid, command, f"not acknowledged after {attempts} attempts ({timeout_s:g} s each)")


class CommandSuperseded(CommandError):
    """A newer command of the same kind went to the vehicle before this one was acknowledged (a
    COMMAND_ACK names only the command id, so the two cannot be told apart: the newer one wins)."""

    def __init__(self, sysid: int, command: str, by: str) -> None:
        self.by = by
        super().__init__(sysid, command, f"superseded by {by} before it was acknowledged")


class ParamRejected(GcsError):
    """A vehicle did not take a PARAM_SET: it kept its old value (with its reason) or never answered."""

    def __init__(self, sysid: int, name: str, value: float, detail: str) -> None:
        self.sysid, self.name, self.value, self.detail = sysid, name, value, detail
        super().__init__(f"vehicle sysid {sysid}: PARAM_SET {name}={value:g} {detail}")


class FleetSilent(GcsError):
    """Every vehicle still to be landed went silent for longer than the flight waits."""


class PreflightFailed(GcsError):
    """Pre-flight checks refused the flight; ``report`` holds every check of every vehicle."""

    def __init__(self, report: object, summary: str) -> None:
        self.report = report
        super().__init__(summary)


class FlightAborted(GcsError):
    """The flight could not start or was stopped before the show began (vehicles were left safe)."""


class FtpError(GcsError):
    """A MAVLink FTP operation on a vehicle failed (base of the FTP errors); names vehicle, operation and path."""

    def __init__(self, sysid: int, op: str, path: str, detail: str) -> None:
        self.sysid, self.op, self.path, self.detail = sysid, op, path, detail
        super().__init__(f"vehicle sysid {sysid}: FTP {op} {path}: {detail}")


class FtpNak(FtpError):
    """The vehicle refused an FTP request (a NAK); ``code`` is MAV_FTP_ERR, ``errno`` the vehicle's errno
    when it sent one (code FailErrno)."""

    def __init__(self, sysid: int, op: str, path: str, code: int, code_name: str, errno: int | None = None) -> None:
        self.code, self.code_name, self.errno = code, code_name, errno
        why = f"{code_name} (errno {errno})" if errno is not None else code_name
        super().__init__(sysid, op, path, f"refused: {why}")


class FtpTimeout(FtpError):
    """An FTP request went unanswered after every retry (and every resume the upload allows)."""

    def __init__(self, sysid: int, op: str, path: str, attempts: int, timeout_s: float) -> None:
        self.attempts, self.timeout_s = attempts, timeout_s
        super().__init__(sysid, op, path, f"not answered after {attempts} attempts ({timeout_s:g} s each)")


class FtpCrcMismatch(FtpError):
    """The file the vehicle holds after an upload is not the file sent (CalcFileCRC32 disagrees)."""

    def __init__(self, sysid: int, path: str, local_crc: int, remote_crc: int) -> None:
        self.local_crc, self.remote_crc = local_crc, remote_crc
        super().__init__(sysid, "upload", path, f"CRC32 mismatch: sent {local_crc:08X}, vehicle has {remote_crc:08X}")
