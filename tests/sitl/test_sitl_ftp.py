"""MAVLink FTP on the SITL vehicle, over real UDP with a raw pymavlink GCS: the store, ArduPilot's CRC, the
request/reply rules of ArduPilot's GCS_FTP (one session, repeats answered from the last reply, NAK codes,
listing packing, burst reads), signing."""

from __future__ import annotations

import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.ftp import DATA_BYTES, FileStore, Nak, Op, Packet, crc32_ardupilot
from tests.sitl.conftest import Gcs, fly

KEY = bytes(range(32))


def _crc_bitwise(data: bytes, crc: int = 0) -> int:
    """ArduPilot's crc32_small (AP_Math/crc.cpp), bit by bit: the reference the table version must match."""
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ (0xEDB88320 & -(crc & 1))
    return crc


def test_crc32_is_ardupilots_not_zlibs() -> None:
    import zlib

    data = bytes(range(256)) * 5 + b"show"
    assert crc32_ardupilot(data) == _crc_bitwise(data)
    assert crc32_ardupilot(b"\x01") == 0x77073096  # crc32_tab[1]: one byte from 0 is a table entry
    assert crc32_ardupilot(b"123456789") == 0x2DFD2D88  # init 0, no final xor ("JAMCRC" inverted)
    assert crc32_ardupilot(b"123456789") != zlib.crc32(b"123456789")
    # chained as ArduPilot's AP_Filesystem::crc32 does it, 64 bytes at a time
    crc = 0
    for k in range(0, len(data), 64):
        crc = crc32_ardupilot(data[k:k + 64], crc)
    assert crc == crc32_ardupilot(data)


def test_store_paths_dirs_and_errors() -> None:
    import errno

    s = FileStore()
    assert s.listdir("/") == [("collmot", True, 0)]
    assert s.write("/collmot/show.skyb", b"abc") == 0
    assert s.read("collmot/show.skyb") == s.read("/collmot//show.skyb") == b"abc"
    assert s.read("/nope") is None and s.read("/../etc/passwd") is None
    assert s.write("/missing/x", b"") == errno.ENOENT
    assert s.mkdir("/collmot") == errno.EEXIST
    assert s.remove("/collmot") == errno.EISDIR  # not empty
    assert s.rename("/collmot/show.skyb", "/show.skyb") == 0 and s.read("/show.skyb") == b"abc"
    assert s.remove("/collmot") == 0 and s.listdir("/") == [("show.skyb", False, 3)]


class Ftp:
    """A raw FTP requester on a test Gcs: one request, its replies."""

    def __init__(self, world, gcs: Gcs, session: int = 7) -> None:
        self.world, self.gcs, self.session, self.seq = world, gcs, session, 100

    def send(self, op: int, data: bytes = b"", offset: int = 0, size: int | None = None, seq: int | None = None,
             session: int | None = None) -> list[Packet]:
        if seq is None:
            self.seq += 1
            seq = self.seq
        p = Packet(seq=seq, session=self.session if session is None else session, opcode=op,
                   size=len(data) if size is None else size, offset=offset, data=data)
        self.gcs.mav.file_transfer_protocol_send(0, 1, 1, list(p.encode()))
        fly(self.world, self.gcs, 0.03, chunk_s=0.01)
        out = [Packet.decode(bytes(m.payload)) for m in self.gcs.log if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
        self.gcs.log.clear()
        return out

    def one(self, *a, **kw) -> Packet:
        replies = self.send(*a, **kw)
        assert len(replies) == 1, replies
        return replies[0]


def _nak(p: Packet) -> int:
    assert p.opcode == Op.NAK, p
    return p.data[0]


@pytest.fixture
def ftp(one):
    world, gcs = one
    gcs.log.clear()
    return Ftp(world, gcs)


def test_upload_crc_listing_and_hook(ftp) -> None:
    v = ftp.world.vehicles[1]
    written: list[str] = []
    v.files.on_written = written.append
    r = ftp.one(Op.CREATE_FILE, b"/collmot/show.skyb")
    assert (r.opcode, r.req_opcode, r.seq, r.session) == (Op.ACK, Op.CREATE_FILE, ftp.seq + 1, 7)
    body = bytes(range(256)) * 2
    for off in range(0, len(body), DATA_BYTES):
        r = ftp.one(Op.WRITE_FILE, body[off:off + DATA_BYTES], offset=off)
        assert r.opcode == Op.ACK and r.offset == off
    assert written == []  # not before the file is closed
    assert ftp.one(Op.TERMINATE_SESSION).opcode == Op.ACK
    assert written == ["/collmot/show.skyb"] and v.files.read("/collmot/show.skyb") == body
    r = ftp.one(Op.CALC_FILE_CRC32, b"/collmot/show.skyb")
    assert r.opcode == Op.ACK and r.size == 4 and struct.unpack("<I", r.data[:4])[0] == crc32_ardupilot(body)
    ftp.one(Op.CREATE_DIRECTORY, b"/collmot/sub")
    r = ftp.one(Op.LIST_DIRECTORY, b"/collmot")
    # ArduPilot packs "F<name>\t<size>\0" / "D<name>\0" and snprintf's terminator: two NULs between entries
    # (and "." and ".." first, as ArduPilot SITL's readdir lists them)
    assert r.data[:r.size] == b"D.\0\0D..\0\0Fshow.skyb\t512\0\0Dsub\0\0"
    assert _nak(ftp.one(Op.LIST_DIRECTORY, b"/collmot", offset=4)) == Nak.END_OF_FILE
    assert ftp.one(Op.LIST_DIRECTORY, b"/collmot", offset=3).data[:6] == b"Dsub\0\0"
    r = ftp.one(Op.LIST_DIRECTORY, b"/collmot/show.skyb")
    assert (r.data[0], r.data[1]) == (Nak.FAIL_ERRNO, 20)  # ENOTDIR


def test_a_repeated_request_is_answered_from_the_last_reply_not_done_again(ftp) -> None:
    v = ftp.world.vehicles[1]
    ftp.one(Op.CREATE_FILE, b"/collmot/a")
    first = ftp.one(Op.WRITE_FILE, b"first", offset=0)
    again = ftp.one(Op.WRITE_FILE, b"XXXXXXXX", offset=0, seq=ftp.seq)  # same seq: its ACK was "lost"
    assert again == first
    ftp.one(Op.TERMINATE_SESSION)
    assert v.files.read("/collmot/a") == b"first"
    # the repeat rule is about the LAST reply only: an older seq is done again (a write is idempotent)
    ftp.one(Op.OPEN_FILE_WO, b"/collmot/a")
    ftp.one(Op.WRITE_FILE, b"12", offset=0, seq=500)
    ftp.one(Op.WRITE_FILE, b"34", offset=2, seq=501)
    r = ftp.one(Op.WRITE_FILE, b"ab", offset=0, seq=500)
    assert r.opcode == Op.ACK and r.seq == 501
    ftp.one(Op.TERMINATE_SESSION)
    assert v.files.read("/collmot/a") == b"ab34t"


def test_naks_as_ardupilot(ftp) -> None:
    assert _nak(ftp.one(Op.OPEN_FILE_RO, b"/nope")) == Nak.FILE_NOT_FOUND
    assert _nak(ftp.one(Op.OPEN_FILE_RO, b"/collmot")) == Nak.FILE_NOT_FOUND  # a directory (ArduPilot SITL)
    assert _nak(ftp.one(Op.CALC_FILE_CRC32, b"/collmot")) == Nak.FILE_NOT_FOUND
    assert _nak(ftp.one(Op.CREATE_FILE, b"/nodir/x")) == Nak.FILE_NOT_FOUND
    assert _nak(ftp.one(Op.OPEN_FILE_RO, b"/collmot/x", size=3)) == Nak.INVALID_DATA_SIZE  # size != strlen
    assert _nak(ftp.one(Op.WRITE_FILE, b"x" * 10, size=240)) == Nak.INVALID_DATA_SIZE
    assert _nak(ftp.one(Op.READ_FILE, size=10)) == Nak.FILE_NOT_FOUND  # no file open
    assert _nak(ftp.one(Op.CREATE_DIRECTORY, b"/collmot")) == Nak.FILE_EXISTS
    assert _nak(ftp.one(Op.TRUNCATE_FILE, b"/collmot")) == Nak.FAIL  # unsupported in ArduPilot
    r = ftp.one(Op.REMOVE_FILE, b"/")
    assert (r.data[0], r.data[1], r.size) == (Nak.FAIL_ERRNO, 21, 2)  # errno EISDIR rides along
    ftp.one(Op.CREATE_FILE, b"/collmot/f")
    assert _nak(ftp.one(Op.READ_FILE, size=10)) == Nak.FAIL  # open for writing
    assert _nak(ftp.one(Op.CREATE_FILE, b"/collmot/g")) == Nak.FAIL  # one file per session
    ftp.one(Op.TERMINATE_SESSION)
    ftp.one(Op.OPEN_FILE_RO, b"/collmot/f")
    assert _nak(ftp.one(Op.READ_FILE, offset=0, size=10)) == Nak.END_OF_FILE  # empty file


def test_one_session_another_waits_until_the_open_file_is_idle(ftp) -> None:
    ftp.one(Op.CREATE_FILE, b"/collmot/mine")
    ftp.one(Op.WRITE_FILE, b"half", offset=0)
    assert _nak(ftp.one(Op.LIST_DIRECTORY, b"/", session=9)) == Nak.INVALID_SESSION
    assert ftp.one(Op.TERMINATE_SESSION, session=9).opcode == Op.ACK  # another's: ACKed, closes nothing
    assert _nak(ftp.one(Op.CREATE_FILE, b"/collmot/theirs", session=9)) == Nak.INVALID_SESSION
    written: list[str] = []
    ftp.world.vehicles[1].files.on_written = written.append
    fly(ftp.world, ftp.gcs, 3.1)  # vehicle time: ArduPilot's FTP_SESSION_TIMEOUT is 3 s
    assert ftp.one(Op.CREATE_FILE, b"/collmot/theirs", session=9).opcode == Op.ACK
    assert written == ["/collmot/mine"]  # the stale file was closed for the new session
    assert _nak(ftp.one(Op.WRITE_FILE, b"late", offset=4)) == Nak.INVALID_SESSION  # the old one is out


def test_read_and_burst_read(ftp) -> None:
    body = bytes(range(251)) * 3  # 753 bytes: 3 full chunks and a short one
    ftp.world.vehicles[1].files.write("/collmot/r", body)
    r = ftp.one(Op.OPEN_FILE_RO, b"/collmot/r")
    assert r.opcode == Op.ACK and struct.unpack("<I", r.data[:4])[0] == len(body)
    r = ftp.one(Op.READ_FILE, offset=700, size=DATA_BYTES)
    assert r.data[:r.size] == body[700:] and r.offset == 700
    burst = ftp.send(Op.BURST_READ_FILE, offset=0, size=0)
    acks = [p for p in burst if p.opcode == Op.ACK]
    assert b"".join(p.data[:p.size] for p in acks) == body
    assert [p.seq for p in burst] == list(range(ftp.seq + 1, ftp.seq + 1 + len(burst)))
    assert _nak(burst[-1]) == Nak.END_OF_FILE and burst[-1].offset == len(body)


def test_ftp_obeys_signing(world_factory, make_gcs) -> None:
    world, port = world_factory(1, signing_key=KEY)
    signed, rogue = make_gcs(port, KEY), make_gcs(port)
    for g in (signed, rogue):
        g.hello()
    fly(world, [signed, rogue], 0.2)
    Ftp(world, rogue).send(Op.CREATE_FILE, b"/collmot/evil")
    assert world.vehicles[1].files.read("/collmot/evil") is None
    assert not [m for m in rogue.log if m.get_type() == "FILE_TRANSFER_PROTOCOL"]
    r = Ftp(world, signed).one(Op.CREATE_FILE, b"/collmot/good")
    assert r.opcode == Op.ACK and world.vehicles[1].files.read("/collmot/good") == b""
    assert world.endpoints[1].counters.rejected_signature >= 1


def test_ftp_for_another_component_is_not_served(ftp) -> None:
    p = Packet(seq=1, session=1, opcode=Op.CREATE_FILE, size=10, data=b"/collmot/c")
    ftp.gcs.mav.file_transfer_protocol_send(0, 1, mavlink.MAV_COMP_ID_CAMERA, list(p.encode()))
    fly(ftp.world, ftp.gcs, 0.03, chunk_s=0.01)
    assert ftp.world.vehicles[1].files.read("/collmot/c") is None
