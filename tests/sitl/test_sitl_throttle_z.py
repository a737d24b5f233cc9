"""The vertical path as ArduPilot Copter 4.5.7 runs it (``ControllerGains.throttle_z``): an acceleration PID
on throttle behind a 2 Hz throttle filter, on real JSBSim vehicles stepped in process (no sockets used).

What can fail: the acceleration loop lagging the way ArduPilot's does (about half the asked
acceleration at once, the rest within a second; the ideal path is faster), the hover throttle it
settles at, and a climb at constant speed tracked without a steady error (the integrator)."""

from __future__ import annotations

import dataclasses

import pytest

from sitl.config import ControllerGains, VehicleConfig
from sitl.control import Target
from sitl.vehicle import Mode
from sitl.world import VehicleSpec, World


def _hovering(throttle_z: bool) -> World:
    cfg = dataclasses.replace(VehicleConfig(), max_accel_z_m_s2=5.0, max_jerk_z_m_s3=20.0,
                              gains=dataclasses.replace(ControllerGains(), throttle_z=throttle_z))
    w = World([VehicleSpec(0, 1, 0, (0.0, 0.0))], vehicle_cfg=cfg)
    v = w.vehicles[1]
    v.set_mode(int(Mode.GUIDED))
    assert v.arm(True)[0] and v.takeoff(10.0)[0]
    assert w.run_until(lambda: v.dyn.state.pos_ned_m[2] < -9.5, 30.0)
    v.set_guided_target(Target(pos_ned_m=(0.0, 0.0, -10.0)))
    w.run_for(6.0)
    return w


def _climb_response(throttle_z: bool) -> tuple[list[float], float, float]:
    """Vertical speed (up, m/s) every 0.1 s after a 1 m/s climb is asked (velocity target, no feed-forward),
    the throttle at hover before, and the height error after 8 s of the ramp it then follows."""
    w = _hovering(throttle_z)
    try:
        v = w.vehicles[1]
        hover = v.ctrl.throttle
        z0 = v.dyn.state.pos_ned_m[2]
        t0 = w.time_s
        out = []
        for _ in range(40):
            t = w.time_s - t0
            v.set_guided_target(Target(pos_ned_m=(0.0, 0.0, z0 - 1.0 * t), vel_ned_m_s=(0.0, 0.0, -1.0)))
            w.run_for(0.1)
            out.append(-v.dyn.state.vel_ned_m_s[2])
        for _ in range(40):
            t = w.time_s - t0
            v.set_guided_target(Target(pos_ned_m=(0.0, 0.0, z0 - 1.0 * t), vel_ned_m_s=(0.0, 0.0, -1.0)))
            w.run_for(0.1)
        err = v.dyn.state.pos_ned_m[2] - (z0 - 1.0 * (w.time_s - t0))
        return out, hover, err
    finally:
        w.close()


def test_throttle_path_lags_as_ardupilots_and_settles() -> None:
    ap, hover, err = _climb_response(True)
    ideal, _, err_ideal = _climb_response(False)

    def rise_s(vz: list[float], frac: float) -> float:
        return next(0.1 * (k + 1) for k, x in enumerate(vz) if x >= frac)

    # the hover throttle is the airframe's weight over its full thrust (ArduPilot's learnt MOT_THST_HOVER)
    assert hover == pytest.approx(1.5 * 9.80665 / 36.0, abs=0.02)
    # it gets there more slowly than the ideal path, but gets there
    assert ap[1] < 0.7 * ideal[1] and ap[2] < 0.8 * ideal[2], (ap[:6], ideal[:6])  # 0.2 s, 0.3 s in
    assert rise_s(ap, 0.63) > rise_s(ideal, 0.63) - 1e-9
    assert rise_s(ap, 0.9) < 2.5, ap
    assert max(ap) < 1.5  # no wild overshoot
    # on the ramp, no steady height error (the acceleration loop's integrator holds the hover)
    assert abs(err) < 0.1 and abs(err_ideal) < 0.2, (err, err_ideal)


def test_change_speed_climb_caps_the_guided_takeoff_until_the_first_setpoint() -> None:
    """MAV_CMD_DO_CHANGE_SPEED type 2 (as ArduPilot's ModeGuided::set_speed_up): the takeoff climbs at it;
    the first setpoint after the takeoff gives back the vehicle's own limit (WPNAV_SPEED_UP); type 3 is
    refused, as not modelled, and outside GUIDED type 2 too."""
    w = World([VehicleSpec(0, 1, 0, (0.0, 0.0))])
    try:
        v = w.vehicles[1]
        assert not v.set_speed(0.8, 2.0)  # STABILIZE: refused
        v.set_mode(int(Mode.GUIDED))
        assert v.arm(True)[0]
        assert v.set_speed(0.8, 2.0) and not v.set_speed(1.0, 3.0)
        assert v.takeoff(10.0)[0]
        w.run_for(v.cfg.takeoff_spool_s + 2.5)
        assert 0.7 < -v.dyn.state.vel_ned_m_s[2] < 0.85  # climbing at 0.8, not at 2.5 m/s
        z = v.est_pos_ned_m()[2]
        v.set_guided_target(Target(pos_ned_m=(0.0, 0.0, z - 20.0)))
        w.run_for(3.0)
        assert -v.dyn.state.vel_ned_m_s[2] > 2.0 and v.climb_limit_m_s is None
    finally:
        w.close()
