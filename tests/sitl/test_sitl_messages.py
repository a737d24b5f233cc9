"""Each message and command of the MAVLink subset, over real UDP."""

from __future__ import annotations

import os

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.geo import latlon_to_ne
from tests.sitl.conftest import Gcs, airborne, fly


def test_silent_until_spoken_to(world_factory, make_gcs):
    world, port = world_factory(1)
    gcs = make_gcs(port)
    world.run_for(2.0)
    assert gcs.drain() == []  # no peer yet: the vehicle sends nothing
    gcs.hello()
    fly(world, gcs, 2.0)
    assert gcs.of_type("HEARTBEAT")


def test_telemetry_streams_and_rates(one):
    world, gcs = one
    gcs.log.clear()
    fly(world, gcs, 5.0)
    count = {t: len(gcs.of_type(t)) for t in ("HEARTBEAT", "SYS_STATUS", "GPS_RAW_INT", "EXTENDED_SYS_STATE",
                                              "HOME_POSITION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                                              "ATTITUDE")}
    for t in ("HEARTBEAT", "SYS_STATUS", "GPS_RAW_INT", "EXTENDED_SYS_STATE", "HOME_POSITION"):
        assert 4 <= count[t] <= 6, (t, count)  # 1 Hz
    for t in ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ATTITUDE"):
        assert 48 <= count[t] <= 52, (t, count)  # 10 Hz default
    hb = gcs.last("HEARTBEAT")
    assert (hb.type, hb.autopilot, hb.custom_mode) == (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0)
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and hb.get_srcSystem() == 1
    assert gcs.last("GPS_RAW_INT").fix_type == 3
    home, gpos = gcs.last("HOME_POSITION"), gcs.last("GLOBAL_POSITION_INT")
    assert abs(home.latitude - gpos.lat) <= 2 and abs(home.longitude - gpos.lon) <= 2
    assert abs(gpos.relative_alt) < 50  # mm: on the ground at home
    assert gcs.last("EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    # SET_MESSAGE_INTERVAL: LOCAL_POSITION_NED at 20 Hz, ATTITUDE off
    gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 50_000)
    gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_ATTITUDE, -1)
    fly(world, gcs, 0.1)
    gcs.log.clear()
    fly(world, gcs, 2.0)
    assert 38 <= len(gcs.of_type("LOCAL_POSITION_NED")) <= 42
    assert gcs.of_type("ATTITUDE") == []


def test_battery_drains_in_flight(one):
    world, gcs = one
    fly(world, gcs, 1.2)
    s0 = gcs.last("SYS_STATUS")
    assert s0.battery_remaining == 100 and s0.voltage_battery > 16000
    airborne(world, gcs, alt_m=5.0)
    fly(world, gcs, 30.0)
    s1 = gcs.last("SYS_STATUS")
    assert 500 < s1.current_battery < 3000  # 5-30 A while hovering a 1.5 kg quad
    assert s1.voltage_battery < s0.voltage_battery
    assert world.vehicles[1].consumed_mah > 50


def test_every_command_gets_an_ack(one):
    world, gcs = one
    cmds = {
        mavlink.MAV_CMD_REQUEST_MESSAGE: (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,),
        mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: (1,),
        mavlink.MAV_CMD_GET_HOME_POSITION: (),
        mavlink.MAV_CMD_DO_SET_MODE: (1, 5),
        mavlink.MAV_CMD_NAV_TAKEOFF: (0, 0, 0, 0, 0, 0, 5),  # refused: not GUIDED and disarmed
        mavlink.MAV_CMD_DO_SET_SERVO: (5, 1500),  # not supported
        mavlink.MAV_CMD_DO_FENCE_ENABLE: (1,),
    }
    for cmd, params in cmds.items():
        gcs.command(cmd, *params)
    gcs.mav.command_int_send(1, 1, 0, mavlink.MAV_CMD_DO_SET_SERVO, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    fly(world, gcs, 1.1)
    got = {m.command: m.result for m in gcs.of_type("COMMAND_ACK")}
    assert set(cmds) <= set(got), got
    assert got[mavlink.MAV_CMD_REQUEST_MESSAGE] == mavlink.MAV_RESULT_ACCEPTED
    assert got[mavlink.MAV_CMD_DO_SET_MODE] == mavlink.MAV_RESULT_ACCEPTED
    assert got[mavlink.MAV_CMD_NAV_TAKEOFF] == mavlink.MAV_RESULT_FAILED
    assert got[mavlink.MAV_CMD_DO_SET_SERVO] == mavlink.MAV_RESULT_UNSUPPORTED
    assert len(gcs.acks(mavlink.MAV_CMD_DO_SET_SERVO)) == 2  # COMMAND_INT too
    av = gcs.last("AUTOPILOT_VERSION")
    assert av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert av.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    assert gcs.last("HEARTBEAT").custom_mode == 5
    assert "Takeoff: mode is not GUIDED" in [m.text for m in gcs.of_type("STATUSTEXT")]


def test_set_mode_message_and_modes(one):
    world, gcs = one
    for mode in (4, 5, 9, 6, 4):
        gcs.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
        fly(world, gcs, 1.1)
        assert gcs.last("HEARTBEAT").custom_mode == mode
    gcs.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3)  # AUTO: not flown here
    fly(world, gcs, 0.2)
    acks = [m.result for m in gcs.of_type("COMMAND_ACK") if m.command == mavlink.MAVLINK_MSG_ID_SET_MODE]
    assert acks == [0, 0, 0, 0, 0, mavlink.MAV_RESULT_DENIED]


def test_arm_prearm_checks_and_disarm_in_air(one):
    world, gcs = one
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 9)  # LAND is not armable
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    fly(world, gcs, 1.2)
    assert gcs.acks(400) == [mavlink.MAV_RESULT_FAILED] and not world.vehicles[1].armed
    assert "PreArm: Mode LAND not armable" in [m.text for m in gcs.of_type("STATUSTEXT")]
    assert not gcs.last("SYS_STATUS").onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_PREARM_CHECK
    airborne(world, gcs, 4.0)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    fly(world, gcs, 0.5)
    assert gcs.acks(400)[-1] == mavlink.MAV_RESULT_FAILED and world.vehicles[1].armed
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)  # forced: motors stop in the air
    fly(world, gcs, 0.5)
    assert not world.vehicles[1].armed


def test_led_control_rgb(one):
    world, gcs = one
    gcs.mav.led_control_send(1, 1, 42, 0, 3, [10, 200, 30] + [0] * 21)
    fly(world, gcs, 0.1)
    assert world.vehicles[1].led_rgb == (0, 0, 0)  # NTF_LED_OVERRIDE 0 by default (ArduPilot): ignored
    gcs.mav.param_set_send(1, 1, b"NTF_LED_OVERRIDE", 1, mavlink.MAV_PARAM_TYPE_REAL32)
    fly(world, gcs, 0.1)
    gcs.mav.led_control_send(1, 1, 42, 0, 4, [9, 8, 7, 0] + [0] * 20)  # the 4-byte form: RGB + rate
    fly(world, gcs, 0.1)
    assert world.vehicles[1].led_rgb == (9, 8, 7)
    gcs.mav.led_control_send(1, 1, 42, 0, 3, [10, 200, 30] + [0] * 21)
    fly(world, gcs, 0.1)
    assert world.vehicles[1].led_rgb == (10, 200, 30)
    gcs.mav.led_control_send(1, 1, 0, 0, 0, [255] * 24)  # custom_len 0 (blink pattern): ignored
    gcs.mav.led_control_send(2, 1, 0, 0, 3, [1, 2, 3] + [0] * 21)  # another vehicle's
    fly(world, gcs, 0.1)
    assert world.vehicles[1].led_rgb == (10, 200, 30)
    gcs.mav.param_set_send(1, 1, b"NTF_LED_OVERRIDE", 0, mavlink.MAV_PARAM_TYPE_REAL32)
    gcs.mav.led_control_send(1, 1, 0, 0, 3, [1, 2, 3] + [0] * 21)
    fly(world, gcs, 0.1)
    assert world.vehicles[1].led_rgb == (10, 200, 30)


def test_parameter_protocol(one):
    world, gcs = one
    gcs.mav.param_request_list_send(1, 1)
    fly(world, gcs, 0.1)
    values = gcs.of_type("PARAM_VALUE")
    names = [p.param_id for p in values]
    assert len(values) == values[0].param_count >= 20 and sorted(p.param_index for p in values) == list(range(len(values)))
    assert {"SYSID_THISMAV", "WPNAV_SPEED", "RTL_ALT", "FENCE_RADIUS", "BATT_CAPACITY"} <= set(names)
    gcs.mav.param_request_read_send(1, 1, b"WPNAV_SPEED", -1)
    fly(world, gcs, 0.1)
    assert gcs.last("PARAM_VALUE").param_value == pytest.approx(1000.0)
    gcs.mav.param_set_send(1, 1, b"WPNAV_SPEED", 350.0, mavlink.MAV_PARAM_TYPE_REAL32)
    gcs.mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, mavlink.MAV_PARAM_TYPE_REAL32)
    fly(world, gcs, 0.1)
    last = gcs.last("PARAM_VALUE")
    assert last.param_id == "WPNAV_SPEED" and last.param_value == pytest.approx(350.0)
    assert world.vehicles[1].cfg.max_speed_xy_m_s == pytest.approx(3.5)
    # the new limit is flown: a far target is approached at 3.5 m/s
    airborne(world, gcs, 4.0)
    fly(world, gcs, 8.0, each=lambda: gcs.mav.set_position_target_local_ned_send(
        0, 1, 1, 1, 0b110111111000, 40.0, 0, -4.0, 0, 0, 0, 0, 0, 0, 0, 0))
    vx = [m.vx for m in gcs.of_type("LOCAL_POSITION_NED")[-30:]]
    assert max(vx) == pytest.approx(3.5, abs=0.3)


def test_ping_timesync_and_reposition(one):
    world, gcs = one
    gcs.mav.ping_send(123, 7, 0, 0)
    gcs.mav.timesync_send(0, 555)
    fly(world, gcs, 0.1)
    assert gcs.last("PING").seq == 7 and gcs.last("TIMESYNC").ts1 == 555
    airborne(world, gcs, 5.0)
    v = world.vehicles[1]
    gpos = gcs.last("GLOBAL_POSITION_INT")
    lat, lon = gpos.lat + 900, gpos.lon  # ~10 m north
    gcs.mav.command_int_send(1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_DO_REPOSITION,
                             0, 0, -1, 0, 0, 0, lat, lon, 8.0)
    fly(world, gcs, 12.0)  # a one-off go-to: no setpoint-loss failsafe afterwards
    n, e = latlon_to_ne(v.home_lat_deg, v.home_lon_deg, lat / 1e7, lon / 1e7)
    x, y, z = v.est_pos_ned_m()
    assert abs(x - n) < 0.3 and abs(y - e) < 0.3 and abs(z + 8.0) < 0.3 and v.mode == 4


@pytest.mark.skipif(os.environ.get("MAVLINK20") == "0", reason="needs MAVLink 2")
def test_pymavlink_udpout_contract(one):
    """The documented way in: pymavlink mavutil 'udpout:127.0.0.1:PORT'."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    world, _ = one
    port = world.endpoints[1].port
    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=250, dialect="ardupilotmega")
    try:
        conn.mav.heartbeat_send(6, 8, 0, 0, 0)
        world.run_for(1.1)
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=2)
        assert hb is not None and hb.get_srcSystem() == 1
        assert conn.mavlink20()
    finally:
        conn.close()


def test_one_gcs_socket_talks_to_many_vehicles(world_factory):
    """The GCS may use a single socket for the whole fleet: each vehicle answers the address it heard."""
    world, base = world_factory(3)
    gcs = Gcs(base)
    try:
        for i in range(3):
            gcs.addr = ("127.0.0.1", base + i)
            gcs.mav.file.addr = gcs.addr
            gcs.hello()
            gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 5, target=i + 1)
        fly(world, gcs, 1.2)
        assert {m.get_srcSystem() for m in gcs.of_type("HEARTBEAT")} == {1, 2, 3}
        assert {m.get_srcSystem() for m in gcs.of_type("COMMAND_ACK")} == {1, 2, 3}
        assert all(v.mode == 5 for v in world.vehicles.values())
        # a command addressed to sysid 2 but sent to vehicle 1's port is not vehicle 1's business
        gcs.addr = gcs.mav.file.addr = ("127.0.0.1", base)
        gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4, target=2)
        fly(world, gcs, 0.2)
        assert world.vehicles[1].mode == 5 and world.endpoints[1].counters.ignored >= 1
    finally:
        gcs.close()
