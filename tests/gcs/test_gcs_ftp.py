"""The ground station's MAVLink FTP client against real SITL vehicles over UDP: a fleet upload checked by
CRC, read back and listed; 10 % packet loss; a session break resumed; signing; refusals named."""

from __future__ import annotations

import os
import threading

import pytest

from gcs.errors import FtpCrcMismatch, FtpNak, FtpTimeout
from gcs.ftp import SHOW_PATH, DirEntry, FtpClient, FtpConfig, crc32_ardupilot, upload_fleet
from gcs.links import Fleet, LinkConfig
from sitl.faults import Fault
from tests.gcs.sitl_peer import SitlThread

SPEEDUP = 4.0
KEY = bytes(range(32, 64))
FAST = FtpConfig(reply_timeout_s=0.2, retries=8)


def _homes(n: int) -> list[tuple[float, float]]:
    return [(0.0, 3.0 * i) for i in range(n)]


def _fleet(base: int, n: int, key: bytes | None = None) -> Fleet:
    fleet = Fleet([("127.0.0.1", base + i) for i in range(n)], key, LinkConfig(ack_timeout_s=0.3))
    assert fleet.wait(lambda: all(lk.state.heartbeat_wall_s > 0 for lk in fleet.links), 10.0)
    return fleet


def test_fleet_upload_crc_read_back_list_and_remove(free_ports) -> None:
    base = free_ports(3)
    data = os.urandom(20_000)
    progress: dict[int, list[int]] = {}
    with SitlThread(_homes(3), base, SPEEDUP) as sim, _fleet(base, 3) as fleet:
        written: list[tuple[int, str]] = []
        for s in (1, 2, 3):
            sim.call(lambda w, s=s: setattr(w.vehicles[s].files, "on_written", lambda p, s=s: written.append((s, p))))
        res = upload_fleet(fleet, SHOW_PATH, data, config=FAST,
                           on_progress=lambda s, done, total: progress.setdefault(s, []).append(done))
        assert all(r.ok and r.error is None for r in res.values()), res
        assert {r.crc32 for r in res.values()} == {crc32_ardupilot(data)}
        assert all(r.round_trips >= len(data) // 239 + 3 for r in res.values())
        assert sim.call(lambda w: [w.vehicles[s].files.read(SHOW_PATH) == data for s in (1, 2, 3)]) == [True] * 3
        assert sorted(written) == [(1, SHOW_PATH), (2, SHOW_PATH), (3, SHOW_PATH)]
        assert all(p[-1] == len(data) and p == sorted(p) for p in progress.values()) and len(progress) == 3
        client = FtpClient(fleet, FAST)
        assert client.read(2, SHOW_PATH) == data
        assert client.read_many(SHOW_PATH, [1, 3]) == {1: data, 3: data}
        assert client.list_dir(1, "/collmot") == [DirEntry("show.skyb", False, len(data))]
        client.mkdir(1, "/collmot/old")
        assert client.list_dir(1, "/collmot") == [DirEntry("old", True), DirEntry("show.skyb", False, len(data))]
        assert client.crc32(3, SHOW_PATH) == crc32_ardupilot(data)
        client.remove(1, SHOW_PATH)
        assert client.list_dir(1, "/collmot") == [DirEntry("old", True)]
        assert sim.call(lambda w: w.vehicles[1].files.read(SHOW_PATH)) is None


def test_a_second_upload_replaces_the_file(free_ports) -> None:
    base = free_ports(1)
    with SitlThread(_homes(1), base, SPEEDUP) as sim, _fleet(base, 1) as fleet:
        upload_fleet(fleet, SHOW_PATH, b"x" * 5000, config=FAST)
        res = upload_fleet(fleet, SHOW_PATH, b"short", config=FAST)[1]
        assert res.ok and sim.call(lambda w: w.vehicles[1].files.read(SHOW_PATH)) == b"short"


def test_upload_completes_under_ten_percent_packet_loss(free_ports) -> None:
    base = free_ports(2)
    data = os.urandom(30_000)
    with SitlThread(_homes(2), base, SPEEDUP) as sim, _fleet(base, 2) as fleet:
        sim.call(lambda w: w.inject(Fault("packet_loss", rate=0.1, duration_s=10_000)))
        res = upload_fleet(fleet, SHOW_PATH, data, config=FAST)
        assert all(r.ok for r in res.values()), {s: r.error for s, r in res.items()}
        assert sum(r.retries for r in res.values()) > 0  # losses happened and were repaired
        assert sim.call(lambda w: [w.vehicles[s].files.read(SHOW_PATH) == data for s in (1, 2)]) == [True, True]
        assert sum(ep.counters.link_dropped for ep in sim.world.endpoints.values()) > 0
        assert FtpClient(fleet, FAST).read(1, SHOW_PATH) == data


def test_a_session_break_resumes_at_the_last_acknowledged_offset(free_ports) -> None:
    base = free_ports(1)
    data = os.urandom(40_000)
    cfg = FtpConfig(reply_timeout_s=0.1, retries=3, resumes=10, busy_wait_s=1.0)
    with SitlThread(_homes(1), base, SPEEDUP) as sim, _fleet(base, 1) as fleet:
        cut = threading.Event()

        def progress(sysid: int, done: int, total: int) -> None:
            if done > total // 3 and not cut.is_set():
                cut.set()  # a 4 s (vehicle time) link loss: longer than every retry of a request
                sim.call(lambda w: w.inject(Fault("link_loss", sysid=1, duration_s=4.0)))

        res = upload_fleet(fleet, SHOW_PATH, data, on_progress=progress, config=cfg)[1]
        assert cut.is_set() and res.ok, res.error
        assert res.resumes >= 1 and res.crc32 == crc32_ardupilot(data)
        assert sim.call(lambda w: w.vehicles[1].files.read(SHOW_PATH)) == data
        # resumed, not restarted: the writes sent are the file once plus what was in flight at each break
        assert res.round_trips < 2 * (len(data) // 239 + 1)


def test_signed_fleet_upload(free_ports) -> None:
    base = free_ports(2)
    data = os.urandom(5000)
    with SitlThread(_homes(2), base, SPEEDUP, signing_key=KEY) as sim, _fleet(base, 2, KEY) as fleet:
        res = upload_fleet(fleet, SHOW_PATH, data, config=FAST)
        assert all(r.ok for r in res.values())
        assert sim.call(lambda w: w.vehicles[2].files.read(SHOW_PATH)) == data


def test_unsigned_client_gets_nothing_from_a_signing_fleet(free_ports) -> None:
    base = free_ports(1)
    with SitlThread(_homes(1), base, SPEEDUP, signing_key=KEY) as sim, \
            Fleet([("127.0.0.1", base)], None, LinkConfig(ack_timeout_s=0.3)) as fleet:
        res = upload_fleet(fleet, SHOW_PATH, b"evil", config=FtpConfig(reply_timeout_s=0.1, retries=2, resumes=0))[1]
        assert isinstance(res.error, FtpTimeout)
        assert str(res.error) == "vehicle sysid 1: FTP CreateFile /collmot/show.skyb: not answered after 3 attempts (0.1 s each)"
        assert sim.call(lambda w: w.vehicles[1].files.read(SHOW_PATH)) is None


def test_refusals_name_vehicle_operation_and_path(free_ports) -> None:
    base = free_ports(2)
    with SitlThread(_homes(2), base, SPEEDUP) as sim, _fleet(base, 2) as fleet:
        res = upload_fleet(fleet, "/nodir/show.skyb", b"abc", sysids=[2], config=FAST)
        assert list(res) == [2] and isinstance(res[2].error, FtpNak)
        assert str(res[2].error) == "vehicle sysid 2: FTP CreateFile /nodir/show.skyb: refused: FILE_NOT_FOUND"
        client = FtpClient(fleet, FAST)
        with pytest.raises(FtpNak, match=r"^vehicle sysid 1: FTP RemoveFile /collmot/none: refused: FILE_NOT_FOUND$"):
            client.remove(1, "/collmot/none")
        client.remove(1, "/collmot/none", missing_ok=True)
        with pytest.raises(FtpNak, match="OpenFileRO /collmot/none: refused: FILE_NOT_FOUND"):
            client.read(1, "/collmot/none")
        with pytest.raises(FtpNak, match="ListDirectory /nodir: refused: FILE_NOT_FOUND"):
            client.list_dir(1, "/nodir")
        with pytest.raises(FtpNak, match=r"RemoveFile /: refused: FAIL_ERRNO \(errno 21\)"):
            client.remove(1, "/")
        with pytest.raises(FtpNak, match="CreateDirectory /collmot: refused: FILE_EXISTS"):
            client.mkdir(1, "/collmot", exist_ok=False)
        # a vehicle whose file is not what was sent: the CRC check says so
        sim.call(lambda w: setattr(w.vehicles[1].files, "on_written",
                                   lambda p: w.vehicles[1].files.files["collmot/show.skyb"].extend(b"!")))
        bad = upload_fleet(fleet, SHOW_PATH, b"payload", sysids=[1], config=FAST)[1]
        assert isinstance(bad.error, FtpCrcMismatch) and not bad.ok
        assert str(bad.error).startswith("vehicle sysid 1: FTP upload /collmot/show.skyb: CRC32 mismatch: sent ")


def test_a_file_held_by_another_session_is_waited_for(free_ports) -> None:
    """Another client's upload left its file open (it went away): ArduPilot frees it after 3 s idle."""
    base = free_ports(1)
    with SitlThread(_homes(1), base, SPEEDUP) as sim, _fleet(base, 1) as fleet:
        def stale(w) -> None:
            srv = w.endpoints[1].handlers.ftp
            from sitl.ftp import Op, Packet
            srv.handle(Packet(seq=1, session=200, opcode=Op.CREATE_FILE, size=7, data=b"/stale1").encode(), 250, 190)
        sim.call(stale)
        res = upload_fleet(fleet, SHOW_PATH, b"mine", config=FtpConfig(reply_timeout_s=0.2, busy_wait_s=1.0))[1]
        assert res.ok, res.error
        assert sim.call(lambda w: (w.vehicles[1].files.read("/stale1"), w.vehicles[1].files.read(SHOW_PATH))) \
            == (b"", b"mine")


def test_a_file_closed_under_the_upload_is_reopened_and_finished(free_ports) -> None:
    """Someone closes our session's file mid-upload (ArduPilot's one session: a TerminateSession with
    our session id from anyone does it): the next writes are NAKed FileNotFound, the client reopens with
    OpenFileWO and writes only what was not acknowledged."""
    base = free_ports(1)
    data = os.urandom(30_000)
    with SitlThread(_homes(1), base, SPEEDUP) as sim, _fleet(base, 1) as fleet:
        client = FtpClient(fleet, FAST)
        closed = threading.Event()

        def progress(sysid: int, done: int, total: int) -> None:
            if done > total // 2 and not closed.is_set():
                closed.set()
                from sitl.ftp import Op, Packet
                sess = client.channels[1].session
                sim.call(lambda w: w.endpoints[1].handlers.ftp.handle(
                    Packet(seq=5, session=sess, opcode=Op.TERMINATE_SESSION).encode(), 250, 190))

        res = client.upload(1, SHOW_PATH, data, on_progress=progress)
        assert closed.is_set() and res.ok and res.resumes == 1
        assert sim.call(lambda w: w.vehicles[1].files.read(SHOW_PATH)) == data
        assert res.round_trips < len(data) // 239 + 20  # not started again
