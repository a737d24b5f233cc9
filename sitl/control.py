"""A cascaded multirotor controller of the kind ArduPilot and PX4 run.

position --(sqrt controller, speed and accel limits)--> velocity --(PI + feed-forward)--> acceleration
--> attitude + collective thrust --> body rates --> torques --> four rotor thrusts (quad X mixer).
Pure arithmetic on floats (no numpy: scalar ``math`` is several times faster for one vehicle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.config import AirframeConfig, ControllerGains, VehicleConfig


@dataclass
class Target:
    """What the controller follows. NED metres, m/s, m/s^2; None position means velocity control."""

    pos_ned_m: tuple[float, float, float] | None = None
    vel_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    acc_ned_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float | None = None
    yaw_rate_rad_s: float = 0.0


def wrap_pi(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def sqrt_controller(error: float, p: float, accel: float) -> float:
    """ArduPilot's sqrt controller: linear near the target, constant deceleration ``accel`` further out."""
    if accel <= 0.0:
        return error * p
    linear = accel / (p * p)
    if abs(error) <= linear:
        return error * p
    return math.copysign(math.sqrt(2.0 * accel * (abs(error) - 0.5 * linear)), error)


class CascadeController:
    """Stateful controller of one vehicle (integrators and the shaped velocity command)."""

    def __init__(self, cfg: VehicleConfig, gravity_m_s2: float) -> None:
        self.cfg = cfg
        self.g: ControllerGains = cfg.gains
        self.af: AirframeConfig = cfg.airframe
        self.gravity = gravity_m_s2
        self.speed_xy_limit_m_s = cfg.max_speed_xy_m_s
        #: climb-rate limit, m/s (the vehicle lowers it to the takeoff speed while taking off)
        self.speed_up_limit_m_s = cfg.max_speed_up_m_s
        self.reset()

    def reset(self, vel_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """Forget integrators; start the shaped velocity command at the current velocity."""
        self.vel_cmd = list(vel_ned_m_s)
        #: the shaped acceleration of the velocity command, m/s^2 (NED)
        self.acc_cmd = [0.0, 0.0, 0.0]
        self.i_xy = [0.0, 0.0]
        self.i_z = 0.0
        # ArduPilot's vertical path (ControllerGains.throttle_z): filtered velocity error, the vertical
        # acceleration PID's filtered error and integrator (throttle x 1000), the last velocity (for the
        # measured acceleration) and the low-passed throttle (0..1)
        self.vel_z_err = 0.0
        self.acc_z_err = 0.0
        self.acc_z_i = 0.0
        self.last_vz: float | None = None
        self.throttle = self.hover_throttle()
        self.yaw_hold_rad: float | None = None
        #: last collective thrust command, newtons (the land detector watches it)
        self.thrust_n = self.af.mass_kg * self.gravity

    def update(
        self,
        target: Target,
        pos: tuple[float, float, float],
        vel: tuple[float, float, float],
        roll: float,
        pitch: float,
        yaw: float,
        rates: tuple[float, float, float],
        dt: float,
    ) -> list[float]:
        """One control step; returns the four rotor thrust commands (N)."""
        cfg, g = self.cfg, self.g
        # --- position -> velocity command (sqrt controller + feed-forward, speed limits)
        vx, vy, vz = target.vel_ned_m_s
        if target.pos_ned_m is not None:
            ex, ey = target.pos_ned_m[0] - pos[0], target.pos_ned_m[1] - pos[1]
            exy = math.hypot(ex, ey)
            if exy > 1e-9:
                s = sqrt_controller(exy, g.pos_xy_p, cfg.max_accel_xy_m_s2) / exy
                vx += ex * s
                vy += ey * s
            vz += sqrt_controller(target.pos_ned_m[2] - pos[2], g.pos_z_p, cfg.max_accel_z_m_s2)
        vxy = math.hypot(vx, vy)
        if vxy > self.speed_xy_limit_m_s:
            k = self.speed_xy_limit_m_s / vxy
            vx, vy = vx * k, vy * k
        vz = min(max(vz, -self.speed_up_limit_m_s), cfg.max_speed_down_m_s)
        # kinematic shaping (ArduPilot's shape_vel_accel): the velocity command moves towards its target
        # through an acceleration that is limited (WPNAV_ACCEL, _Z) and changes at most at PSC_JERK_XY/_Z
        acc = self.acc_cmd
        fx, fy, fz = target.acc_ned_m_s2
        cmd = self.vel_cmd
        jxy, jz = cfg.max_jerk_xy_m_s3, cfg.max_jerk_z_m_s3
        ex_v, ey_v = vx - cmd[0], vy - cmd[1]
        e = math.hypot(ex_v, ey_v)
        s = sqrt_controller(e, jxy / cfg.max_accel_xy_m_s2, jxy) / e if e > 1e-9 else 0.0
        tx, ty = ex_v * s + fx, ey_v * s + fy
        t = math.hypot(tx, ty)
        if t > cfg.max_accel_xy_m_s2:
            tx, ty = tx * cfg.max_accel_xy_m_s2 / t, ty * cfg.max_accel_xy_m_s2 / t
        dx, dy = tx - acc[0], ty - acc[1]
        d = math.hypot(dx, dy)
        if d > jxy * dt:
            dx, dy = dx * jxy * dt / d, dy * jxy * dt / d
        tz = sqrt_controller(vz - cmd[2], jz / cfg.max_accel_z_m_s2, jz) + fz
        tz = min(max(tz, -cfg.max_accel_z_m_s2), cfg.max_accel_z_m_s2)
        acc[0] += dx
        acc[1] += dy
        acc[2] += min(max(tz - acc[2], -jz * dt), jz * dt)
        cmd[0] += acc[0] * dt
        cmd[1] += acc[1] * dt
        cmd[2] += acc[2] * dt
        # --- velocity -> acceleration (PI + the shaped acceleration as feed-forward)
        evx, evy, evz = cmd[0] - vel[0], cmd[1] - vel[1], cmd[2] - vel[2]
        self.i_xy[0] = min(max(self.i_xy[0] + evx * g.vel_xy_i * dt, -2.0), 2.0)
        self.i_xy[1] = min(max(self.i_xy[1] + evy * g.vel_xy_i * dt, -2.0), 2.0)
        ax = acc[0] + g.vel_xy_p * evx + self.i_xy[0]
        ay = acc[1] + g.vel_xy_p * evy + self.i_xy[1]
        if not g.throttle_z:
            self.i_z = min(max(self.i_z + evz * g.vel_z_i * dt, -4.0), 4.0)
            az = acc[2] + g.vel_z_p * evz + self.i_z
            return self._attitude_and_thrust(ax, ay, az, target, roll, pitch, yaw, rates, dt)
        self.vel_z_err += _alpha(g.psc_velz_flte_hz, dt) * (evz - self.vel_z_err)
        self.i_z = min(max(self.i_z + self.vel_z_err * g.psc_velz_i * dt, -10.0), 10.0)
        az = acc[2] + g.psc_velz_p * self.vel_z_err + self.i_z
        return self._attitude_and_thrust(ax, ay, az, target, roll, pitch, yaw, rates, dt,
                                         throttle=self._throttle_z(az, vel[2], dt))

    def hover_throttle(self) -> float:
        """Throttle (0..1 of the four rotors' full thrust) that holds the vehicle level: ArduPilot's
        MOT_THST_HOVER, which it learns in flight (MOT_HOVER_LEARN 2) and its thrust curve makes linear."""
        return self.af.mass_kg * self.gravity / (4.0 * self.af.rotor_max_thrust_n)

    def _throttle_z(self, az_target_ned: float, vz_ned: float, dt: float) -> float:
        """ArduPilot's vertical acceleration controller: throttle (0..1, low-passed) for an acceleration
        target (NED m/s^2), from the acceleration measured (the velocity's change over the step, as the
        IMU sees it; gravity taken out)."""
        g = self.g
        a_meas_up = 0.0 if self.last_vz is None else -(vz_ned - self.last_vz) / dt
        self.last_vz = vz_ned
        # ArduPilot works in cm/s/s, up positive; the PID's output is throttle x 1000
        err_cm = 100.0 * (-az_target_ned - a_meas_up)
        self.acc_z_err += _alpha(g.psc_accz_flte_hz, dt) * (err_cm - self.acc_z_err)
        hover = self.hover_throttle()
        imax = max(g.psc_accz_imax, 1000.0 * hover)  # "imax always large enough to overpower hover throttle"
        self.acc_z_i = min(max(self.acc_z_i + self.acc_z_err * g.psc_accz_i * dt, -imax), imax)
        thr = min(max(hover + 0.001 * (g.psc_accz_p * self.acc_z_err + self.acc_z_i), 0.0), 1.0)
        self.throttle += _alpha(g.throttle_cutoff_hz, dt) * (thr - self.throttle)
        return self.throttle

    def _attitude_and_thrust(
        self,
        ax: float,
        ay: float,
        az: float,
        target: Target,
        roll: float,
        pitch: float,
        yaw: float,
        rates: tuple[float, float, float],
        dt: float,
        throttle: float | None = None,
    ) -> list[float]:
        """Attitude and collective thrust for an acceleration (NED m/s^2); ``throttle`` (0..1) sets the
        collective instead of the vertical acceleration (the tilt still follows ``az``)."""
        g, af = self.g, self.af
        lift = min(max(self.gravity - az, 0.2 * self.gravity), 2.0 * self.gravity)
        axy_max = lift * math.tan(math.radians(g.tilt_max_deg))
        axy = math.hypot(ax, ay)
        if axy > axy_max:
            ax, ay = ax * axy_max / axy, ay * axy_max / axy
        cy, sy = math.cos(yaw), math.sin(yaw)
        a_fwd = cy * ax + sy * ay
        a_right = -sy * ax + cy * ay
        pitch_d = math.atan2(-a_fwd, lift)
        roll_d = math.atan2(a_right * math.cos(pitch_d), lift)
        # yaw: hold the last heading unless a target heading is given
        if target.yaw_rad is not None:
            self.yaw_hold_rad = target.yaw_rad
        elif self.yaw_hold_rad is None or target.yaw_rate_rad_s != 0.0:
            self.yaw_hold_rad = yaw
        r_sp = g.yaw_p * wrap_pi(self.yaw_hold_rad - yaw) + target.yaw_rate_rad_s
        r_sp = min(max(r_sp, -g.yaw_rate_max_rad_s), g.yaw_rate_max_rad_s)
        p_sp = g.att_p * (roll_d - roll)
        q_sp = g.att_p * (pitch_d - pitch)
        # rates -> torques
        tl = af.ixx_kg_m2 * g.rate_p * (p_sp - rates[0])
        tm = af.iyy_kg_m2 * g.rate_p * (q_sp - rates[1])
        tn = af.izz_kg_m2 * g.rate_p * 0.5 * (r_sp - rates[2])
        tilt_cos = max(math.cos(roll) * math.cos(pitch), 0.5)
        if throttle is None:
            thrust = af.mass_kg * lift / tilt_cos
        else:  # ArduPilot's angle boost (get_throttle_boosted): / cos(tilt), at most 1
            thrust = min(4.0 * af.rotor_max_thrust_n * throttle / tilt_cos, 4.0 * af.rotor_max_thrust_n)
        self.thrust_n = thrust
        return mix_quad_x(thrust, tl, tm, tn, af)


def _alpha(cutoff_hz: float, dt: float) -> float:
    """The step of a first-order low-pass at ``cutoff_hz`` (ArduPilot's calc_lowpass_alpha_dt); 1 when off."""
    if cutoff_hz <= 0.0:
        return 1.0
    rc = 1.0 / (2.0 * math.pi * cutoff_hz)
    return dt / (dt + rc)


def mix_quad_x(thrust_n: float, roll_nm: float, pitch_nm: float, yaw_nm: float, af: AirframeConfig) -> list[float]:
    """Quad-X mixer (ArduPilot order: front-right, back-left, front-left, back-right); thrusts in N."""
    t = thrust_n * 0.25
    r = roll_nm / (4.0 * af.arm_m)
    p = pitch_nm / (4.0 * af.arm_m)
    y = yaw_nm / (4.0 * af.yaw_torque_per_thrust_m)
    cmds = [t - r + p + y, t + r - p + y, t + r + p - y, t - r - p - y]
    top = af.rotor_max_thrust_n
    return [min(max(c, 0.0), top) for c in cmds]
