"""The signing attacks of issue 12, each against real vehicles over real UDP sockets on 127.0.0.1:
a forged frame changes nothing, the stream table is bounded, replays after a restart are refused, one
key-file contract on both sides; and bounded MAVLink fuzz of the signed endpoint and of the GCS link."""

from __future__ import annotations

import os
import socket
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

import gcs.signing
import sitl.signing
from gcs.errors import ConfigError as GcsConfigError
from gcs.links import Link
from sitl.errors import ConfigError as SitlConfigError
from sitl.world import VehicleSpec, World
from tests.sitl.conftest import Gcs, airborne, fly, free_port

KEY = bytes(range(32))
DAY = 24 * 3600 * 100_000  # one day in signing units (10 us)


class _Frames:
    """A file-like sink that keeps the packed frames (for forging and replaying)."""

    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.frames.append(bytes(buf))


def forged_heartbeat(ahead: int = DAY, sysid: int = 255, compid: int = 190, link_id: int = 1) -> bytes:
    """The lockout frame: a HEARTBEAT with the GCS's identity, flagged signed, timestamp ``ahead`` of
    now, garbage signature (no key needed)."""
    out = _Frames()
    m = mavlink.MAVLink(out, sysid, compid)
    m.signing.secret_key = os.urandom(32)  # not the key: the signature is garbage
    m.signing.sign_outgoing = True
    m.signing.link_id = link_id
    m.signing.timestamp = sitl.signing.wall_timestamp() + ahead
    m.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return out.frames[0]


def signed_gcs(port: int, key: bytes = KEY) -> Gcs:
    """A keyed GCS speaking as the real one does: sysid 255, component 190, link id 1."""
    g = Gcs(port, key=key)
    g.mav.signing.link_id = 1
    return g


def _attacker() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


def _heard_from(sock: socket.socket, port: int) -> int:
    """How many datagrams waiting on ``sock`` came from the vehicle on ``port`` (read without blocking;
    others are strays: another test's vehicle still streaming to a closed port the OS handed on)."""
    sock.setblocking(False)
    heard = 0
    while True:
        try:
            _, addr = sock.recvfrom(65535)
        except BlockingIOError:
            return heard
        heard += addr == ("127.0.0.1", port)


def _snapshot(world: World) -> tuple:
    ep = world.endpoints[1]
    v = world.vehicles[1]
    # (the vehicle's own signing clock moves on by itself while it talks: it is checked where it is silent)
    return dict(ep.mav.signing.stream_timestamps), list(ep.peers), v.armed, int(v.mode), v.cfg


# ---------------------------------------------------------------------- forged lockout
def test_forged_heartbeat_before_the_flight_changes_nothing_and_the_gcs_gets_in(world_factory):
    world, port = world_factory(1, signing_key=KEY)
    ep = world.endpoints[1]
    gcs = signed_gcs(port)
    gcs.hello()
    fly(world, gcs, 0.3)
    before = _snapshot(world)
    with _attacker() as evil:
        for ahead in (DAY, 0, -DAY):
            evil.sendto(forged_heartbeat(ahead), ("127.0.0.1", port))
        for sysid in range(1, 255, 7):  # and as every other identity too
            evil.sendto(forged_heartbeat(DAY, sysid=sysid, compid=sysid, link_id=sysid), ("127.0.0.1", port))
        world.run_for(0.1)
        assert _snapshot(world)[:2] == before[:2]  # stream table and peers: untouched
        assert ep.mav.signing.timestamp < sitl.signing.wall_timestamp() + 100_000  # not pushed a day ahead
        assert ep.counters.rejected_signature == 3 + len(range(1, 255, 7))
        assert _heard_from(evil, port) == 0  # and the forger hears nothing
    gcs.log.clear()
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    fly(world, gcs, 1.2)
    assert gcs.acks(mavlink.MAV_CMD_DO_SET_MODE) == [mavlink.MAV_RESULT_ACCEPTED]
    assert world.vehicles[1].armed and gcs.last("HEARTBEAT").base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    gcs.close()


def test_forged_heartbeat_mid_stream_does_not_trip_the_setpoint_failsafe(world_factory):
    world, port = world_factory(1, signing_key=KEY)
    gcs = signed_gcs(port)
    airborne(world, gcs, 5.0)
    v = world.vehicles[1]

    def setpoint() -> None:
        gcs.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                   2.0, 0.0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0)

    fly(world, gcs, 1.0, each=setpoint)
    with _attacker() as evil:
        evil.sendto(forged_heartbeat(DAY), ("127.0.0.1", port))
        fly(world, gcs, 8.0, each=setpoint)  # longer than GUID_TIMEOUT + FS_GUID_LAND
    texts = [m.text for m in gcs.of_type("STATUSTEXT")]
    assert int(v.mode) == 4 and not v.holding and v.armed, texts
    assert not any("setpoints lost" in t or "Failsafe" in t for t in texts), texts
    assert abs(v.true_pos_ned_m()[0] - 2.0) < 0.5  # still following the stream
    gcs.close()


# ---------------------------------------------------------------------- stream table
def test_forged_stream_ids_do_not_grow_the_table_and_key_holders_are_capped_at_16(world_factory):
    world, port = world_factory(1, signing_key=KEY)
    ep = world.endpoints[1]
    table = ep.mav.signing.stream_timestamps
    with _attacker() as evil:
        for k in range(3000):  # 3,000 of the 261,120 (link, sysid, compid) ids of the probe
            evil.sendto(forged_heartbeat(DAY, sysid=k % 255, compid=(k // 255) % 256, link_id=k % 256),
                        ("127.0.0.1", port))
            if k % 200 == 199:
                world.step()
        world.run_for(0.1)
    assert table == {} and ep.counters.rejected_signature == 3000
    # only a key holder can add a stream, and ArduPilot's cap of 16 holds even for them
    senders = [Gcs(port, key=KEY, sysid=200 + i) for i in range(20)]
    for g in senders:
        g.hello()
    world.run_for(0.1)
    assert len(table) == 16 and ep.mav.streams_refused == 4
    for g in senders:
        g.close()


# ---------------------------------------------------------------------- replay after restart
def _capture_arm_and_param(port: int, world: World) -> list[bytes]:
    """What a keyed GCS sent to make the vehicle GUIDED, armed and change a parameter (raw frames)."""
    sent = _Frames()
    gcs = signed_gcs(port)
    real = gcs.mav.file
    gcs.mav.file = type("Tee", (), {"write": lambda self, b: (sent.write(b), real.write(b))})()
    gcs.hello()
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    gcs.mav.param_set_send(1, 1, b"WPNAV_SPEED", 400.0, mavlink.MAV_PARAM_TYPE_REAL32)
    # a light and a setpoint: saved only once a second, so a kill -9 can lose their timestamps
    gcs.mav.led_control_send(1, 1, 255, 255, 3, [255, 0, 0] + [0] * 21)
    gcs.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                               0, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0)
    fly(world, gcs, 0.3)
    assert world.vehicles[1].armed and world.vehicles[1].cfg.max_speed_xy_m_s == 4.0
    gcs.close()
    return sent.frames


def _replay(frames: list[bytes], port: int, world: World) -> None:
    with _attacker() as evil:
        for f in frames:
            evil.sendto(f, ("127.0.0.1", port))
        world.run_for(0.3)


@pytest.mark.parametrize("clean_stop", [True, False])
def test_a_restarted_vehicle_refuses_replays_of_what_it_obeyed(tmp_path, clean_stop):
    state = str(tmp_path / "state")
    port1, port2 = free_port(), free_port()
    first = World([VehicleSpec(0, 1, port1, (0.0, 0.0))], signing_key=KEY, signing_state_dir=state)
    frames = _capture_arm_and_param(port1, first)
    if clean_stop:
        first.close()  # stopped: the state is saved
    # else: "killed" before its once-a-second save; the commands were written before they were obeyed
    restarted = World([VehicleSpec(0, 1, port2, (0.0, 0.0))], signing_key=KEY, signing_state_dir=state)
    try:
        _replay(frames, port2, restarted)
        v = restarted.vehicles[1]
        assert not v.armed and int(v.mode) == 0 and v.cfg.max_speed_xy_m_s == 10.0
        # every captured frame is refused, the ones after the last save too (stamped before this boot)
        assert restarted.endpoints[1].counters.rejected_signature == len(frames), (len(frames),)
        assert restarted.endpoints[1].peers == []
        # the real GCS, whose clock went on, still gets in
        gcs = signed_gcs(port2)
        gcs.hello()
        gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)
        fly(restarted, gcs, 0.3)
        assert gcs.acks(mavlink.MAV_CMD_DO_SET_MODE) == [mavlink.MAV_RESULT_ACCEPTED]
        gcs.close()
    finally:
        restarted.close()
        first.close()


def test_control_run_without_a_store_the_replay_is_obeyed():
    """The attack is real: a vehicle that forgets its streams (no state folder) obeys the replay."""
    port1, port2 = free_port(), free_port()
    with World([VehicleSpec(0, 1, port1, (0.0, 0.0))], signing_key=KEY) as first:
        frames = _capture_arm_and_param(port1, first)
    with World([VehicleSpec(0, 1, port2, (0.0, 0.0))], signing_key=KEY) as restarted:
        _replay(frames, port2, restarted)
        assert restarted.vehicles[1].armed and restarted.vehicles[1].cfg.max_speed_xy_m_s == 4.0


def test_a_corrupt_signing_state_is_a_clear_error(tmp_path):
    store = sitl.signing.SigningStore(tmp_path, KEY, 1)
    store.path.write_text('{"format": "clipswarm-sitl-signing", "version": 1, "timestamp": -1, "streams": []}')
    with pytest.raises(SitlConfigError, match="signing state .*sysid1.json: bad timestamp"):
        World([VehicleSpec(0, 1, free_port(), (0.0, 0.0))], signing_key=KEY, signing_state_dir=str(tmp_path))


# ---------------------------------------------------------------------- key files: one contract
READERS = [pytest.param(sitl.signing.read_signing_key, SitlConfigError, id="sitl"),
           pytest.param(gcs.signing.read_signing_key, GcsConfigError, id="gcs")]
BAD_KEYS = {
    "aa-spaces-bb": "aa" + " " * 60 + "bb",  # the probe: 64 characters, a 2-byte key
    "two-bytes": "aabb",
    "63": "a" * 63,
    "65": "a" * 65,
    "split": "ab" * 16 + "\n" + "cd" * 16,
    "inner-space": "ab" * 16 + " " + "cd" * 16,
    "not-hex": "g" * 64,
    "0x": "0x" + "a" * 62,
    "unicode": "\u00e9" * 64,
    "empty": "",
}


@pytest.mark.parametrize("read, error", READERS)
def test_key_file_contract(tmp_path, read, error):
    good = tmp_path / "good.key"
    for text in (KEY.hex(), KEY.hex().upper() + "\n", "\t " + KEY.hex() + " \r\n"):
        good.write_text(text, encoding="utf-8")
        assert read(good) == KEY
    messages = {}
    for name, text in BAD_KEYS.items():
        p = tmp_path / name
        p.write_text(text, encoding="utf-8")
        with pytest.raises(error) as exc:
            read(p)
        messages[name] = str(exc.value)
        assert str(exc.value).startswith(f"signing key {p}: ") and "\n" not in str(exc.value)
    binary = tmp_path / "binary"
    binary.write_bytes(bytes(range(256)))
    big = tmp_path / "big"
    big.write_text(KEY.hex() * 100)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for p, why in ((binary, "not text"), (big, "6400 bytes"), (fifo, "not a regular file"),
                   (tmp_path, "not a regular file"), (tmp_path / "missing", "cannot read it")):
        with pytest.raises(error, match=why):
            read(p)  # a FIFO must not block
    assert messages["aa-spaces-bb"].endswith("got 64 characters") is False
    assert "not hexadecimal" in messages["aa-spaces-bb"] and "got 4 characters" in messages["two-bytes"]


def test_both_sides_say_the_same_about_every_bad_key(tmp_path):
    for name, text in BAD_KEYS.items():
        p = tmp_path / name
        p.write_text(text, encoding="utf-8")
        said = []
        for read, _ in ((sitl.signing.read_signing_key, 0), (gcs.signing.read_signing_key, 0)):
            try:
                read(p)
            except (SitlConfigError, GcsConfigError) as exc:
                said.append(str(exc))
        assert len(said) == 2 and said[0] == said[1], (name, said)


@pytest.mark.parametrize("argv", [["sitl", "--drones", "1"], ["fly", "SHOW", "--fleet", "udpout:127.0.0.1:14550"]])
def test_short_key_refused_by_both_commands_exit_2(tmp_path, capsys, argv):
    from clipswarm.cli import main
    from shows.io import write_show
    from tests.gcs.showkit import line_show

    show = tmp_path / "s.json"
    write_show(line_show(1), show)
    key = tmp_path / "short.key"
    key.write_text("aa" + " " * 60 + "bb\n")
    argv = [str(show) if a == "SHOW" else a for a in argv]
    assert main([*argv, "--signing-key", str(key)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"signing key {key}: must be exactly 64 hexadecimal characters" in err[0], err


# ---------------------------------------------------------------------- fuzz: signed endpoint
def _signed_frames() -> list[bytes]:
    out = _Frames()
    m = mavlink.MAVLink(out, 255, 190)
    m.signing.secret_key = KEY
    m.signing.sign_outgoing = True
    m.signing.link_id = 1
    m.signing.timestamp = sitl.signing.wall_timestamp() + DAY  # from a future the fuzz never reaches
    m.heartbeat_send(6, 8, 0, 0, 0)
    m.command_long_send(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 21196, 0, 0, 0, 0, 0)
    m.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
    m.param_set_send(1, 1, b"WPNAV_SPEED", 400.0, mavlink.MAV_PARAM_TYPE_REAL32)
    m.set_mode_send(1, 1, 4)
    return out.frames


SIGNED = _signed_frames()


@pytest.fixture(scope="module")
def signed_world():
    port = free_port()
    world = World([VehicleSpec(0, 1, port, (0.0, 0.0))], signing_key=KEY)
    sock = _attacker()
    yield world, sock, port
    sock.close()
    world.close()


def _mangle(frame: bytes, flips: list[tuple[int, int]], field: str, value: int) -> bytes:
    b = bytearray(frame)
    if field == "timestamp":
        b[-12:-6] = (value % (1 << 48)).to_bytes(6, "little")
    elif field == "link":
        b[-13] = value % 256
    elif field == "source":
        b[5], b[6] = value % 256, (value >> 8) % 256
    for pos, bit in flips:
        b[pos % len(b)] ^= 1 << bit
    return bytes(b)


@pytest.mark.xdist_group("signed-world")  # the fixture's state carries from the fuzz to the check after it
@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pick=st.integers(0, len(SIGNED) - 1),
       flips=st.lists(st.tuples(st.integers(0, 80), st.integers(0, 7)), min_size=0, max_size=3),
       field=st.sampled_from(["timestamp", "link", "source", "none"]),
       value=st.integers(0, 1 << 48))
def test_fuzz_no_altered_signed_frame_changes_the_vehicle(signed_world, pick, flips, field, value):
    world, sock, port = signed_world
    frame = _mangle(SIGNED[pick], flips, field, value)
    if frame == SIGNED[pick]:
        return  # unchanged (flips that cancel out): that is the genuine frame, not an attack
    before = _snapshot(world), world.endpoints[1].mav.signing.timestamp
    sock.sendto(frame, ("127.0.0.1", port))
    world.step()
    assert (_snapshot(world), world.endpoints[1].mav.signing.timestamp) == before  # silent: no peer
    assert 1 in world.vehicles


@pytest.mark.xdist_group("signed-world")  # the fixture's state carries from the fuzz to the check after it
def test_fuzzed_signed_vehicle_still_obeys_its_key_holder(signed_world):
    world, sock, port = signed_world
    c = world.endpoints[1].counters
    assert c.datagrams > 200 and c.messages == 0  # not one altered frame was taken as a message
    assert c.rejected_signature > 30 and c.bad + c.unknown + c.rejected_signature >= c.datagrams
    sock.sendto(SIGNED[2], ("127.0.0.1", port))  # the genuine GUIDED command
    world.step()
    assert int(world.vehicles[1].mode) == 4 and len(world.endpoints[1].mav.signing.stream_timestamps) == 1


# ---------------------------------------------------------------------- fuzz: GCS link
@pytest.fixture(scope="module")
def gcs_link():
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", 0))
    link = Link(1, "127.0.0.1", vehicle.getsockname()[1], signing_key=KEY)
    link.heartbeat()  # the vehicle learns our address
    _, gcs_addr = vehicle.recvfrom(65535)
    yield link, vehicle, gcs_addr
    link.close()
    vehicle.close()


def _vehicle_frames(key: bytes, ahead: int) -> list[bytes]:
    out = _Frames()
    m = mavlink.MAVLink(out, 1, 1)
    m.signing.secret_key = key
    m.signing.sign_outgoing = True
    m.signing.timestamp = gcs.signing.wall_timestamp() + ahead
    m.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, 3, mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 4, 4)
    m.local_position_ned_send(1000, 1, 2, -3, 0, 0, 0)
    m.sys_status_send(0, 0, 0, 0, 12000, 0, 5, 0, 0, 0, 0, 0, 0)
    return out.frames


VEHICLE_SIGNED = _vehicle_frames(KEY, DAY)


def _link_state(link: Link) -> tuple:
    s = link.state
    return (s.heard_wall_s, s.heartbeat_wall_s, s.armed, s.custom_mode, s.pos_ned_m, s.battery_pct,
            dict(link.mav.signing.stream_timestamps), link.mav.signing.timestamp)


@pytest.mark.xdist_group("gcs-link")  # the fixture's state carries from the fuzz to the check after it
@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pick=st.integers(0, len(VEHICLE_SIGNED) - 1),
       flips=st.lists(st.tuples(st.integers(0, 80), st.integers(0, 7)), min_size=0, max_size=3),
       field=st.sampled_from(["timestamp", "link", "source", "none"]),
       value=st.integers(0, 1 << 48),
       garbage=st.binary(max_size=120))
def test_fuzz_gcs_link_ignores_forged_and_garbled_frames(gcs_link, pick, flips, field, value, garbage):
    link, vehicle, addr = gcs_link
    frame = _mangle(VEHICLE_SIGNED[pick], flips, field, value)
    before = _link_state(link)
    for d in ([frame] if frame != VEHICLE_SIGNED[pick] else []) + [garbage, forged_heartbeat(DAY, 1, 1, 0)]:
        vehicle.sendto(d, addr)
    assert link.receive(time.monotonic()) == 0  # a sent datagram is already queued on 127.0.0.1
    assert _link_state(link) == before


@pytest.mark.xdist_group("gcs-link")  # the fixture's state carries from the fuzz to the check after it
def test_fuzzed_gcs_link_still_takes_its_vehicle(gcs_link):
    link, vehicle, addr = gcs_link
    assert link.state.dropped > 200 and link.state.heartbeat_wall_s == float("-inf")
    for f in VEHICLE_SIGNED:
        vehicle.sendto(f, addr)
    assert link.receive(time.monotonic()) == 3
    assert link.state.armed and link.state.pos_ned_m == (1.0, 2.0, -3.0) and link.state.battery_pct == 5.0
    assert len(link.mav.signing.stream_timestamps) == 1
