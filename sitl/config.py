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
    #: ArduPilot Copter's vertical path (AC_PosControl::update_z_controller, 4.5.7 defaults) instead of
    #: the ideal one above (vertical acceleration straight to thrust): velocity error (low-passed at
    #: PSC_VELZ_FLTE 5 Hz) x PSC_VELZ_P 5 (PSC_VELZ_I 0) + the acceleration feed-forward is an
    #: acceleration target; a PID on the measured vertical acceleration (PSC_ACCZ_P 0.5, _I 1.0,
    #: _IMAX 800, error low-passed at PSC_ACCZ_FLTE 20 Hz; 0.001 throttle per cm/s/s) adds to the
    #: hover throttle; the throttle is low-passed at 2 Hz (POSCONTROL_THROTTLE_CUTOFF_FREQ_HZ) before
    #: the motors, with ArduPilot's angle boost. False: the ideal path (vel_z_p, vel_z_i).
    throttle_z: bool = True
    psc_velz_p: float = 5.0
    psc_velz_i: float = 0.0
    psc_velz_flte_hz: float = 5.0
    psc_accz_p: float = 0.5
    psc_accz_i: float = 1.0
    #: PSC_ACCZ_IMAX 800 (in throttle x 1000)
    psc_accz_imax: float = 800.0
    psc_accz_flte_hz: float = 20.0
    #: low-pass of the throttle the position controller sends the motors, Hz
    throttle_cutoff_hz: float = 2.0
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
class ShowConfig:
    """Skybrush's drone-show parameters (``SHOW_*`` of the fork's AC_DroneShowManager, CMCopter-4.5), with the
    fork's defaults. Units are the parameters' own (1e-7 degrees, mm, degrees, seconds of GPS week)."""

    #: SHOW_START_TIME: start of the show, GPS time of week, s (-1: none). Volatile: -1 at every boot
    start_time_gps_s: int = -1
    #: SHOW_START_AUTH: 0 revoked, 1 live, 2 rehearsal, 3 lights only. Volatile: 0 at every boot
    start_auth: int = 0
    #: SHOW_ORIGIN_LAT / _LNG: show origin, 1e-7 degrees (0: not set)
    origin_lat_e7: int = 0
    origin_lng_e7: int = 0
    #: SHOW_ORIGIN_AMSL: altitude of the show origin above mean sea level, mm (< -9999999: not set, the show
    #: is flown relative to home)
    origin_amsl_mm: int = -10000000
    #: SHOW_ORIENTATION: the show's x axis, degrees clockwise from north (< 0: not set)
    orientation_deg: float = -1.0
    #: SHOW_MODE_BOOT: bit 0 boot in show mode, bit 1 enter it when authorised
    mode_boot: int = 2
    #: SHOW_GROUP
    group: int = 0
    #: SHOW_SYNC_MODE: 0 countdown (DATA16 start packets), 1 GPS time (SHOW_START_TIME)
    sync_mode: int = 1
    #: SHOW_POST_ACTION: 0 loiter, 1 land, 2 RTL, 3 RTL if back over the takeoff point, else land
    post_action: int = 1
    #: SHOW_CTRL_MODE: bit 0 velocity feed-forward, bit 1 acceleration feed-forward
    ctrl_mode: int = 1
    #: SHOW_CTRL_RATE: trajectory setpoints per second
    ctrl_rate_hz: int = 10
    #: SHOW_VEL_FF_GAIN
    vel_ff_gain: float = 1.0
    #: SHOW_TAKEOFF_ALT: climb this much at the start before following the trajectory, m
    takeoff_alt_m: float = 2.5
    #: SHOW_TAKEOFF_ERR: farther than this from the takeoff point (horizontally) and it will not start, m (0: off)
    takeoff_err_m: float = 3.0
    #: SHOW_MAX_XY_ERR / _Z_ERR: drift from the trajectory reported in the status packet, m
    max_xy_err_m: float = 3.0
    max_z_err_m: float = 3.0
    #: SHOW_PRE_LIGHTS: brightness of the ground status lights (0 off, 1 25 %, 2 50 %, 3 100 %, > 3 percent)
    pre_lights: int = 2
    #: SHOW_LED0_*: where the show light goes (hardware; kept as values only)
    led0_type: int = 0
    led0_chan: int = 0
    led0_count: int = 16
    led0_gamma: float = 1.0
    led0_wtemp: float = 0.0
    led0_minbri: float = 0.0
    #: SHOW_HFENCE_*: hard fence (kept as values only: not simulated)
    hfence_en: int = 0
    hfence_dist_m: float = 25.0
    hfence_to_s: float = 5.0
    #: SHOW_BFENCE_*: bubble fence around the trajectory during the performance
    bfence_en: int = 1
    bfence_dxy_m: float = 10.0
    bfence_dz_m: float = 10.0
    bfence_to_s: float = 5.0
    #: SHOW_BFENCE_ACT: 0 none, 1 report, 2 flash lights, 3 RTL, 4 land, 5 disarm
    bfence_act: int = 1


@dataclass(frozen=True)
class VehicleConfig:
    """Behaviour of one vehicle. Fields map onto ArduPilot-named parameters (see ``sitl.params``); the
    defaults are stock ArduPilot Copter 4.5.7's (copter.parm SITL defaults) where a show can tell."""

    max_speed_xy_m_s: float = 10.0
    max_speed_up_m_s: float = 2.5
    max_speed_down_m_s: float = 1.5
    #: WPNAV_ACCEL 250 cm/s/s (ArduPilot 4.5.7)
    max_accel_xy_m_s2: float = 2.5
    #: WPNAV_ACCEL_Z 100 cm/s/s
    max_accel_z_m_s2: float = 1.0
    #: PSC_JERK_XY 5 m/s/s/s: how fast the shaped horizontal acceleration may change (ArduPilot's
    #: shape_vel_accel: the velocity command follows its target through a jerk-limited acceleration)
    max_jerk_xy_m_s3: float = 5.0
    #: PSC_JERK_Z 5 m/s/s/s, the same vertically
    max_jerk_z_m_s3: float = 5.0
    #: PILOT_SPEED_UP 250 cm/s
    takeoff_speed_m_s: float = 2.5
    #: from the takeoff ACK until the climb starts (ArduPilot 4.5.7 SITL: 2.9 s from the ACK to 0.3 m up, ours
    #: 2.1 s + the climb to 0.3 m, measured by bench/ardupilot_compare.py; ArduPilot spools its motors, then
    #: ramps the throttle until it leaves the ground; not a parameter of ArduPilot's)
    takeoff_spool_s: float = 2.1
    #: the same for a drone show's takeoff, whose motors have idled since 8 s before it (Skybrush's fork SITL,
    #: bench/sitl_show_vs_fork.py: it leaves the ground about 0.4 s after its takeoff time; the fork's
    #: takeoff-time formula assumes MOT_SPOOL_TIME, 0.5 s; not a parameter)
    show_takeoff_spool_s: float = 0.5
    land_speed_m_s: float = 0.5
    #: descend at max_speed_down_m_s above this height, at land_speed_m_s below it
    land_slow_alt_m: float = 10.0
    rtl_alt_m: float = 15.0
    #: velocity/acceleration setpoints stop in GUIDED for this long -> hold position (GUID_TIMEOUT; a
    #: lone position target is held for ever, as in ArduPilot)
    guided_hold_timeout_s: float = 3.0
    #: ... and for this long -> land (ours, FS_GUID_LAND; 0 = never, as ArduPilot)
    guided_land_timeout_s: float = 0.0
    #: FS_GCS_ENABLE: no GCS heartbeat for gcs_timeout_s while flying -> 0 nothing, 1 RTL, else LAND
    gcs_failsafe: int = 0
    #: FS_GCS_TIMEOUT
    gcs_timeout_s: float = 5.0
    fence_enable: bool = False
    fence_radius_m: float = 300.0
    fence_alt_max_m: float = 100.0
    battery_capacity_mah: float = 5000.0
    #: remaining capacity that triggers the low-battery failsafe (land), mAh (0 = off, ArduPilot's default)
    battery_low_mah: float = 0.0
    battery_cells: int = 4
    #: auto-disarm after this long armed on the ground without taking off, seconds
    disarm_delay_s: float = 10.0
    #: honour LED_CONTROL (ArduPilot NTF_LED_OVERRIDE; 0 by default: LED_CONTROL is ignored)
    led_override: bool = False
    arming_check: bool = True
    #: steady wind blowing FROM this direction (degrees from north) at this speed
    wind_speed_m_s: float = 0.0
    wind_dir_deg: float = 0.0
    #: JSBSim MIL-F-8785C Dryden turbulence scaled by wind_speed_m_s: 0 off, 1..7 severity
    #: (probability-of-exceedance index; 3 is "light to moderate")
    turbulence_severity: int = 0
    #: GPS position noise, 1 sigma, metres (Gauss-Markov, 2 s correlation; vertical half); 0 = perfect
    gps_noise_m: float = 0.0
    #: SR0_POSITION: LOCAL_POSITION_NED, GLOBAL_POSITION_INT rate, Hz (0: only when asked, as ArduPilot)
    telemetry_hz: float = 0.0
    #: SR0_EXT_STAT: SYS_STATUS, GPS_RAW_INT rate, Hz
    ext_stat_hz: float = 0.0
    #: SR0_EXTRA1: ATTITUDE rate, Hz
    extra1_hz: float = 0.0
    #: SR0_EXTRA2: VFR_HUD rate, Hz
    extra2_hz: float = 0.0
    #: boot with the streams Skybrush's firmware starts unasked (its initialise_custom_message_intervals: the
    #: DATA16 show status and GLOBAL_POSITION_INT at 2 Hz, SYS_STATUS and GPS_RAW_INT at 1 Hz); off: stock
    #: ArduPilot's nothing-unasked (a GCS then asks for DATA16 by SET_MESSAGE_INTERVAL, which the fork takes too)
    skybrush_streams: bool = False
    airframe: AirframeConfig = field(default_factory=AirframeConfig)
    gains: ControllerGains = field(default_factory=ControllerGains)
    #: Skybrush's drone-show parameters (SHOW_*)
    show: ShowConfig = field(default_factory=ShowConfig)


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
    #: the vehicles' GPS clock: UNIX time at simulated time 0, s (GPS time = this + simulated time, leap
    #: seconds applied for GPS week/time of week); 0 = the wall clock when the fleet (or World) starts
    gps_epoch_unix_s: float = 0.0
