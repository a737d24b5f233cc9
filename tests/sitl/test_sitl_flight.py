"""Takeoff, hover, setpoint following, type masks, LOITER/RTL/LAND, over real UDP against real JSBSim."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.sitl.conftest import airborne, fly

POS_ONLY = 0b110111111000
POS_VEL = 0b110111000000
VEL_ONLY = 0b110111000111


def test_takeoff_hover_land_disarm(one):
    world, gcs = one
    v = world.vehicles[1]
    assert v.dyn.state.agl_m < 0.11  # standing on its feet
    airborne(world, gcs, alt_m=6.0)
    fly(world, gcs, 5.0)
    z = [m.z for m in gcs.of_type("LOCAL_POSITION_NED")[-20:]]
    assert max(abs(-zz - 6.0) for zz in z) < 0.15, z  # hovers at 6 m
    ext = gcs.last("EXTENDED_SYS_STATE")
    assert ext.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    gcs.command(mavlink.MAV_CMD_NAV_LAND)
    fly(world, gcs, 1.0)
    assert gcs.last("HEARTBEAT").custom_mode == 9  # LAND
    assert gcs.last("EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_LANDING
    fly(world, gcs, 25.0)
    assert not v.armed
    hb = gcs.last("HEARTBEAT")
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert gcs.last("EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    assert v.dyn.state.agl_m < 0.11 and not v.crashed
    texts = [m.text for m in gcs.of_type("STATUSTEXT")]
    assert "Landed" in texts and "Disarming motors" in texts


def test_position_setpoint_with_velocity_feed_forward_follows_a_ramp(one):
    world, gcs = one
    airborne(world, gcs, alt_m=5.0)
    v = world.vehicles[1]
    speed = 2.0
    errors = []

    def send():
        t = world.time_s - t0
        x = min(speed * t, 12.0)
        vx = speed if speed * t < 12.0 else 0.0
        gcs.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_VEL,
                                                   x, 0.0, -5.0, vx, 0.0, 0.0, 0, 0, 0, 0, 0)
        if 3.0 < t < 5.5:  # the start of the ramp is a velocity step, shaped at PSC_JERK_XY (5 m/s^3)
            errors.append(abs(v.est_pos_ned_m()[0] - x))

    t0 = world.time_s
    fly(world, gcs, 10.0, each=send)
    assert max(errors) < 0.5, max(errors)  # feed-forward: small lag while moving
    x, y, z = v.est_pos_ned_m()
    assert abs(x - 12.0) < 0.3 and abs(y) < 0.3 and abs(z + 5.0) < 0.3


def test_velocity_only_type_mask_and_yaw(one):
    world, gcs = one
    airborne(world, gcs, alt_m=5.0)
    v = world.vehicles[1]

    def send():
        gcs.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, VEL_ONLY & ~(1 << 10),
                                                   0, 0, 0, 0.0, 1.5, 0.0, 0, 0, 0, math.radians(90), 0)

    fly(world, gcs, 6.0, each=send)
    vel = v.dyn.state.vel_ned_m_s
    assert abs(vel[1] - 1.5) < 0.2 and abs(vel[0]) < 0.2 and abs(vel[2]) < 0.2
    assert abs(math.degrees(v.dyn.state.yaw_rad) - 90) < 5
    att = gcs.last("ATTITUDE")
    assert abs(math.degrees(att.yaw) - 90) < 6


def test_position_only_step_and_ignored_fields(one):
    """A position-only mask ignores velocity fields even when they hold nonsense."""
    world, gcs = one
    airborne(world, gcs, alt_m=4.0)
    v = world.vehicles[1]

    def send():
        gcs.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY,
                                                   -6.0, 4.0, -7.0, 99.0, -99.0, 99.0, 50, 50, 50, 0, 0)

    fly(world, gcs, 12.0, each=send)
    x, y, z = v.est_pos_ned_m()
    assert math.dist((x, y, z), (-6.0, 4.0, -7.0)) < 0.3
    speeds = [math.hypot(m.vx, m.vy) for m in gcs.of_type("LOCAL_POSITION_NED")]
    assert max(speeds) <= v.cfg.max_speed_xy_m_s + 0.5


def test_loiter_holds_and_rtl_comes_home_and_lands(one):
    world, gcs = one
    airborne(world, gcs, alt_m=5.0)
    v = world.vehicles[1]
    fly(world, gcs, 8.0, each=lambda: gcs.mav.set_position_target_local_ned_send(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY, 8.0, -6.0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0))
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 5)  # LOITER
    fly(world, gcs, 6.0)  # no setpoints: LOITER has no setpoint failsafe
    assert v.mode == 5 and v.armed
    assert math.dist(v.est_pos_ned_m(), (8.0, -6.0, -5.0)) < 0.5
    gcs.command(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
    fly(world, gcs, 8.0)
    assert -v.est_pos_ned_m()[2] > 10.0  # climbed towards RTL_ALT (15 m) first
    fly(world, gcs, 60.0)
    assert not v.armed and not v.crashed
    assert math.hypot(*v.true_pos_ned_m()[:2]) < 0.6
    assert mavlink.MAV_RESULT_ACCEPTED in gcs.acks(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)


def test_setpoint_while_landed_is_not_a_takeoff(one):
    world, gcs = one
    v = world.vehicles[1]
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    fly(world, gcs, 2.0, each=lambda: gcs.mav.set_position_target_local_ned_send(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY, 0, 0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0))
    assert v.armed and v.dyn.state.agl_m < 0.15  # as ArduPilot: GUIDED needs NAV_TAKEOFF first
    fly(world, gcs, 10.0)
    assert not v.armed  # auto-disarm (DISARM_DELAY) after idling on the ground


def test_a_repeated_takeoff_is_accepted_while_spooling_and_refused_once_off_the_ground(one):
    """ArduPilot's do_user_takeoff refuses only when land_complete has cleared: a GCS retrying after a
    lost ACK during the spool-up gets ACCEPTED (a FAILED there would write off a vehicle that is leaving)."""
    world, gcs = one
    v = world.vehicles[1]
    gcs.hello()
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)
    gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0)
    fly(world, gcs, 0.5)
    assert v.spooling()
    gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 6.0)
    fly(world, gcs, 0.3)
    assert gcs.acks(mavlink.MAV_CMD_NAV_TAKEOFF) == [mavlink.MAV_RESULT_ACCEPTED] * 2
    fly(world, gcs, 12.0)
    assert not v.spooling() and abs(-v.est_pos_ned_m()[2] - 6.0) < 0.3  # the repeat's altitude
    gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0)
    fly(world, gcs, 0.3)
    assert gcs.acks(mavlink.MAV_CMD_NAV_TAKEOFF)[-1] == mavlink.MAV_RESULT_FAILED


def test_guided_again_while_guided_keeps_the_target(one):
    """ArduPilot's Copter::set_mode returns at once for the mode it is in: a GCS resending GUIDED must
    not reset the target to where the vehicle happens to be (a wobble mid-show)."""
    world, gcs = one
    v = world.vehicles[1]
    airborne(world, gcs, alt_m=5.0)
    gcs.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_ONLY,
                                               8.0, 0.0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0)
    fly(world, gcs, 1.0)
    assert 0.5 < v.est_pos_ned_m()[0] < 7.0  # on its way
    gcs.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4)
    fly(world, gcs, 8.0)
    assert abs(v.est_pos_ned_m()[0] - 8.0) < 0.3  # still flew to the setpoint's x


def test_lockstep_world_is_deterministic(world_factory, make_gcs):
    """Same commands, same steps -> bit-identical flights (wind and Dryden turbulence included)."""
    import dataclasses

    from sitl.config import VehicleConfig

    cfg = dataclasses.replace(VehicleConfig(), wind_speed_m_s=5.0, wind_dir_deg=200.0, turbulence_severity=3)
    tracks = []
    for _ in range(2):
        world, port = world_factory(1, vehicle_cfg=cfg)
        gcs = make_gcs(port)
        airborne(world, gcs, alt_m=4.0)
        track = []

        def send(gcs=gcs, track=track, world=world):
            gcs.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POS_VEL,
                                                       2.0, 1.0, -4.0, 0.5, 0.0, 0.0, 0, 0, 0, 0, 0)
            track.append(world.vehicles[1].true_pos_ned_m())

        fly(world, gcs, 3.0, each=send)
        tracks.append(track)
        world.close()
    assert tracks[0] == tracks[1]
    assert tracks[0][0] != tracks[0][-1]  # it did move
