"""MAVLink 2 signing on the ground station's side, as the spec and ArduPilot mean it.

pymavlink 2.4.50's ``MAVLink.check_signature`` stores a stream's timestamp before it checks the
signature (one forged frame with a timestamp a day ahead locks the real sender out, and every forged
stream id grows the table). :class:`SignedMAVLink` checks in the spec's order: the signature
(``sha256(key + header + payload + CRC + link id + timestamp)[:6]``) first, so that a frame that fails
changes nothing; then the timestamp (newer than the stream's last; a new stream at most a minute
behind our clock); at most :data:`MAX_STREAMS` streams (ArduPilot's 16).

The vehicle side (``sitl/signing.py``) keeps the same contract, and the same key-file format; the two
packages never import each other (a real autopilot must be able to replace ``sitl``), and
``tests/sitl/test_sitl_signing_attacks.py`` holds both to the same cases.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import re
import stat
import time
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.errors import SigningKeyError

#: MAVLink signing timestamps count 10 us units since 2015-01-01 00:00 UTC
SIGNING_EPOCH_S = 1420070400
#: at most this many (link id, system id, component id) streams are remembered (ArduPilot: 16)
MAX_STREAMS = 16
#: a new stream is accepted only if its timestamp is at most this far behind ours (60 s, in 10 us)
NEW_STREAM_WINDOW = 6000 * 1000
#: a key file is 64 hex characters and a newline; anything much bigger is not a key file
KEY_FILE_MAX_BYTES = 4096
_KEY_HEX = re.compile(r"[0-9A-Fa-f]{64}")


def wall_timestamp() -> int:
    """The current wall-clock time as a MAVLink signing timestamp (10 us units since 2015)."""
    return int((time.time() - SIGNING_EPOCH_S) * 1e5)


def read_signing_key(path: str | os.PathLike[str]) -> bytes:
    """A key file: exactly 64 hexadecimal characters (the 32-byte key), optionally surrounded by
    whitespace; nothing else. Raises :class:`SigningKeyError` (one line naming the file) otherwise.

    The same contract as ``clipswarm sitl --signing-key`` (``sitl.signing.read_signing_key``).
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # never block on a FIFO
    except OSError as exc:
        raise SigningKeyError(f"signing key {path}: cannot read it: {exc.strerror or exc}") from exc
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise SigningKeyError(f"signing key {path}: not a regular file")
        if info.st_size > KEY_FILE_MAX_BYTES:
            raise SigningKeyError(f"signing key {path}: {info.st_size} bytes; a key file holds 64 hexadecimal "
                                  f"characters")
        raw = os.read(fd, KEY_FILE_MAX_BYTES + 1)
    except OSError as exc:
        raise SigningKeyError(f"signing key {path}: cannot read it: {exc.strerror or exc}") from exc
    finally:
        os.close(fd)
    try:
        text = raw.decode("ascii").strip()
    except UnicodeDecodeError:
        raise SigningKeyError(f"signing key {path}: not text; a key file holds 64 hexadecimal characters") from None
    if not _KEY_HEX.fullmatch(text):
        what = f"{len(text)} characters" if len(text) != 64 else "characters that are not hexadecimal"
        raise SigningKeyError(f"signing key {path}: must be exactly 64 hexadecimal characters (a 32-byte key), "
                              f"got {what}")
    return bytes.fromhex(text)


class SignedMAVLink(mavlink.MAVLink):
    """pymavlink's parser and sender with the signature check done in the order the spec gives."""

    def __init__(self, file: Any, srcSystem: int = 0, srcComponent: int = 0) -> None:  # noqa: N803 - pymavlink's names
        super().__init__(file, srcSystem=srcSystem, srcComponent=srcComponent)
        #: new streams refused because the table was full
        self.streams_refused = 0

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:  # noqa: N803
        """True when the frame is signed with our key and is not a replay; only then is state updated."""
        s = self.signing
        frame = bytes(msgbuf)
        if s.secret_key is None or len(frame) < mavlink.HEADER_LEN_V2 + 2 + mavlink.MAVLINK_SIGNATURE_BLOCK_LEN:
            return False
        if not hmac.compare_digest(hashlib.sha256(s.secret_key + frame[:-6]).digest()[:6], frame[-6:]):
            return False
        stream = (frame[-13], srcSystem, srcComponent)
        timestamp = int.from_bytes(frame[-12:-6], "little")
        table = s.stream_timestamps
        last = table.get(stream)
        if last is None:
            if len(table) >= MAX_STREAMS:
                self.streams_refused += 1
                return False
            if timestamp + NEW_STREAM_WINDOW < s.timestamp:
                return False
        elif timestamp <= last:
            return False
        table[stream] = timestamp
        s.timestamp = max(s.timestamp, timestamp)
        return True
