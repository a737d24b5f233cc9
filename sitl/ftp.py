"""MAVLink FTP (FILE_TRANSFER_PROTOCOL, id 110) on the vehicle: an in-memory file store and a server that
answers as ArduPilot 4.5.7's ``GCS_MAVLink/GCS_FTP.cpp`` does.

The facts copied from ArduPilot (docs/sitl.md lists where this server differs on purpose):

- payload 251 bytes: a 12-byte header (seq u16, session u8, opcode u8, size u8, req_opcode u8,
  burst_complete u8, padding u8, offset u32; little-endian) and 239 bytes of data;
- ONE session for the whole vehicle (every link, every GCS): a request of another session while a
  file is open is refused (``InvalidSession``) until the open file has been idle
  :data:`SESSION_TIMEOUT_S`; then the stale file is closed and the request served;
- the reply's seq is the request's + 1; a request that repeats the last one (same sender, session and
  seq: its reply was lost) gets the same reply again without being executed again;
- a NAK carries the error code in data[0]; ``FailErrno`` carries the errno in data[1], except
  EEXIST -> ``FileExists`` and ENOENT -> ``FileNotFound``;
- CalcFileCRC32 is ArduPilot's ``crc_crc32`` (reflected polynomial 0xEDB88320, initial value 0, no final
  xor: *not* zlib's CRC-32, which starts at and ends with 0xFFFFFFFF), :func:`crc32_ardupilot`;
- paths are relative to the store's root whether or not they start with ``/`` (ArduPilot SITL maps
  ``/x`` to ``./x``); ``/collmot`` exists from boot, as on Skybrush's firmware.

No sockets here: :meth:`FtpServer.handle` takes one request payload and returns the reply payloads.
"""

from __future__ import annotations

import errno
import posixpath
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import IntEnum

#: FILE_TRANSFER_PROTOCOL payload, bytes
PAYLOAD_BYTES = 251
#: the FTP header inside it
HEADER_BYTES = 12
#: data bytes after the header (the most a WriteFile or ReadFile moves)
DATA_BYTES = PAYLOAD_BYTES - HEADER_BYTES
#: an open file idle this long (vehicle seconds) may be taken over by another session (FTP_SESSION_TIMEOUT)
SESSION_TIMEOUT_S = 3.0
#: replies to one BurstReadFile request at most (ArduPilot's transfer_size)
BURST_PACKETS = 500
#: the largest file the store keeps (ArduPilot's limit is the SD card; ours is memory)
MAX_FILE_BYTES = 16 << 20
#: directories that exist from boot (Skybrush's firmware keeps its show in /collmot/show.skyb)
BOOT_DIRS = ("collmot",)

_HEADER = struct.Struct("<HBBBBBxI")


class Op(IntEnum):
    """FTP opcodes (MAVLink's MAV_FTP_OPCODE, ArduPilot's FTP_OP)."""

    NONE = 0
    TERMINATE_SESSION = 1
    RESET_SESSIONS = 2
    LIST_DIRECTORY = 3
    OPEN_FILE_RO = 4
    READ_FILE = 5
    CREATE_FILE = 6
    WRITE_FILE = 7
    REMOVE_FILE = 8
    CREATE_DIRECTORY = 9
    REMOVE_DIRECTORY = 10
    OPEN_FILE_WO = 11
    TRUNCATE_FILE = 12
    RENAME = 13
    CALC_FILE_CRC32 = 14
    BURST_READ_FILE = 15
    ACK = 128
    NAK = 129


class Nak(IntEnum):
    """NAK error codes (data[0] of a NAK; MAVLink's MAV_FTP_ERR)."""

    NONE = 0
    FAIL = 1
    FAIL_ERRNO = 2
    INVALID_DATA_SIZE = 3
    INVALID_SESSION = 4
    NO_SESSIONS_AVAILABLE = 5
    END_OF_FILE = 6
    UNKNOWN_COMMAND = 7
    FILE_EXISTS = 8
    FILE_PROTECTED = 9
    FILE_NOT_FOUND = 10


def crc32_ardupilot(data: bytes, crc: int = 0) -> int:
    """ArduPilot's ``crc_crc32(crc, buf, size)``: the reflected 0xEDB88320 table, ``crc`` as the initial
    value (0 for CalcFileCRC32), no final xor. zlib's CRC-32 inverts on the way in and out, so undo it."""
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF


@dataclass(frozen=True)
class Packet:
    """One FTP payload, decoded. ``data`` holds the bytes after the header (up to 239)."""

    seq: int = 0
    session: int = 0
    opcode: int = 0
    size: int = 0
    req_opcode: int = 0
    burst_complete: int = 0
    offset: int = 0
    data: bytes = b""

    @classmethod
    def decode(cls, payload: bytes | list[int]) -> Packet:
        """From a 251-byte payload (a shorter one is zero-padded, as MAVLink 2 trims trailing zeros)."""
        raw = bytes(payload)[:PAYLOAD_BYTES].ljust(PAYLOAD_BYTES, b"\0")
        seq, session, opcode, size, req_opcode, burst, offset = _HEADER.unpack_from(raw)
        return cls(seq, session, opcode, size, req_opcode, burst, offset, raw[HEADER_BYTES:])

    def encode(self) -> bytes:
        """The 251-byte payload."""
        head = _HEADER.pack(self.seq & 0xFFFF, self.session & 0xFF, self.opcode, self.size, self.req_opcode,
                            self.burst_complete, self.offset & 0xFFFFFFFF)
        return (head + bytes(self.data[:DATA_BYTES])).ljust(PAYLOAD_BYTES, b"\0")


class FileStore:
    """A vehicle's files, in memory: directories and files by path relative to the root.

    ``read(path)`` is what the vehicle's own code uses (the drone-show mode loads ``/collmot/show.skyb``);
    ``on_written(path)`` is called whenever a file the FTP server had open for writing is closed (end of
    an upload: TerminateSession, or a stale session taken over) -- also after a partial upload that the
    GCS will resume, so a consumer checks what it reads. Exceptions it raises are the vehicle's own
    (the world marks the vehicle failed): a consumer catches its own parse errors.
    """

    def __init__(self, dirs: tuple[str, ...] = BOOT_DIRS) -> None:
        #: file path -> contents (the bytearray is the "inode": an open file keeps it across rename/unlink)
        self.files: dict[str, bytearray] = {}
        self.dirs: set[str] = {""}
        for d in dirs:
            self.mkdir(d)
        self.on_written: Callable[[str], None] | None = None

    @staticmethod
    def norm(path: str) -> str | None:
        """Canonical relative path ('' is the root), or None for a path that leaves the root."""
        if path in ("", "."):
            return ""
        p = posixpath.normpath(path.lstrip("/"))
        if p == ".":
            return ""
        if p == ".." or p.startswith("../"):
            return None
        return p

    def read(self, path: str) -> bytes | None:
        """A file's contents, or None when there is no such file."""
        p = self.norm(path)
        data = self.files.get(p) if p is not None else None
        return bytes(data) if data is not None else None

    def write(self, path: str, data: bytes) -> int:
        """Create or replace a file (its directory must exist); 0, or an errno."""
        p = self.norm(path)
        if p is None or p == "":
            return errno.ENOENT if p is None else errno.EISDIR
        if p in self.dirs:
            return errno.EISDIR
        if posixpath.dirname(p) not in self.dirs:
            return errno.ENOENT
        if len(data) > MAX_FILE_BYTES:
            return errno.EFBIG
        self.files[p] = bytearray(data)
        return 0

    def mkdir(self, path: str) -> int:
        """Make one directory (its parent must exist); 0, or an errno (EEXIST, ENOENT)."""
        p = self.norm(path)
        if p is None:
            return errno.ENOENT
        if p in self.dirs or p in self.files:
            return errno.EEXIST
        if posixpath.dirname(p) not in self.dirs:
            return errno.ENOENT
        self.dirs.add(p)
        return 0

    def remove(self, path: str) -> int:
        """Remove a file or an empty directory (ArduPilot's unlink does both); 0, or an errno."""
        p = self.norm(path)
        if p is None:
            return errno.ENOENT
        if p in self.files:
            del self.files[p]
            return 0
        if p in self.dirs and p != "":
            if self.listdir(p):
                return errno.EISDIR  # rmdir fails (not empty), then unlink of a directory: EISDIR
            self.dirs.discard(p)
            return 0
        return errno.EISDIR if p == "" else errno.ENOENT

    def rename(self, old: str, new: str) -> int:
        """Rename a file or directory (replacing a file at ``new``, as POSIX rename); 0, or an errno."""
        a, b = self.norm(old), self.norm(new)
        if a is None or b is None or (a not in self.files and a not in self.dirs) or a == "":
            return errno.ENOENT
        if posixpath.dirname(b) not in self.dirs:
            return errno.ENOENT
        if a in self.files:
            if b in self.dirs:
                return errno.EISDIR
            self.files[b] = self.files.pop(a)
            return 0
        if b in self.files:
            return errno.ENOTDIR
        if b == a or b.startswith(a + "/"):
            return errno.EINVAL
        if b in self.dirs and self.listdir(b):
            return errno.ENOTEMPTY
        prefix = a + "/"
        self.files = {(b + k[len(a):] if k.startswith(prefix) else k): v for k, v in self.files.items()}
        self.dirs = {(b + d[len(a):] if d == a or d.startswith(prefix) else d) for d in self.dirs}
        return 0

    def listdir(self, path: str) -> list[tuple[str, bool, int]] | None:
        """(name, is_dir, size) of a directory's entries, by name; None when it is not a directory."""
        p = self.norm(path)
        if p is None or p not in self.dirs:
            return None
        prefix = p + "/" if p else ""
        out = [(d[len(prefix):], True, 0) for d in self.dirs if d and posixpath.dirname(d) == p]
        out += [(f[len(prefix):], False, len(v)) for f, v in self.files.items() if posixpath.dirname(f) == p]
        return sorted(out)

    def lookup(self, path: str) -> tuple[bytearray | None, int]:
        """The file's contents object (None and an errno when it is missing or a directory)."""
        p = self.norm(path)
        if p is None:
            return None, errno.ENOENT
        if p in self.dirs:
            return None, errno.EISDIR
        data = self.files.get(p)
        return (data, 0) if data is not None else (None, errno.ENOENT)

    def total_bytes(self) -> int:
        """Bytes held in every file."""
        return sum(len(v) for v in self.files.values())


@dataclass
class _Open:
    path: str
    data: bytearray
    write: bool
    position: int = 0


class FtpServer:
    """ArduPilot's FTP worker for one vehicle. ``clock()`` gives vehicle seconds (the session timeout)."""

    def __init__(self, store: FileStore, clock: Callable[[], float]) -> None:
        self.store = store
        self.clock = clock
        self.open: _Open | None = None
        self.current_session = -1
        #: vehicle time of the last reply (0 after a TerminateSession reply, as ArduPilot)
        self.last_send_s = 0.0
        #: the last reply and to whom (for a repeated request); session 255 = none yet (ArduPilot's -1)
        self._last = Packet(session=0xFF)
        self._last_to = (-1, -1)
        #: requests served and repeats answered from the last reply
        self.served = 0
        self.repeats = 0

    # ------------------------------------------------------------------ entry
    def handle(self, payload: bytes | list[int], sysid: int, compid: int) -> list[bytes]:
        """One request payload from (sysid, compid) -> the reply payloads to send back (0, 1 or a burst)."""
        req = Packet.decode(payload)
        last = self._last
        if (sysid, compid) == self._last_to and req.session == last.session and req.seq + 1 == last.seq:
            self.repeats += 1
            return [self._sent(last)]
        self._last_to = (sysid, compid)
        reply = Packet(seq=(req.seq + 1) & 0xFFFF, session=req.session, req_opcode=req.opcode)
        self._last = reply
        if req.opcode in (Op.ACK, Op.NAK):
            return []  # eaten, as ArduPilot (after it has reset its last reply)
        self.served += 1
        if req.size > DATA_BYTES:
            return self._push([_nak(reply, Nak.INVALID_DATA_SIZE)])
        replies = self._dispatch(req, reply)
        out = self._push(replies)
        if req.opcode == Op.BURST_READ_FILE and replies and replies[-1].opcode == Op.ACK:
            # a full burst: ArduPilot's last reply has counted on past the last packet sent
            self._last = replace(self._last, seq=(self._last.seq + 1) & 0xFFFF)
        return out

    def _push(self, replies: list[Packet]) -> list[bytes]:
        if replies:
            self._last = replies[-1]
        return [self._sent(r) for r in replies]

    def _sent(self, reply: Packet) -> bytes:
        self.last_send_s = 0.0 if reply.req_opcode == Op.TERMINATE_SESSION else self.clock()
        return reply.encode()

    def close(self) -> None:
        """Close the open file (a written one fires the store's ``on_written``)."""
        f, self.open = self.open, None
        if f is not None and f.write and self.store.on_written is not None:
            self.store.on_written("/" + f.path)

    # ------------------------------------------------------------------ dispatch
    def _dispatch(self, req: Packet, reply: Packet) -> list[Packet]:
        now = self.clock()
        op = req.opcode
        if req.session != self.current_session and op in (Op.TERMINATE_SESSION, Op.RESET_SESSIONS):
            return [replace(reply, opcode=Op.ACK)]  # another session's: just ACK
        idle = now - self.last_send_s
        if self.open is not None and req.session != self.current_session:
            if idle < SESSION_TIMEOUT_S:
                return [_nak(reply, Nak.INVALID_SESSION)]
            self.close()  # the old session went quiet: a new one takes over
            self.current_session = -1
        if op == Op.NONE:
            return [replace(reply, opcode=Op.ACK)]
        if op in (Op.TERMINATE_SESSION, Op.RESET_SESSIONS):
            self.close()
            self.current_session = -1
            return [replace(reply, opcode=Op.ACK)]
        if op == Op.LIST_DIRECTORY:
            return [self._list(req, reply)]
        if op == Op.OPEN_FILE_RO:
            if self.open is not None and idle > SESSION_TIMEOUT_S:
                self.close()  # the client must have missed the open reply
                self.current_session = -1
            return [self._open(req, reply, write=False)]
        if op in (Op.CREATE_FILE, Op.OPEN_FILE_WO):
            return [self._open(req, reply, write=True)]
        if op in (Op.READ_FILE, Op.WRITE_FILE, Op.BURST_READ_FILE):
            return self._io(req, reply)
        if op in (Op.CREATE_DIRECTORY, Op.REMOVE_DIRECTORY, Op.REMOVE_FILE, Op.CALC_FILE_CRC32):
            return [self._path_op(req, reply)]
        if op == Op.RENAME:
            return [self._rename(req, reply)]
        return [_nak(reply, Nak.FAIL)]  # TruncateFile and unknown opcodes (ArduPilot: "Unsupported FTP")

    def _open(self, req: Packet, reply: Packet, write: bool) -> Packet:
        if self.open is not None:
            return _nak(reply, Nak.FAIL)  # one file per session
        path = _path(req)
        if path is None:
            return _nak(reply, Nak.INVALID_DATA_SIZE)
        store = self.store
        data, err = store.lookup(path)
        if write and req.opcode == Op.CREATE_FILE:
            if err == errno.ENOENT:
                err = store.write(path, b"")
                data, _ = store.lookup(path)
            elif data is not None:
                del data[:]  # O_TRUNC
        if data is None or err:
            # a directory too: ArduPilot's posix open() refuses it with errno left at ENOENT
            return _errno(reply, errno.ENOENT)
        p = store.norm(path)
        assert p is not None  # lookup found it
        self.open = _Open(p, data, write)
        self.current_session = req.session
        if write:
            return replace(reply, opcode=Op.ACK)
        return replace(reply, opcode=Op.ACK, size=4, data=struct.pack("<I", len(data)))

    def _io(self, req: Packet, reply: Packet) -> list[Packet]:
        f = self.open
        if f is None:
            return [_nak(reply, Nak.FILE_NOT_FOUND)]
        if f.write != (req.opcode == Op.WRITE_FILE):
            return [_nak(reply, Nak.FAIL)]
        if req.offset >= 1 << 31:
            return [_errno(reply, errno.EINVAL)]  # lseek takes an int32
        if req.opcode == Op.WRITE_FILE:
            end = req.offset + req.size
            if end > MAX_FILE_BYTES:
                return [_errno(reply, errno.EFBIG)]
            if len(f.data) < req.offset:
                f.data.extend(bytes(req.offset - len(f.data)))
            f.data[req.offset:end] = req.data[:req.size]
            return [replace(reply, opcode=Op.ACK, offset=req.offset)]
        if req.opcode == Op.READ_FILE:
            chunk = bytes(f.data[req.offset:req.offset + min(DATA_BYTES, req.size)])
            if not chunk:
                return [_nak(reply, Nak.END_OF_FILE)]
            return [replace(reply, opcode=Op.ACK, offset=req.offset, size=len(chunk), data=chunk)]
        return self._burst(req, reply, f)

    def _burst(self, req: Packet, reply: Packet, f: _Open) -> list[Packet]:
        """BurstReadFile: up to 500 consecutive chunks from ``offset``, seq counting up, then an EOF NAK
        (whose offset is ArduPilot's: the end of a short last chunk, else the last chunk's start)."""
        step = req.size or DATA_BYTES
        out: list[Packet] = []
        pos = req.offset
        seq = reply.seq
        offset = 0
        for i in range(BURST_PACKETS):
            chunk = bytes(f.data[pos:pos + min(DATA_BYTES, step)])
            if not chunk:
                out.append(_nak(replace(reply, seq=seq & 0xFFFF, offset=offset), Nak.END_OF_FILE))
                return out
            offset = req.offset + i * step
            out.append(replace(reply, seq=seq & 0xFFFF, opcode=Op.ACK, offset=offset, size=len(chunk),
                               data=chunk, burst_complete=int(i == BURST_PACKETS - 1)))
            if len(chunk) < step:
                offset += len(chunk)
            pos += len(chunk)
            seq += 1
        return out

    def _path_op(self, req: Packet, reply: Packet) -> Packet:
        path = _path(req)
        if path is None:
            return _nak(reply, Nak.INVALID_DATA_SIZE)
        store = self.store
        if req.opcode == Op.CREATE_DIRECTORY:
            err = store.mkdir(path)
        elif req.opcode == Op.CALC_FILE_CRC32:
            data, err = store.lookup(path)
            if data is not None:
                return replace(reply, opcode=Op.ACK, size=4, data=struct.pack("<I", crc32_ardupilot(bytes(data))))
            err = errno.ENOENT  # a directory too (its open fails), as ArduPilot SITL answers
        else:
            err = store.remove(path)
        return _errno(reply, err) if err else replace(reply, opcode=Op.ACK)

    def _rename(self, req: Packet, reply: Packet) -> Packet:
        d = req.data
        len1 = _strnlen(d, DATA_BYTES - 2)
        len2 = _strnlen(d[len1 + 1:], DATA_BYTES - (len1 + 1))
        if len1 >= len(d) or d[len1] != 0 or len1 + len2 + 1 != req.size or req.size == 0:
            return _nak(reply, Nak.INVALID_DATA_SIZE)
        old = d[:len1].decode("latin-1")
        new = d[len1 + 1:len1 + 1 + len2][:DATA_BYTES - len1 - 2].decode("latin-1")
        err = self.store.rename(old, new)
        return _errno(reply, err) if err else replace(reply, opcode=Op.ACK)

    def _list(self, req: Packet, reply: Packet) -> Packet:
        reply = replace(reply, offset=req.offset)
        path = _path(req)
        if path is None:
            return _nak(reply, Nak.INVALID_DATA_SIZE)
        entries = self.store.listdir(path)
        if entries is None:
            data, _ = self.store.lookup(path)
            return _errno(reply, errno.ENOTDIR if data is not None else errno.ENOENT)
        # as ArduPilot SITL's posix readdir: "." and ".." are entries too (first here; readdir's order is
        # the file system's). An entry is "F<name>\t<size>\0" or "D<name>\0", followed by the terminator
        # snprintf writes: two NULs between entries, as ArduPilot packs them
        entries = [(".", True, 0), ("..", True, 0), *entries]
        texts = [(f"D{n}" if is_dir else f"F{n}\t{size}").encode("latin-1") + b"\0" for n, is_dir, size in entries]
        i, skip = 0, req.offset
        while skip > 0:  # skip ``offset`` entries (those that could be sent at all)
            if i >= len(texts):
                return _nak(reply, Nak.END_OF_FILE)
            skip -= 1 if len(texts[i]) <= DATA_BYTES else 0
            i += 1
        out = b""
        for t in texts[i:]:
            if len(out) + len(t) >= DATA_BYTES:
                break  # left for the next request
            out += t + b"\0"
        if not out:
            return _nak(reply, Nak.END_OF_FILE)
        return replace(reply, opcode=Op.ACK, size=len(out), data=out)


def _nak(reply: Packet, code: Nak) -> Packet:
    return replace(reply, opcode=Op.NAK, size=1, data=bytes([code]))


def _errno(reply: Packet, err: int) -> Packet:
    """ArduPilot's ftp_error(FailErrno): EEXIST and ENOENT have codes of their own, others go in data[1]."""
    if err == errno.EEXIST:
        return _nak(reply, Nak.FILE_EXISTS)
    if err == errno.ENOENT:
        return _nak(reply, Nak.FILE_NOT_FOUND)
    return replace(reply, opcode=Op.NAK, size=2, data=bytes([Nak.FAIL_ERRNO, err & 0xFF]))


def _strnlen(data: bytes, limit: int) -> int:
    end = data.find(b"\0", 0, limit)
    return min(limit, len(data)) if end < 0 else end


def _path(req: Packet) -> str | None:
    """The request's path: its length must be ``size`` (and not 0), as ArduPilot checks; None otherwise."""
    if req.size == 0 or _strnlen(req.data, DATA_BYTES) != req.size:
        return None
    return req.data[:min(req.size, DATA_BYTES - 1)].decode("latin-1")


__all__ = ["DATA_BYTES", "FileStore", "FtpServer", "Nak", "Op", "Packet", "crc32_ardupilot"]
