"""Failsafes (setpoint loss, geofence, low battery) and injected faults, over real UDP against real JSBSim."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.faults import Fault
from tests.sitl.conftest import airborne, fly

POS_ONLY = 0b110111111000
POS_VEL = 0b110111000000


def _texts(gcs):
    return [m.text for m in gcs.of_type("STATUSTEXT")]


def _stream(world, gcs, seconds, target):
    fly(world, gcs, seconds, each=lambda: gcs.mav.set_position_target_local_ned_send(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY, *target, 0, 0, 0, 0, 0, 0, 0, 0))


def _stream_vel(world, gcs, seconds, target):
    """Position + zero velocity feed-forward (what the ground station streams)."""
    fly(world, gcs, seconds, each=lambda: gcs.mav.set_position_target_local_ned_send(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_VEL, *target, 0, 0, 0, 0, 0, 0, 0, 0))


def test_lone_position_target_is_held_for_ever(one):
    """ArduPilot 4.5: GUID_TIMEOUT applies to velocity/acceleration targets only (MAVProxy's
    ``position 10 0 0`` holds there)."""
    world, gcs = one
    airborne(world, gcs, 5.0)
    v = world.vehicles[1]
    _stream(world, gcs, 0.1, (4.0, 0.0, -5.0))
    fly(world, gcs, 12.0, each=gcs.hello)  # far beyond GUID_TIMEOUT (3 s)
    assert not v.holding and v.mode == 4 and v.armed
    assert math.dist(v.est_pos_ned_m(), (4.0, 0.0, -5.0)) < 0.3


def test_velocity_setpoint_loss_holds_and_never_lands_by_itself(one):
    world, gcs = one
    airborne(world, gcs, 5.0)
    v = world.vehicles[1]
    _stream_vel(world, gcs, 4.0, (4.0, 0.0, -5.0))
    fly(world, gcs, 2.5, each=gcs.hello)
    assert not v.holding  # GUID_TIMEOUT is 3 s (ArduPilot 4.5.7's default)
    fly(world, gcs, 1.0, each=gcs.hello)
    assert v.holding and v.mode == 4 and "Guided: setpoints lost, holding" in _texts(gcs)
    held = v.est_pos_ned_m()
    assert math.dist(held, (4.0, 0.0, -5.0)) < 0.3  # the last position target is kept
    fly(world, gcs, 10.0, each=gcs.hello)  # a GCS still heard: stock ArduPilot hovers in GUIDED for ever
    assert v.mode == 4 and v.armed and math.dist(held, v.est_pos_ned_m()) < 0.3
    assert gcs.last("HEARTBEAT").system_status == mavlink.MAV_STATE_CRITICAL


def test_gcs_failsafe_lands_when_enabled(one):
    """FS_GCS_ENABLE 5 (Land): no GCS heartbeat for FS_GCS_TIMEOUT (5 s) while flying -> LAND."""
    world, gcs = one
    airborne(world, gcs, 5.0)
    v = world.vehicles[1]
    gcs.mav.param_set_send(1, 1, b"FS_GCS_ENABLE", 5.0, mavlink.MAV_PARAM_TYPE_REAL32)
    gcs.hello()
    _stream_vel(world, gcs, 1.0, (0.0, 0.0, -5.0))
    fly(world, gcs, 3.5)  # no heartbeat for 4.5 s: not yet FS_GCS_TIMEOUT
    assert v.mode == 4
    fly(world, gcs, 1.5)
    assert v.mode == 9 and "GCS Failsafe On: Land" in _texts(gcs)
    fly(world, gcs, 15.0)
    assert not v.armed and not v.crashed and v.dyn.state.agl_m < 0.11


def test_setpoints_resuming_cancel_the_hold(one):
    world, gcs = one
    airborne(world, gcs, 5.0)
    v = world.vehicles[1]
    _stream_vel(world, gcs, 2.0, (0.0, 0.0, -5.0))
    fly(world, gcs, 3.5)
    assert v.holding
    _stream(world, gcs, 6.0, (0.0, 3.0, -6.0))
    assert not v.holding and v.mode == 4
    assert math.dist(v.est_pos_ned_m(), (0.0, 3.0, -6.0)) < 0.3


def test_geofence_radius_lands(one):
    world, gcs = one
    gcs.mav.param_set_send(1, 1, b"FENCE_ENABLE", 1.0, mavlink.MAV_PARAM_TYPE_REAL32)  # 0 by default, as ArduPilot
    gcs.mav.param_set_send(1, 1, b"FENCE_RADIUS", 30.0, mavlink.MAV_PARAM_TYPE_REAL32)  # ArduPilot's minimum
    airborne(world, gcs, 5.0)
    v = world.vehicles[1]
    _stream(world, gcs, 10.0, (50.0, 0.0, -5.0))
    assert v.mode == 9 and v.fence_breached
    assert any(t.startswith("Fence breach (radius)") for t in _texts(gcs))
    # stopped soon after the 30 m fence: at 10 m/s, braking at WPNAV_ACCEL (2.5 m/s/s) takes 20 m
    assert v.est_pos_ned_m()[0] < 30.0 + 10.0**2 / (2 * 2.5) + 3.0
    fly(world, gcs, 15.0)
    assert not v.armed


def test_geofence_altitude_lands(one):
    world, gcs = one
    gcs.mav.param_set_send(1, 1, b"FENCE_ENABLE", 1.0, mavlink.MAV_PARAM_TYPE_REAL32)  # 0 by default, as ArduPilot
    gcs.mav.param_set_send(1, 1, b"FENCE_ALT_MAX", 10.0, mavlink.MAV_PARAM_TYPE_REAL32)  # ArduPilot's minimum
    airborne(world, gcs, 5.0)
    v = world.vehicles[1]
    _stream(world, gcs, 6.0, (0.0, 0.0, -20.0))
    assert v.mode == 9 and any(t.startswith("Fence breach (altitude)") for t in _texts(gcs))
    # climbing at 2.5 m/s, braking at WPNAV_ACCEL_Z (1 m/s/s) takes 3.1 m
    assert -v.est_pos_ned_m()[2] < 10.0 + 2.5**2 / (2 * 1.0) + 1.0


def test_low_battery_lands_and_blocks_arming(one):
    world, gcs = one
    # a tiny pack: 60 mAh with 30 mAh reserve lasts a few seconds of hover
    gcs.mav.param_set_send(1, 1, b"BATT_CAPACITY", 60.0, mavlink.MAV_PARAM_TYPE_REAL32)
    gcs.mav.param_set_send(1, 1, b"BATT_LOW_MAH", 30.0, mavlink.MAV_PARAM_TYPE_REAL32)
    airborne(world, gcs, 4.0)
    v = world.vehicles[1]
    _stream(world, gcs, 10.0, (0.0, 0.0, -4.0))
    assert v.battery_failsafe and v.mode == 9 and "Battery failsafe: landing" in _texts(gcs)
    fly(world, gcs, 12.0)
    assert not v.armed
    assert gcs.last("SYS_STATUS").battery_remaining < 30
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    fly(world, gcs, 0.3)
    assert gcs.acks(400)[-1] == mavlink.MAV_RESULT_FAILED and "PreArm: Battery below minimum" in _texts(gcs)


def test_link_loss_fault_triggers_the_setpoint_failsafe(one):
    world, gcs = one
    airborne(world, gcs, 5.0)
    v = world.vehicles[1]
    world.inject(Fault("link_loss", sysid=1, at_s=world.time_s + 1.0, duration_s=3.6))
    gcs.log.clear()
    _stream_vel(world, gcs, 4.5, (0.0, 0.0, -5.0))  # the last 3 s of these never arrive (> GUID_TIMEOUT)
    assert v.holding
    assert world.endpoints[1].counters.link_dropped >= 15
    _stream_vel(world, gcs, 3.0, (0.0, 0.0, -5.0))  # link back: setpoints resume
    assert not v.holding and v.mode == 4
    times = [m.time_boot_ms for m in gcs.of_type("LOCAL_POSITION_NED")]
    gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
    assert max(gaps) >= 2900  # telemetry silent during the 3 s loss


def test_gps_glitch_moves_the_vehicle_by_the_offset(one):
    world, gcs = one
    airborne(world, gcs, 5.0)
    v = world.vehicles[1]
    world.inject(Fault("gps_glitch", sysid=1, duration_s=6.0, offset_m=(4.0, 0.0, 0.0)))
    _stream(world, gcs, 5.0, (0.0, 0.0, -5.0))
    # the estimate is held at the target, so the true vehicle sits 4 m south of it
    assert abs(v.true_pos_ned_m()[0] + 4.0) < 0.4 and abs(v.est_pos_ned_m()[0]) < 0.4
    _stream(world, gcs, 6.0, (0.0, 0.0, -5.0))
    assert abs(v.true_pos_ned_m()[0]) < 0.4


def test_gust_pushes_and_motor_failure_crashes(world_factory, make_gcs):
    world, port = world_factory(2)
    gcs1, gcs2 = make_gcs(port), make_gcs(port + 1)
    airborne(world, gcs1, 5.0, sysid=1)
    gcs2.hello()
    airborne(world, gcs2, 5.0, sysid=2)
    v1, v2 = world.vehicles[1], world.vehicles[2]
    world.inject(Fault("gust", sysid=1, duration_s=4.0, gust_m_s=(0.0, 8.0, 0.0)))
    world.inject(Fault("motor", sysid=2, motor=0))
    peak = 0.0
    for _ in range(40):
        fly(world, [gcs1, gcs2], 0.1)
        peak = max(peak, abs(v1.true_pos_ned_m()[1]))
    assert 0.2 < peak < 3.0  # the gust pushed it east, the controller held it near its point
    assert v2.crashed and not v2.armed and "Crash: Disarming" in _texts(gcs2)
    fly(world, [gcs1, gcs2], 2.0)
    assert v1.armed and abs(v1.true_pos_ned_m()[1]) < 0.3  # the other vehicle flies on
    assert gcs2.last("HEARTBEAT").system_status == mavlink.MAV_STATE_EMERGENCY


def test_software_crash_of_one_vehicle_spares_the_others(world_factory, make_gcs):
    world, port = world_factory(3)
    gcs = make_gcs(port + 2)
    gcs.hello()
    world.inject(Fault("crash", sysid=2))
    fly(world, gcs, 1.5)
    assert 2 in world.failed and "SimulatedCrash" in world.failed[2]
    assert set(world.vehicles) == {1, 3}
    assert gcs.of_type("HEARTBEAT")  # vehicle 3 still talks


def test_gps_noise_makes_the_true_position_wander(world_factory, make_gcs):
    import dataclasses
    import statistics

    from sitl.config import VehicleConfig

    world, port = world_factory(1, vehicle_cfg=dataclasses.replace(VehicleConfig(), gps_noise_m=0.5))
    gcs = make_gcs(port)
    airborne(world, gcs, 5.0)
    v = world.vehicles[1]
    north = []
    fly(world, gcs, 20.0, each=lambda: (gcs.mav.set_position_target_local_ned_send(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY, 0.0, 0.0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0),
        north.append(v.true_pos_ned_m()[0])))
    # the controller holds the noisy estimate, so the airframe wanders by about the noise
    assert 0.15 < statistics.pstdev(north) < 1.0
    assert abs(statistics.fmean(north)) < 0.6
    # the land detector watches thrust and vertical speed, not the noisy altitude
    gcs.command(mavlink.MAV_CMD_NAV_LAND)
    fly(world, gcs, 16.0)
    assert not v.armed and not v.crashed and v.dyn.state.agl_m < 0.11


def test_packet_loss_fault_drops_about_its_rate(one):
    world, gcs = one
    fly(world, gcs, 1.0)
    gcs.log.clear()
    world.inject(Fault("packet_loss", sysid=1, duration_s=20.0, rate=0.5))
    fly(world, gcs, 20.0, each=gcs.hello)
    got = len(gcs.of_type("LOCAL_POSITION_NED"))  # 200 sent in 20 s at 10 Hz
    assert 60 < got < 140, got
    c = world.endpoints[1].counters
    assert 60 < c.link_dropped < 140, c.link_dropped  # ~half of the 200 heartbeats we sent
    gcs.log.clear()
    fly(world, gcs, 5.0, each=gcs.hello)  # over: nothing lost
    assert len(gcs.of_type("LOCAL_POSITION_NED")) >= 48


def test_prearm_failure_is_repeated_every_30_s(one):
    world, gcs = one
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 9)  # LAND is not armable
    gcs.log.clear()
    fly(world, gcs, 65.0, each=gcs.hello, chunk_s=0.5)
    said = [m for m in gcs.of_type("STATUSTEXT") if m.text == "PreArm: Mode LAND not armable"]
    assert len(said) == 2  # at 30 s and 60 s, without any arming attempt


def test_vertical_speed_params_apply_in_guided(one):
    world, gcs = one
    for name, value in ((b"WPNAV_SPEED_UP", 400.0), (b"WPNAV_SPEED_DN", 250.0)):
        gcs.mav.param_set_send(1, 1, name, value, mavlink.MAV_PARAM_TYPE_REAL32)
    airborne(world, gcs, 3.0)
    _stream(world, gcs, 8.0, (0.0, 0.0, -25.0))
    up = max(-m.vz for m in gcs.of_type("LOCAL_POSITION_NED"))
    _stream(world, gcs, 8.0, (0.0, 0.0, -5.0))
    down = max(m.vz for m in gcs.of_type("LOCAL_POSITION_NED"))
    # the new limits (defaults 2.5 up, 1.5 down) are flown, with the controller's ~10 % overshoot
    assert 3.7 < up < 4.4 and 2.3 < down < 2.9, (up, down)
