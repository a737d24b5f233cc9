"""MAVLink FTP client (FILE_TRANSFER_PROTOCOL, id 110) over a :class:`gcs.links.Fleet`, fitted to
ArduPilot's server (``GCS_MAVLink/GCS_FTP.cpp``): upload with CRC check, read, list, remove, mkdir.

Entry point for a fleet (``clipswarm fly --mode onboard`` uploads the show to every vehicle)::

    results = upload_fleet(fleet, "/collmot/show.skyb", skyb_bytes,
                           on_progress=lambda sysid, done, total: ...)
    # {sysid: UploadResult}; result.ok, result.error (an FtpError) per vehicle

Every vehicle proceeds at once, one thread, the fleet's sockets (``Fleet.poll``). ArduPilot keeps ONE
FTP session per vehicle, so one operation per vehicle at a time; within an upload up to ``window``
WriteFile requests are in flight (ArduPilot queues 5 requests; a write is a seek and a write, so a
repeated one is harmless). How losses are handled, as ArduPilot answers:

- every request is sent again after ``reply_timeout_s`` with the same seq (ArduPilot answers a repeat
  of its last request from its last reply, without doing it twice), up to ``retries`` times;
- a session break -- a request unanswered after every retry, or a NAK that says the file is no longer
  open (InvalidSession, FileNotFound: the session was taken over) -- ends the session (TerminateSession)
  and opens the file again (OpenFileWO, a new session id) to write what was not yet acknowledged: the
  upload resumes at the last acknowledged offset, up to ``resumes`` times;
- a file left open by another session is ArduPilot's until it has been idle 3 s: an open refused with
  InvalidSession (or Fail, our own stale session) waits ``busy_wait_s`` and tries again;
- the upload ends with TerminateSession and CalcFileCRC32, compared with the CRC of what was sent
  (ArduPilot's ``crc_crc32``: not zlib's CRC-32, see :func:`crc32_ardupilot`).
"""

from __future__ import annotations

import math
import random
import struct
import time
from collections import deque
from collections.abc import Callable, Generator, Iterable, Mapping
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

from gcs.errors import FtpCrcMismatch, FtpError, FtpNak, FtpTimeout
from gcs.links import Fleet, Link
from shows.flags import bounded, validate
from shows.skyb import crc32_ap as crc32_ardupilot  # ArduPilot's crc_crc32, the .skyb header's too

#: where Skybrush's firmware reads its show
SHOW_PATH = "/collmot/show.skyb"
#: FILE_TRANSFER_PROTOCOL payload and the FTP header in it, bytes
PAYLOAD_BYTES = 251
HEADER_BYTES = 12
#: the most data one request or reply carries
DATA_BYTES = PAYLOAD_BYTES - HEADER_BYTES
_HEADER = struct.Struct("<HBBBBBxI")


class Op(IntEnum):
    """FTP opcodes (MAVLink's MAV_FTP_OPCODE)."""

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
    """NAK codes (MAVLink's MAV_FTP_ERR)."""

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


#: how errors name the operations
OP_NAMES = {op: "".join(w.capitalize() for w in op.name.split("_")) for op in Op}
OP_NAMES.update({Op.CALC_FILE_CRC32: "CalcFileCRC32", Op.OPEN_FILE_RO: "OpenFileRO", Op.OPEN_FILE_WO: "OpenFileWO"})


@dataclass(frozen=True)
class FtpConfig:
    """Timing and pipelining of MAVLink FTP (wall-clock seconds)."""

    reply_timeout_s: float = bounded(0.3, ge=0.01, le=60, unit="s")
    """Send an FTP request again (same seq) when its reply has not come within this long."""
    retries: int = bounded(10, ge=0, le=1000)
    """Sends of one request after the first before it counts as a session break."""
    window: int = bounded(4, ge=1, le=5)
    """WriteFile/ReadFile requests in flight per vehicle (ArduPilot queues at most 5 and drops the rest)."""
    resumes: int = bounded(3, ge=0, le=100)
    """Session breaks an upload or read survives (each reopens the file and goes on where it was)."""
    busy_wait_s: float = bounded(3.5, ge=0, le=60, unit="s")
    """Wait this long for a file another session holds open (ArduPilot frees it after 3 s idle)."""

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class Reply:
    """One FTP reply, decoded (``data`` cut to ``size``)."""

    seq: int
    session: int
    opcode: int
    size: int
    req_opcode: int
    burst_complete: int
    offset: int
    data: bytes

    @classmethod
    def decode(cls, payload: bytes) -> Reply:
        """From a FILE_TRANSFER_PROTOCOL payload (zero-padded to 251 bytes)."""
        raw = bytes(payload)[:PAYLOAD_BYTES].ljust(PAYLOAD_BYTES, b"\0")
        seq, session, opcode, size, req_opcode, burst, offset = _HEADER.unpack_from(raw)
        return cls(seq, session, opcode, size, req_opcode, burst, offset,
                   raw[HEADER_BYTES:HEADER_BYTES + min(size, DATA_BYTES)])

    @property
    def nak(self) -> int | None:
        """The NAK code (None for an ACK)."""
        return None if self.opcode == Op.ACK else (self.data[0] if self.data else int(Nak.FAIL))


@dataclass(frozen=True)
class DirEntry:
    """One entry of a directory listing."""

    name: str
    is_dir: bool
    size_bytes: int = 0


@dataclass
class UploadResult:
    """How the upload to one vehicle went. ``error`` is None when ``ok``."""

    sysid: int
    path: str
    size_bytes: int
    ok: bool = False
    crc32: int | None = None
    elapsed_s: float = 0.0
    #: requests answered (first tries and repeats that got their reply)
    round_trips: int = 0
    #: requests sent again (a reply lost or late)
    retries: int = 0
    #: session breaks survived by reopening the file
    resumes: int = 0
    error: FtpError | None = None


@dataclass
class _Request:
    op: int
    data: bytes = b""
    offset: int = 0
    size: int | None = None
    #: filled in by the channel
    seq: int = -1
    session: int = 0
    sent_s: float = 0.0
    attempts: int = 0
    #: the channel's transmission counter at this request's latest and first sending
    tx: int = -1
    first_tx: int = -1


@dataclass(frozen=True)
class _Done:
    """A request's end: its reply, or None when it went unanswered after every retry."""

    request: _Request
    reply: Reply | None


#: what an operation yields: requests to send, or seconds to wait (it is then sent None)
_Step = list[_Request] | float
#: an operation: sent the _Done of one of its requests (None after a wait); returns its value
_Op = Generator[_Step, Any, Any]


class _Channel:
    """The FTP exchange with one vehicle: seq numbers, requests in flight, retries, counters."""

    def __init__(self, link: Link, cfg: FtpConfig, rng: random.Random) -> None:
        self.link, self.cfg = link, cfg
        # a fresh start: ArduPilot answers a request that looks like a repeat of its last one (same
        # sender, session and seq) from its last reply, even one a previous client got
        self.seq = rng.randrange(1 << 16)
        #: the session id the next request carries (ArduPilot adopts whatever the client sends)
        self.session = rng.randrange(255)
        self.inflight: dict[int, _Request] = {}
        self.tx = 0
        self.done: deque[_Done] = deque()
        self.round_trips = 0
        self.retries = 0

    def send(self, req: _Request, now: float) -> None:
        req.seq, req.session = self.seq, self.session
        self.seq = (self.seq + 1) & 0xFFFF
        self.inflight[req.seq] = req
        self._transmit(req, now)

    def _transmit(self, req: _Request, now: float) -> None:
        size = len(req.data) if req.size is None else req.size
        head = _HEADER.pack(req.seq, req.session, req.op, size, 0, 0, req.offset)
        payload = (head + req.data[:DATA_BYTES]).ljust(PAYLOAD_BYTES, b"\0")
        self.tx += 1
        req.sent_s, req.attempts, req.tx = now, req.attempts + 1, self.tx
        if req.first_tx < 0:
            req.first_tx = self.tx
        link = self.link
        link.mav.file_transfer_protocol_send(0, link.mav_sysid, 1, list(payload))

    def on_message(self, msg: Any) -> None:
        if msg.target_system not in (0, self.link.mav.srcSystem):
            return
        reply = Reply.decode(bytes(msg.payload))
        req = self.inflight.get((reply.seq - 1) & 0xFFFF)
        if req is None or reply.req_opcode != req.op or reply.session != req.session:
            return  # a late duplicate, a burst packet, or someone else's
        if reply.opcode not in (Op.ACK, Op.NAK):
            return
        del self.inflight[req.seq]
        self.round_trips += 1
        self.done.append(_Done(req, reply))
        # the vehicle answers in order: a request sent before this one and still unanswered was lost
        # (or its reply was): send it again now rather than after its timeout
        now = time.monotonic()
        for other in list(self.inflight.values()):
            if other.tx < req.first_tx and other.attempts <= self.cfg.retries:
                self.retries += 1
                self._transmit(other, now)

    def service(self, now: float) -> None:
        for seq, req in list(self.inflight.items()):
            if now - req.sent_s < self.cfg.reply_timeout_s:
                continue
            if req.attempts > self.cfg.retries:
                del self.inflight[seq]
                self.done.append(_Done(req, None))
                continue
            self.retries += 1
            self._transmit(req, now)

    def next_deadline(self) -> float:
        return min((r.sent_s + self.cfg.reply_timeout_s for r in self.inflight.values()), default=math.inf)


class _Job:
    """One operation (a generator) on one channel."""

    def __init__(self, ch: _Channel, op: _Op) -> None:
        self.ch, self.op = ch, op
        self.finished = False
        self.value: Any = None
        self.error: FtpError | None = None
        #: when a waiting operation is to go on (0: it waits for replies instead)
        self.wake_s = 0.0
        self.started = False

    def step(self, feed: _Done | None, now: float) -> None:
        try:
            out = self.op.send(feed) if self.started else next(self.op)
            self.started = True
        except StopIteration as stop:
            self.finished, self.value = True, stop.value
            return
        except FtpError as exc:
            self.finished, self.error = True, exc
            return
        if isinstance(out, list):
            self.wake_s = 0.0
            for req in out:
                self.ch.send(req, now)
        else:
            self.wake_s = now + float(out)


class FtpClient:
    """MAVLink FTP on every vehicle of ``fleet`` (installs itself as each link's ``on_ftp``)."""

    def __init__(self, fleet: Fleet, config: FtpConfig | None = None) -> None:
        self.fleet = fleet
        self.cfg = config or FtpConfig()
        rng = random.Random()  # seeded from the OS: see _Channel
        self.channels = {link.sysid: _Channel(link, self.cfg, rng) for link in fleet.links}
        #: the hooks this client replaced (restored by close)
        self._before = {link.sysid: link.on_ftp for link in fleet.links}
        for link in fleet.links:
            link.on_ftp = self._on_ftp

    def _on_ftp(self, link: Link, msg: Any) -> None:
        ch = self.channels.get(link.sysid)
        if ch is not None:
            ch.on_message(msg)

    def close(self) -> None:
        """Uninstall from the links (the hooks that were there come back)."""
        for link in self.fleet.links:
            if link.on_ftp == self._on_ftp:
                link.on_ftp = self._before.get(link.sysid)

    # ------------------------------------------------------------------ the loop
    def run(self, ops: Mapping[int, _Op]) -> dict[int, Any]:
        """Run one operation per vehicle (sysid -> generator) until all end; sysid -> value or FtpError."""
        jobs = {sysid: _Job(self.channels[sysid], op) for sysid, op in ops.items()}
        now = time.monotonic()
        for job in jobs.values():
            job.ch.inflight.clear()
            job.ch.done.clear()
            job.step(None, now)
        while not all(j.finished for j in jobs.values()):
            live = [j for j in jobs.values() if not j.finished]
            wake = min(min(j.ch.next_deadline() for j in live),
                       min((j.wake_s for j in live if j.wake_s > 0), default=math.inf))
            self.fleet.poll(max(0.0, min(0.05, wake - time.monotonic())))
            now = time.monotonic()
            for job in live:
                ch = job.ch
                ch.service(now)
                while ch.done and not job.finished:
                    job.step(ch.done.popleft(), now)
                if not job.finished and job.wake_s > 0 and now >= job.wake_s and not ch.inflight:
                    job.step(None, now)
        for job in jobs.values():
            job.ch.inflight.clear()
        return {sysid: (j.error if j.error is not None else j.value) for sysid, j in jobs.items()}

    def _one(self, sysid: int, op: _Op) -> Any:
        out = self.run({sysid: op})[sysid]
        if isinstance(out, FtpError):
            raise out
        return out

    # ------------------------------------------------------------------ one vehicle
    def upload(self, sysid: int, path: str, data: bytes,
               on_progress: Callable[[int, int, int], None] | None = None) -> UploadResult:
        """Write ``data`` to ``path`` on one vehicle and check its CRC; raises FtpError."""
        res = self.upload_many(path, {sysid: data}, on_progress)[sysid]
        if res.error is not None:
            raise res.error
        return res

    def read(self, sysid: int, path: str) -> bytes:
        """The contents of ``path`` on one vehicle (OpenFileRO, ReadFile pipelined); raises FtpError."""
        return bytes(self._one(sysid, _read(self.channels[sysid], path)))

    def list_dir(self, sysid: int, path: str) -> list[DirEntry]:
        """The entries of a directory on one vehicle ('.' and '..' left out); raises FtpError."""
        return list(self._one(sysid, _list(self.channels[sysid], path)))

    def remove(self, sysid: int, path: str, missing_ok: bool = False) -> None:
        """Remove a file (or an empty directory) on one vehicle; raises FtpError (FtpNak FileNotFound)."""
        self._one(sysid, _simple(self.channels[sysid], Op.REMOVE_FILE, path,
                                 ok_naks=(Nak.FILE_NOT_FOUND,) if missing_ok else ()))

    def mkdir(self, sysid: int, path: str, exist_ok: bool = True) -> None:
        """Make one directory on one vehicle; raises FtpError (FtpNak FileExists unless ``exist_ok``)."""
        self._one(sysid, _simple(self.channels[sysid], Op.CREATE_DIRECTORY, path,
                                 ok_naks=(Nak.FILE_EXISTS,) if exist_ok else ()))

    def crc32(self, sysid: int, path: str) -> int:
        """The vehicle's CalcFileCRC32 of ``path`` (compare with :func:`crc32_ardupilot`); raises FtpError."""
        return int(self._one(sysid, _crc(self.channels[sysid], path)))

    # ------------------------------------------------------------------ many vehicles
    def upload_many(self, path: str, data: Mapping[int, bytes],
                    on_progress: Callable[[int, int, int], None] | None = None) -> dict[int, UploadResult]:
        """Upload to every vehicle of ``data`` (sysid -> bytes) at once; never raises FtpError: each
        vehicle's :class:`UploadResult` says how it went."""
        t0 = time.monotonic()
        results = {s: UploadResult(s, path, len(d)) for s, d in data.items()}
        before = {s: (self.channels[s].round_trips, self.channels[s].retries) for s in data}
        ops = {s: _upload(self.channels[s], path, bytes(d), self.cfg, results[s], on_progress) for s, d in data.items()}
        out = self.run(ops)
        for s, res in results.items():
            ch = self.channels[s]
            res.round_trips = ch.round_trips - before[s][0]
            res.retries = ch.retries - before[s][1]
            if isinstance(out[s], FtpError):
                res.ok, res.error = False, out[s]
            if res.elapsed_s == 0.0:
                res.elapsed_s = time.monotonic() - t0
        return results

    def read_many(self, path: str, sysids: Iterable[int]) -> dict[int, bytes | FtpError]:
        """Read ``path`` from every vehicle of ``sysids`` at once: sysid -> bytes, or the FtpError."""
        return self.run({s: _read(self.channels[s], path) for s in sysids})


def upload_fleet(fleet: Fleet, path: str, data: bytes | Mapping[int, bytes], sysids: Iterable[int] | None = None,
                 on_progress: Callable[[int, int, int], None] | None = None,
                 config: FtpConfig | None = None) -> dict[int, UploadResult]:
    """Upload one file to many vehicles at once and check each vehicle's CRC32 of it.

    ``data``: the same bytes for every vehicle of ``sysids`` (default: the whole fleet), or a mapping
    sysid -> bytes (a file of its own per vehicle). ``on_progress(sysid, bytes_acknowledged,
    total_bytes)`` is called as writes are acknowledged (and once more at the end of a good upload).
    Returns sysid -> :class:`UploadResult`; ``result.ok`` or ``result.error`` (an
    :class:`gcs.errors.FtpError`: FtpNak, FtpTimeout, FtpCrcMismatch, each naming the vehicle). It never
    raises for one vehicle's failure: the caller decides (e.g. refuse to fly with any vehicle not ok).
    """
    if isinstance(data, (bytes, bytearray, memoryview)):
        ids = [link.sysid for link in fleet.links] if sysids is None else list(sysids)
        per = {s: bytes(data) for s in ids}
    else:
        per = {s: bytes(d) for s, d in data.items()}
    client = FtpClient(fleet, config)
    try:
        return client.upload_many(path, per, on_progress)
    finally:
        client.close()


# ---------------------------------------------------------------------- the operations (generators)
def _path_bytes(path: str) -> bytes:
    raw = path.encode("utf-8")
    if not raw or len(raw) > DATA_BYTES - 1 or b"\0" in raw:
        raise ValueError(f"FTP path must be 1..{DATA_BYTES - 1} bytes without NUL, got {path!r}")
    return raw


def _nak_error(ch: _Channel, done: _Done, path: str) -> FtpError:
    op = OP_NAMES.get(Op(done.request.op), str(done.request.op)) if done.request.op in Op._value2member_map_ \
        else str(done.request.op)
    if done.reply is None:
        return FtpTimeout(ch.link.sysid, op, path, done.request.attempts, ch.cfg.reply_timeout_s)
    code = done.reply.nak or 0
    name = Nak(code).name if code in Nak._value2member_map_ else f"code {code}"
    err = done.reply.data[1] if code == Nak.FAIL_ERRNO and len(done.reply.data) > 1 else None
    return FtpNak(ch.link.sysid, op, path, code, name, err)


def _request(ch: _Channel, op: int, path: str, data: bytes = b"", offset: int = 0,
             busy_tries: int = 0) -> Generator[_Step, Any, _Done]:
    """One request, answered or not; a NAK InvalidSession (a file another session holds) waits
    ``busy_wait_s`` and tries again with a new session id, ``busy_tries`` times."""
    while True:
        done = yield [_Request(op, data or _path_bytes(path), offset)]
        if busy_tries > 0 and done.reply is not None and done.reply.nak == Nak.INVALID_SESSION:
            busy_tries -= 1
            ch.session = (ch.session + 1) & 0xFF
            yield ch.cfg.busy_wait_s
            continue
        return done


def _simple(ch: _Channel, op: int, path: str, ok_naks: tuple[int, ...] = ()) -> _Op:
    done = yield from _request(ch, op, path, busy_tries=ch.cfg.resumes)
    if done.reply is None or (done.reply.nak is not None and done.reply.nak not in ok_naks):
        raise _nak_error(ch, done, path)
    return done.reply


def _crc(ch: _Channel, path: str) -> _Op:
    reply = yield from _simple(ch, Op.CALC_FILE_CRC32, path)
    return struct.unpack("<I", reply.data[:4].ljust(4, b"\0"))[0]


def _terminate(ch: _Channel) -> Generator[_Step, Any, bool]:
    """TerminateSession of the channel's session; True when acknowledged."""
    done = yield [_Request(Op.TERMINATE_SESSION)]
    return done.reply is not None


def _open(ch: _Channel, op: int, path: str) -> Generator[_Step, Any, Reply]:
    """CreateFile / OpenFileWO / OpenFileRO, through a file another session (or our stale one) holds."""
    for _ in range(ch.cfg.resumes + 1):
        done = yield from _request(ch, op, path)
        nak = done.reply.nak if done.reply is not None else None
        if done.reply is not None and nak is None:
            return done.reply
        if nak == Nak.FAIL:  # a file is open in our session (a stale one of ours): close it, go again
            yield from _terminate(ch)
            continue
        if nak == Nak.INVALID_SESSION:  # another session's, active: ArduPilot frees it after 3 s idle
            ch.session = (ch.session + 1) & 0xFF
            yield ch.cfg.busy_wait_s
            continue
        raise _nak_error(ch, done, path)
    raise _nak_error(ch, done, path)


def _upload(ch: _Channel, path: str, data: bytes, cfg: FtpConfig, res: UploadResult,
            on_progress: Callable[[int, int, int], None] | None) -> _Op:
    t0 = time.monotonic()
    _path_bytes(path)
    try:
        res = yield from _upload_body(ch, path, data, cfg, res, on_progress)
    except FtpNak:
        yield from _terminate(ch)  # leave no file open on the vehicle (its one session is everyone's)
        raise
    res.elapsed_s = time.monotonic() - t0
    return res


def _upload_body(ch: _Channel, path: str, data: bytes, cfg: FtpConfig, res: UploadResult,
                 on_progress: Callable[[int, int, int], None] | None) -> _Op:
    sysid, total = ch.link.sysid, len(data)
    yield from _open(ch, Op.CREATE_FILE, path)
    todo = deque(range(0, total, DATA_BYTES))
    acked = 0
    inflight = 0
    while todo or inflight:
        send: list[_Request] = []
        while todo and inflight + len(send) < cfg.window:
            off = todo.popleft()
            send.append(_Request(Op.WRITE_FILE, data[off:off + DATA_BYTES], off))
        inflight += len(send)
        done = yield send
        inflight -= 1
        req, reply = done.request, done.reply
        if reply is not None and reply.nak is None:
            acked += len(req.data)
            if on_progress is not None:
                on_progress(sysid, acked, total)
            continue
        todo.appendleft(req.offset)  # not written (or not known to be): again, after a resume if need be
        if reply is not None and reply.nak not in (Nak.INVALID_SESSION, Nak.FILE_NOT_FOUND):
            raise _nak_error(ch, done, path)
        # a session break: let what is in flight end, then reopen and go on where the acks stopped
        while inflight:
            late = yield []
            inflight -= 1
            if late.reply is not None and late.reply.nak is None:
                acked += len(late.request.data)
            else:
                todo.appendleft(late.request.offset)
        fresh = yield from _resume(ch, path, done, cfg, res)
        todo = deque(range(0, total, DATA_BYTES)) if fresh else deque(sorted(todo))
        if fresh:
            acked = 0
    closed = yield from _terminate(ch)
    if not closed:
        raise FtpTimeout(sysid, "TerminateSession", path, cfg.retries + 1, cfg.reply_timeout_s)
    remote = yield from _crc(ch, path)
    local = crc32_ardupilot(data)
    res.crc32 = remote
    if remote != local:
        raise FtpCrcMismatch(sysid, path, local, remote)
    res.ok = True
    if on_progress is not None:
        on_progress(sysid, total, total)
    return res


def _resume(ch: _Channel, path: str, broke: _Done, cfg: FtpConfig, res: UploadResult) -> Generator[_Step, Any, bool]:
    """After a session break: close the old session, open the file again (OpenFileWO, a new session);
    True when the file had gone and was created anew (everything is to be written again)."""
    while True:
        if res.resumes >= cfg.resumes:
            raise _nak_error(ch, broke, path)
        res.resumes += 1
        yield from _terminate(ch)
        ch.session = (ch.session + 1) & 0xFF
        try:
            yield from _open(ch, Op.OPEN_FILE_WO, path)
            return False
        except FtpTimeout:
            continue  # the link is still down: another try, while there are resumes left
        except FtpNak as exc:
            if exc.code != Nak.FILE_NOT_FOUND:
                raise
        yield from _open(ch, Op.CREATE_FILE, path)
        return True


def _read(ch: _Channel, path: str) -> _Op:
    cfg = ch.cfg
    reply = yield from _open(ch, Op.OPEN_FILE_RO, path)
    size = struct.unpack("<I", reply.data[:4].ljust(4, b"\0"))[0]
    buf = bytearray(size)
    todo = deque(range(0, size, DATA_BYTES))
    inflight = 0
    breaks = 0
    while todo or inflight:
        send: list[_Request] = []
        while todo and inflight + len(send) < cfg.window:
            send.append(_Request(Op.READ_FILE, b"", todo.popleft(), size=DATA_BYTES))
        inflight += len(send)
        done = yield send
        inflight -= 1
        r = done.reply
        if r is not None and r.nak is None:
            buf[r.offset:r.offset + len(r.data)] = r.data
            continue
        if r is not None and r.nak == Nak.END_OF_FILE:
            continue  # the file is shorter than it was said to be: what was read is the file
        todo.appendleft(done.request.offset)
        if (r is not None and r.nak not in (Nak.INVALID_SESSION, Nak.FILE_NOT_FOUND)) or breaks >= cfg.resumes:
            raise _nak_error(ch, done, path)
        while inflight:
            late = yield []
            inflight -= 1
            if late.reply is not None and late.reply.nak is None:
                buf[late.reply.offset:late.reply.offset + len(late.reply.data)] = late.reply.data
            elif late.reply is None or late.reply.nak != Nak.END_OF_FILE:
                todo.appendleft(late.request.offset)
        while True:
            breaks += 1
            yield from _terminate(ch)
            ch.session = (ch.session + 1) & 0xFF
            try:
                yield from _open(ch, Op.OPEN_FILE_RO, path)
                break
            except FtpTimeout:
                if breaks >= cfg.resumes:
                    raise
    yield from _terminate(ch)
    return bytes(buf)


def _list(ch: _Channel, path: str) -> _Op:
    entries: list[DirEntry] = []
    index = 0
    while True:
        done = yield from _request(ch, Op.LIST_DIRECTORY, path, offset=index, busy_tries=ch.cfg.resumes)
        r = done.reply
        if r is not None and r.nak == Nak.END_OF_FILE:
            return entries
        if r is None or r.nak is not None:
            raise _nak_error(ch, done, path)
        texts = [t for t in r.data.split(b"\0") if t]
        if not texts:
            return entries
        for t in texts:
            index += 1
            kind, rest = t[:1], t[1:].decode("utf-8", "replace")
            if kind == b"F":
                name, _, size = rest.partition("\t")
                entries.append(DirEntry(name, False, int(size) if size.isdigit() else 0))
            elif kind == b"D" and rest not in (".", ".."):
                entries.append(DirEntry(rest, True))


__all__ = ["DirEntry", "FtpClient", "FtpConfig", "SHOW_PATH", "UploadResult", "crc32_ardupilot", "upload_fleet"]
