"""Every default of a simulated vehicle and of the fleet, defined once (shown by ``clipswarm sitl --help``)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Origin:
    """Geodetic fleet origin: ground point at local (0, 0, 0). Default: ArduPilot SITL's CMAC field."""

    lat_deg: float = -35.363262
    lon_deg: float = 149.165237
    #: ground elevation above mean sea level, metres
    alt_amsl_m: float = 584.0


@dataclass(frozen=True)
class AirframeConfig:
    """The 1.5 kg show quad (``sitl/aircraft/quad15``): what the controller knows of the airframe."""

    mass_kg: float = 1.5
    ixx_kg_m2: float = 0.019
    iyy_kg_m2: float = 0.019
    izz_kg_m2: float = 0.025
    #: rotor distance from the centre along each body axis (X frame), metres
    arm_m: float = 0.16
    #: rotor drag torque per newton of thrust, N m / N
    yaw_torque_per_thrust_m: float = 0.016
    #: max thrust of one rotor, newtons (4 x 9 N = 2.4 x the weight)
    rotor_max_thrust_n: float = 9.0
    #: first-order motor/ESC time constant, seconds
    motor_tau_s: float = 0.03
    #: height of the centre of gravity above the ground when the feet touch it, metres
    cg_height_m: float = 0.10


@dataclass(frozen=True)
class ControllerGains:
    """Cascaded controller gains (position -> velocity -> acceleration/attitude -> rates -> thrust)."""

    pos_xy_p: float = 1.0
    pos_z_p: float = 1.0
    vel_xy_p: float = 3.0
    vel_xy_i: float = 0.6
    vel_z_p: float = 4.0
    vel_z_i: float = 1.5
    #: attitude angle error -> body rate, 1/s
    att_p: float = 7.0
    #: body rate error -> angular acceleration, 1/s
    rate_p: float = 18.0
    yaw_p: float = 2.0
    #: max yaw rate, rad/s
    yaw_rate_max_rad_s: float = 1.5
    #: max tilt, degrees
    tilt_max_deg: float = 35.0


@dataclass(frozen=True)
class VehicleConfig:
    """Behaviour of one vehicle. Fields map onto ArduPilot-named parameters (see ``sitl.params``)."""

    max_speed_xy_m_s: float = 10.0
    max_speed_up_m_s: float = 2.5
    max_speed_down_m_s: float = 1.5
    max_accel_xy_m_s2: float = 5.0
    max_accel_z_m_s2: float = 3.0
    takeoff_speed_m_s: float = 1.5
    land_speed_m_s: float = 0.5
    #: descend at max_speed_down_m_s above this height, at land_speed_m_s below it
    land_slow_alt_m: float = 10.0
    rtl_alt_m: float = 15.0
    #: setpoints stop in GUIDED for this long -> hold position
    guided_hold_timeout_s: float = 1.0
    #: ... and for this long -> land (failsafe)
    guided_land_timeout_s: float = 5.0
    fence_enable: bool = True
    fence_radius_m: float = 300.0
    fence_alt_max_m: float = 120.0
    battery_capacity_mah: float = 5000.0
    #: remaining capacity that triggers the low-battery failsafe (land), mAh
    battery_low_mah: float = 750.0
    battery_cells: int = 4
    #: auto-disarm after this long armed on the ground without taking off, seconds
    disarm_delay_s: float = 10.0
    #: honour LED_CONTROL (ArduPilot NTF_LED_OVERRIDE = 1)
    led_override: bool = True
    arming_check: bool = True
    #: steady wind blowing FROM this direction (degrees from north) at this speed
    wind_speed_m_s: float = 0.0
    wind_dir_deg: float = 0.0
    #: JSBSim MIL-F-8785C Dryden turbulence scaled by wind_speed_m_s: 0 off, 1..7 severity
    #: (probability-of-exceedance index; 3 is "light to moderate")
    turbulence_severity: int = 0
    #: GPS position noise, 1 sigma, metres (Gauss-Markov, 2 s correlation; vertical half); 0 = perfect
    gps_noise_m: float = 0.0
    #: telemetry (LOCAL_POSITION_NED, GLOBAL_POSITION_INT, ATTITUDE) rate, Hz
    telemetry_hz: float = 10.0
    airframe: AirframeConfig = field(default_factory=AirframeConfig)
    gains: ControllerGains = field(default_factory=ControllerGains)


@dataclass(frozen=True)
class SimConfig:
    """Simulation stepping."""

    #: JSBSim rate, Hz (the feet's spring-dampers need 100 Hz or more)
    physics_hz: float = 100.0
    #: flight controller (and vehicle logic) rate, Hz; physics_hz / control_hz JSBSim steps per control
    #: step. 50 saves about a third of the CPU per vehicle for big fleets, at a small loss of tracking
    control_hz: float = 100.0
    #: lock-step frame: every process waits for the others after this much simulated time, seconds
    frame_s: float = 0.05
