"""MAVLink 2 signing end to end, and a fuzz test of the endpoint (random and mangled traffic)."""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.errors import SigningKeyError
from sitl.signing import read_signing_key
from tests.sitl.conftest import Gcs, fly

KEY = bytes(range(32))


def test_unsigned_arm_does_nothing_signed_arm_arms(world_factory, make_gcs):
    world, port = world_factory(1, signing_key=KEY)
    v = world.vehicles[1]
    plain = make_gcs(port)
    plain.hello()
    plain.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)
    plain.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)  # even forced
    fly(world, plain, 1.5)
    assert not v.armed and v.mode == 0
    assert plain.log == [] and world.endpoints[1].peers == []  # no answer, not even telemetry
    assert world.endpoints[1].counters.rejected_signature == 3
    wrong = make_gcs(port, key=bytes(32))
    wrong.hello()
    wrong.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
    fly(world, wrong, 1.5)
    assert not v.armed and world.endpoints[1].counters.rejected_signature == 5
    signed = make_gcs(port, key=KEY)
    signed.hello()
    signed.ask_streams()
    signed.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)
    signed.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    fly(world, signed, 1.5)
    assert v.armed and v.mode == 4
    assert signed.acks(400) == [mavlink.MAV_RESULT_ACCEPTED]
    # everything the vehicle sends is signed with the key (the GCS parser checked each signature)
    assert signed.raw_frames and all(f[0] == 0xFD and f[2] & mavlink.MAVLINK_IFLAG_SIGNED for f in signed.raw_frames)
    assert signed.mav.signing.goodsig_count >= len(signed.log) > 5
    assert signed.mav.signing.badsig_count == 0


def test_signing_key_file(tmp_path):
    good = tmp_path / "k.hex"
    good.write_text(KEY.hex().upper() + "\n")
    assert read_signing_key(good) == KEY
    for text in ("abc", "zz" * 32, KEY.hex() + "00"):
        bad = tmp_path / "bad.hex"
        bad.write_text(text)
        with pytest.raises(SigningKeyError):
            read_signing_key(bad)
    with pytest.raises(SigningKeyError):
        read_signing_key(tmp_path / "missing.hex")


def _frame(msg_id: int, payload: bytes, seq: int = 0) -> bytes:
    """A MAVLink 2 frame with a plausible CRC (for unknown ids the CRC cannot be checked)."""
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq, 255, 190, msg_id & 0xFFFF, msg_id >> 16)
    return header + payload + b"\x00\x00"


@pytest.fixture(scope="module")
def fuzz_world():
    from sitl.world import VehicleSpec, World
    from tests.sitl.conftest import free_port

    port = free_port()
    world = World([VehicleSpec(0, 1, port, (0.0, 0.0))])
    gcs = Gcs(port)
    yield world, gcs
    gcs.close()
    world.close()


def _valid_frames() -> list[bytes]:
    out = []

    class W:
        def write(self, b: bytes) -> None:
            out.append(bytes(b))

    m = mavlink.MAVLink(W(), 255, 190)
    m.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0)
    m.set_position_target_local_ned_send(0, 1, 1, 1, 0, math.nan, math.inf, -1e30, 1e30, 0, 0, 0, 0, 0, 0, 0)
    m.param_set_send(1, 1, b"WPNAV_SPEED", math.nan, 9)
    m.led_control_send(1, 1, 0, 0, 3, [255] * 24)
    m.command_long_send(1, 1, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, math.nan)
    m.command_int_send(1, 1, 200, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, math.nan, 0, 0, 0, 2**31 - 1, -(2**31), math.inf)
    m.set_mode_send(1, 1, 2**32 - 1)
    m.param_request_read_send(1, 1, b"\xff\xfe", 30000)
    return out


VALID = _valid_frames()


@pytest.mark.xdist_group("fuzz-world")  # the fixture's state carries from the fuzz to the check after it
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    garbage=st.lists(st.binary(min_size=0, max_size=300), min_size=1, max_size=4),
    pick=st.integers(0, len(VALID) - 1),
    flips=st.lists(st.tuples(st.integers(0, 400), st.integers(0, 7)), max_size=4),
    cut=st.integers(0, 80),
    unknown_id=st.integers(1000, 2**24 - 1),
)
def test_fuzz_never_crashes_and_counts(fuzz_world, garbage, pick, flips, cut, unknown_id):
    world, gcs = fuzz_world
    mangled = bytearray(VALID[pick])
    for pos, bit in flips:
        if pos < len(mangled):
            mangled[pos] ^= 1 << bit
    datagrams = [*garbage, bytes(mangled), VALID[pick][:cut], VALID[pick] + VALID[pick][:cut],
                 _frame(unknown_id, b"\x01\x02\x03")]
    for d in datagrams:
        gcs.sock.sendto(d, gcs.addr)
    world.step()
    world.step()
    assert 1 in world.vehicles, world.failed  # never a crash
    gcs.drain()


@pytest.mark.xdist_group("fuzz-world")  # the fixture's state carries from the fuzz to the check after it
def test_fuzzed_vehicle_still_flies_and_reports_the_garbage(fuzz_world):
    world, gcs = fuzz_world
    c = world.endpoints[1].counters
    assert c.bad > 100 and c.unknown > 100 and world.failed == {}
    assert math.isfinite(world.vehicles[1].dyn.state.pos_ned_m[2])
    gcs.log.clear()
    gcs.hello()
    gcs.ask_streams()
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 5)
    fly(world, gcs, 1.2)
    assert gcs.acks(mavlink.MAV_CMD_DO_SET_MODE)[-1] == mavlink.MAV_RESULT_ACCEPTED
    sys_status = gcs.last("SYS_STATUS")
    assert sys_status.errors_comm == min(c.bad + c.unknown, 65535) > 0  # reported over MAVLink too
    assert world.vehicles[1].cfg.max_speed_xy_m_s == 10.0  # the NaN PARAM_SET was refused

