"""MAVLink 2 message signing as the spec and ArduPilot mean it, on the vehicle's side.

pymavlink 2.4.50's ``MAVLink.check_signature`` stores a stream's timestamp *before* it checks the
signature, so one forged frame (any signature, a timestamp a day ahead) makes every later genuine
frame of that stream look like a replay, and every forged stream id grows its table. Here, as in the
MAVLink C library that ArduPilot uses (``mavlink_signature_check``):

1. the signature is checked first: ``sha256(secret_key + header + payload + CRC + link_id +
   timestamp)[:6]``; a frame that fails changes nothing at all;
2. then the timestamp: newer than the stream's last, or, for a new stream, at most one minute behind
   the vehicle's own clock;
3. the stream table holds at most :data:`MAX_STREAMS` (16, ArduPilot's ``MAVLINK_MAX_SIGNING_STREAMS``);
   a new stream beyond that is refused.

:class:`SigningStore` keeps the stream table and the vehicle's own signing timestamp in a file, as
ArduPilot keeps its signing timestamp in storage, so a restarted vehicle refuses replays of what it
obeyed before. The GCS (``gcs/signing.py``) follows the same contract; the two packages never import
each other (a real autopilot must be able to replace this one), so the few lines are written twice and
``tests/sitl/test_sitl_signing_attacks.py`` holds both to the same cases.
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import json
import os
import re
import stat
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.errors import SigningKeyError, SigningStateError

#: MAVLink signing timestamps count 10 us units since 2015-01-01 00:00 UTC
SIGNING_EPOCH_S = 1420070400
#: at most this many (link id, system id, component id) streams are remembered (ArduPilot: 16)
MAX_STREAMS = 16
#: a new stream is accepted only if its timestamp is at most this far behind ours (60 s, in 10 us)
NEW_STREAM_WINDOW = 6000 * 1000
#: a key file is 64 hex characters and a newline; anything much bigger is not a key file
KEY_FILE_MAX_BYTES = 4096
_KEY_HEX = re.compile(r"[0-9A-Fa-f]{64}")

Stream = tuple[int, int, int]


def wall_timestamp() -> int:
    """The current wall-clock time as a MAVLink signing timestamp (10 us units since 2015)."""
    return int((time.time() - SIGNING_EPOCH_S) * 1e5)


def read_signing_key(path: str | os.PathLike[str]) -> bytes:
    """A key file: exactly 64 hexadecimal characters (the 32-byte key), optionally surrounded by
    whitespace; nothing else. Raises :class:`SigningKeyError` (one line naming the file) otherwise.

    The same contract as ``gcs.signing.read_signing_key``.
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


def frame_signature(secret_key: bytes, signed_part: bytes) -> bytes:
    """The 6-byte signature of a frame: sha256(key + header + payload + CRC + link id + timestamp)[:6]."""
    return hashlib.sha256(secret_key + signed_part).digest()[:6]


def frame_msg_id(frame: bytes) -> int:
    """Message id of a MAVLink 2 frame (bytes 7..9 of the header)."""
    return frame[7] | (frame[8] << 8) | (frame[9] << 16)


class SignedMAVLink(mavlink.MAVLink):
    """pymavlink's parser and sender with the signature check done in the order the spec gives.

    ``on_accept(stream, timestamp, msg_id)`` (if set) is called for every frame whose signature and
    timestamp pass, before anything is updated (the vehicle persists its stream table there); when it
    returns False the frame is refused after all.
    """

    def __init__(self, file: Any, srcSystem: int = 0, srcComponent: int = 0) -> None:  # noqa: N803 - pymavlink's names
        super().__init__(file, srcSystem=srcSystem, srcComponent=srcComponent)
        self.max_streams = MAX_STREAMS
        #: new streams refused because the table was full
        self.streams_refused = 0
        self.on_accept: Callable[[Stream, int, int], bool] | None = None
        #: frames stamped at or before this are refused whatever their stream (set at a restart from a
        #: stored table: every frame captured before the restart is older than the boot, including the
        #: setpoints and lights sent after the last save); 0 = no floor
        self.replay_floor = 0

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:  # noqa: N803
        """True when the frame is signed with our key and is not a replay; only then is state updated."""
        s = self.signing
        frame = bytes(msgbuf)
        if s.secret_key is None or len(frame) < mavlink.HEADER_LEN_V2 + 2 + mavlink.MAVLINK_SIGNATURE_BLOCK_LEN:
            return False
        if not hmac.compare_digest(frame_signature(s.secret_key, frame[:-6]), frame[-6:]):
            return False
        stream = (frame[-13], srcSystem, srcComponent)
        timestamp = int.from_bytes(frame[-12:-6], "little")
        if timestamp <= self.replay_floor:
            return False
        table = s.stream_timestamps
        last = table.get(stream)
        if last is None:
            if len(table) >= self.max_streams:
                self.streams_refused += 1
                return False
            if timestamp + NEW_STREAM_WINDOW < s.timestamp:
                return False
        elif timestamp <= last:
            return False
        if self.on_accept is not None and not self.on_accept(stream, timestamp, frame_msg_id(frame)):
            return False
        table[stream] = timestamp
        s.timestamp = max(s.timestamp, timestamp)
        return True


#: messages whose stream timestamp is written to the store before the vehicle acts on them: after a
#: restart none of them can be replayed. Setpoints, lights and the rest are saved once a second (a
#: replayed setpoint cannot arm or lift a freshly booted vehicle).
PERSIST_AT_ONCE = frozenset({
    mavlink.MAVLINK_MSG_ID_COMMAND_LONG, mavlink.MAVLINK_MSG_ID_COMMAND_INT, mavlink.MAVLINK_MSG_ID_SET_MODE,
    mavlink.MAVLINK_MSG_ID_PARAM_SET, mavlink.MAVLINK_MSG_ID_REQUEST_DATA_STREAM,
})
STORE_FORMAT = "clipswarm-sitl-signing"


def key_fingerprint(key: bytes) -> str:
    """A name for a key that does not reveal it (the store's file names)."""
    return hashlib.sha256(b"clipswarm signing store\x00" + key).hexdigest()[:16]


def default_state_dir() -> Path:
    """Where the fleet keeps its signing state: $CLIPSWARM_STATE_DIR, else $XDG_STATE_HOME/clipswarm,
    else ~/.local/state/clipswarm; then ``sitl-signing``."""
    base = os.environ.get("CLIPSWARM_STATE_DIR") or ""
    if not base:
        xdg = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
        base = str(Path(xdg) / "clipswarm")
    return Path(base) / "sitl-signing"


class SigningStore:
    """One vehicle's persisted signing state: its own timestamp and its stream table (one JSON file)."""

    def __init__(self, folder: str | os.PathLike[str], key: bytes, sysid: int) -> None:
        self.path = Path(folder) / f"{key_fingerprint(key)}-sysid{sysid}.json"
        self.saved_wall_s = 0.0
        self.dirty = False

    def load(self) -> tuple[int, dict[Stream, int]]:
        """(own timestamp, stream table) from the file; (0, {}) when there is none yet."""
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return 0, {}
        except (OSError, UnicodeDecodeError) as exc:
            raise SigningStateError(f"signing state {self.path}: cannot read it: {exc}") from exc
        try:
            obj = json.loads(text)
            if not isinstance(obj, dict) or obj.get("format") != STORE_FORMAT or obj.get("version") != 1:
                raise ValueError(f"not a {STORE_FORMAT} version 1 file")
            own = obj["timestamp"]
            streams = obj["streams"]
            if not _is_ts(own) or not isinstance(streams, list) or len(streams) > 4 * MAX_STREAMS:
                raise ValueError("bad timestamp or streams")
            table: dict[Stream, int] = {}
            for row in streams:
                if not (isinstance(row, list) and len(row) == 4 and all(isinstance(x, int) for x in row[:3])
                        and all(0 <= x <= 255 for x in row[:3]) and _is_ts(row[3])):
                    raise ValueError(f"bad stream {row!r}")
                table[(row[0], row[1], row[2])] = row[3]
        except (ValueError, KeyError, TypeError, RecursionError) as exc:
            raise SigningStateError(f"signing state {self.path}: {exc}; delete the file to start afresh "
                                    f"(replays of earlier frames are then accepted for a minute)") from None
        return own, _newest(table)

    def save(self, own: int, table: dict[Stream, int]) -> None:
        """Merge with what the file holds (newest wins) and replace it atomically."""
        try:
            old_own, old = self.load()
        except SigningStateError:
            old_own, old = 0, {}
        merged = dict(old)
        for k, v in table.items():
            merged[k] = max(v, merged.get(k, 0))
        obj = {"format": STORE_FORMAT, "version": 1, "timestamp": max(own, old_own),
               "streams": [[*k, v] for k, v in sorted(_newest(merged).items())]}
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp.write_text(json.dumps(obj), encoding="utf-8")
            os.replace(tmp, self.path)
        except OSError as exc:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise SigningStateError(f"signing state {self.path}: cannot write it: {exc.strerror or exc}") from exc
        self.saved_wall_s = time.monotonic()
        self.dirty = False


def check_state_dir(folder: str | os.PathLike[str]) -> None:
    """Raise SigningStateError unless ``folder`` exists (or can be made) and is writable."""
    p = Path(folder)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SigningStateError(f"--signing-state {p}: cannot create it: {exc.strerror or exc}") from exc
    if not p.is_dir() or not os.access(p, os.W_OK | os.X_OK):
        raise SigningStateError(f"--signing-state {p}: not a writable folder")


def _is_ts(x: object) -> bool:
    return isinstance(x, int) and not isinstance(x, bool) and 0 <= x < 1 << 48


def _newest(table: dict[Stream, int]) -> dict[Stream, int]:
    if len(table) <= MAX_STREAMS:
        return table
    return dict(sorted(table.items(), key=lambda kv: kv[1])[-MAX_STREAMS:])
