"""One simulated vehicle: flight modes, arming, takeoff/land, failsafes, battery and light, like ArduPilot Copter.

No sockets here: ``sitl.endpoint`` turns MAVLink into calls on this class and its state into telemetry.
Local frame: NED metres relative to the vehicle's own home (where it booted), as ArduPilot's EKF origin.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from enum import IntEnum

from sitl.config import VehicleConfig
from sitl.control import CascadeController, Target
from sitl.dynamics import QuadDynamics
from sitl.ftp import FileStore
from sitl.geo import latlon_to_ne, ne_to_latlon
from sitl.show import DroneShow


class Mode(IntEnum):
    """ArduPilot Copter custom modes this vehicle flies."""

    STABILIZE = 0
    GUIDED = 4
    LOITER = 5
    RTL = 6
    LAND = 9
    BRAKE = 17
    #: Skybrush's drone-show mode (its ArduPilot fork; sitl.show)
    DRONE_SHOW = 127


class Phase(IntEnum):
    """Where the vehicle is; the values are MAVLink's MAV_LANDED_STATE."""

    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


ARMABLE_MODES = (Mode.STABILIZE, Mode.GUIDED, Mode.LOITER, Mode.BRAKE, Mode.DRONE_SHOW)
#: MAV_CMD_COMPONENT_ARM_DISARM param2 that forces arming/disarming (ArduPilot's magic number)
FORCE_MAGIC = 21196.0
#: rotor thrust while armed on the ground (spin at idle), fraction of max
IDLE_FRACTION = 0.05
#: battery, crash and failsafe checks run this often, seconds
SLOW_PERIOD_S = 0.1
#: a failing pre-arm check is repeated as STATUSTEXT this often while disarmed, seconds
PREARM_REPEAT_S = 30.0


@dataclass
class Faults:
    """Injected faults currently active on this vehicle."""

    gps_offset_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class Events:
    """Text messages the vehicle wants to say (STATUSTEXT), as (MAV_SEVERITY, text)."""

    pending: list[tuple[int, str]] = field(default_factory=list)

    def say(self, severity: int, text: str) -> None:
        """Queue a STATUSTEXT (severity 0 emergency ... 6 info)."""
        self.pending.append((severity, text[:50]))


class Vehicle:
    """Flight logic of one quad on top of its JSBSim dynamics."""

    def __init__(self, sysid: int, cfg: VehicleConfig, dyn: QuadDynamics, home_ne_m: tuple[float, float],
                 number: int | None = None) -> None:
        #: the MAVLink system id (unique on its network); ``number``: the fleet's own, unique across networks
        self.sysid = sysid
        self.number = sysid if number is None else number
        self.cfg = cfg
        self.dyn = dyn
        self.ctrl = CascadeController(cfg, dyn.gravity_m_s2)
        #: the boot point in the fleet frame (north, east): the EKF origin, zero of the local frame
        self.home_ne_m = home_ne_m
        self.origin_lat_deg, self.origin_lon_deg = ne_to_latlon(dyn.lat0_deg, dyn.lon0_deg, *home_ne_m)
        self.origin_alt_amsl_m = dyn.ground_amsl_m + cfg.airframe.cg_height_m
        #: home (geodetic): the boot point until the vehicle arms (then where it armed, as ArduPilot) or
        #: MAV_CMD_DO_SET_HOME moves it
        self.home_lat_deg, self.home_lon_deg = self.origin_lat_deg, self.origin_lon_deg
        self.home_alt_amsl_m = self.origin_alt_amsl_m
        #: when the last GCS heartbeat was heard (vehicle time; FS_GCS_ENABLE)
        self.gcs_heard_s = -math.inf
        self.gcs_failsafe = False
        #: vehicle time of the takeoff ACK (spool-up runs from there)
        self.takeoff_start_s = 0.0
        #: the spool-up of the takeoff under way, s
        self._spool_s = cfg.takeoff_spool_s
        self.time_s = 0.0
        self.mode = Mode.STABILIZE
        self.phase = Phase.ON_GROUND
        self.armed = False
        self.crashed = False
        self.target = Target()
        self.takeoff_alt_m = 0.0
        #: MAV_CMD_DO_CHANGE_SPEED climb speed (type 2) in GUIDED, m/s; None: the mode's own. As ArduPilot's
        #: ModeGuided::set_speed_up: its takeoff climbs at it, and it lasts until the next position/velocity
        #: control starts (the first setpoint after a takeoff, or GUIDED entered again)
        self.climb_limit_m_s: float | None = None
        self.armed_on_ground_s = 0.0
        self.last_setpoint_s = -1.0
        self.setpoint_stream = False
        self.holding = False
        self.landed_for_s = 0.0
        self.tilt_for_s = 0.0
        self.rtl_stage = 0
        self.fence_breached = False
        self.battery_failsafe = False
        self.consumed_mah = 0.0
        self.current_a = 0.0
        self.led_rgb = (0, 0, 0)
        #: the show light's changes to send as DEBUG_VECT "rgb" (SHOW_LED0_TYPE 1): (boot ms, colour)
        self.rgb_out: list[tuple[int, tuple[int, int, int]]] = []
        self.faults = Faults()
        self.events = Events()
        #: the vehicle's files (MAVLink FTP, sitl.ftp): ``files.read('/collmot/show.skyb')`` -> bytes | None
        self.files = FileStore()
        self._turbulence = 0
        self._slow_dt = 0.0
        self._gps_noise = (0.0, 0.0, 0.0)
        self._next_prearm_text_s = PREARM_REPEAT_S
        self._rng = random.Random(self.number)  # deterministic per vehicle
        #: the GPS clock: UNIX time at vehicle time 0 (the World sets it; SimConfig.gps_epoch_unix_s)
        self.gps_epoch_unix_s = 0.0
        self.apply_wind()
        #: Skybrush's drone-show manager and mode 127 (reads ``self.files`` when the vehicle has a file store)
        self.show = DroneShow(self)

    # ------------------------------------------------------------------ state
    def est_pos_ned_m(self) -> tuple[float, float, float]:
        """Estimated position (true + GPS noise + any GPS glitch), local NED relative to home."""
        p = self.dyn.state.pos_ned_m
        o = self.faults.gps_offset_ned_m
        w = self._gps_noise
        return (p[0] - self.home_ne_m[0] + o[0] + w[0], p[1] - self.home_ne_m[1] + o[1] + w[1], p[2] + o[2] + w[2])

    def true_pos_ned_m(self) -> tuple[float, float, float]:
        """True position in the local frame (home-relative NED)."""
        p = self.dyn.state.pos_ned_m
        return (p[0] - self.home_ne_m[0], p[1] - self.home_ne_m[1], p[2])

    def est_latlon_alt(self) -> tuple[float, float, float]:
        """Estimated (lat_deg, lon_deg, alt_amsl_m) as GPS would report it."""
        n, e, d = self.est_pos_ned_m()
        lat, lon = ne_to_latlon(self.origin_lat_deg, self.origin_lon_deg, n, e)
        return lat, lon, self.origin_alt_amsl_m - d

    def home_local_ned_m(self) -> tuple[float, float, float]:
        """Home in the local frame (relative to the EKF origin)."""
        n, e = latlon_to_ne(self.origin_lat_deg, self.origin_lon_deg, self.home_lat_deg, self.home_lon_deg)
        return n, e, self.origin_alt_amsl_m - self.home_alt_amsl_m

    def set_home(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> None:
        """Move home (MAV_CMD_DO_SET_HOME, and every arming); the local frame's zero stays."""
        self.home_lat_deg, self.home_lon_deg, self.home_alt_amsl_m = lat_deg, lon_deg, alt_amsl_m

    def battery_remaining_pct(self) -> float:
        """Remaining charge, percent of BATT_CAPACITY."""
        return max(0.0, 100.0 * (1.0 - self.consumed_mah / max(self.cfg.battery_capacity_mah, 1e-6)))

    def battery_voltage_v(self) -> float:
        """Pack voltage with a linear discharge curve and a small sag under load."""
        soc = self.battery_remaining_pct() / 100.0
        return self.cfg.battery_cells * (3.5 + 0.7 * soc) - 0.01 * self.current_a

    def is_flying(self) -> bool:
        """True while in the air (taking off, flying or landing)."""
        return self.phase != Phase.ON_GROUND

    def flown_mode(self) -> Mode:
        """The mode whose logic flies the vehicle now: its mode, or in DRONE_SHOW the one its stage runs
        (the fork's show mode calls mode_guided/land/rtl/loiter.run())."""
        if self.mode == Mode.DRONE_SHOW:
            return Mode(self.show.flown_mode())
        return self.mode

    # ------------------------------------------------------------------ config
    def set_config(self, cfg: VehicleConfig) -> None:
        """Replace the configuration (PARAM_SET)."""
        self.cfg = cfg
        self.ctrl.cfg = cfg
        self.ctrl.speed_xy_limit_m_s = cfg.max_speed_xy_m_s
        # WPNAV_SPEED_UP / _DN apply at once (WPNAV_SPEED_DN is read by the controller from cfg)
        self.ctrl.speed_up_limit_m_s = cfg.takeoff_speed_m_s if self.phase == Phase.TAKEOFF else cfg.max_speed_up_m_s
        self.apply_wind()

    def apply_wind(self) -> None:
        """Push the steady wind (SIM_WIND_*) plus any gust into JSBSim's atmosphere."""
        d = math.radians(self.cfg.wind_dir_deg)
        s = self.cfg.wind_speed_m_s
        g = self.faults.gust_ned_m_s
        # wind FROM direction d blows TOWARDS d + 180 deg
        self.dyn.set_wind((-s * math.cos(d) + g[0], -s * math.sin(d) + g[1], g[2]))
        if self.cfg.turbulence_severity != self._turbulence:
            self._turbulence = self.cfg.turbulence_severity
            self.dyn.set_turbulence(self.cfg.turbulence_severity, s)

    # ------------------------------------------------------------------ commands
    def set_mode(self, mode_number: int) -> tuple[bool, str]:
        """Switch flight mode; returns (accepted, reason)."""
        try:
            mode = Mode(mode_number)
        except ValueError:
            return False, f"mode {mode_number} not supported"
        if mode == self.mode:
            return True, ""  # as ArduPilot's Copter::set_mode: the same mode again changes nothing (targets kept)
        if mode == Mode.STABILIZE and self.is_flying():
            return False, "STABILIZE is not flown by this SITL"
        if mode in (Mode.RTL, Mode.LAND) and not self.is_flying():
            if self.mode == Mode.DRONE_SHOW:
                self.show.exit()
            self.mode = mode  # ArduPilot accepts it on the ground; nothing to do
            return True, ""
        self._enter_mode(mode)
        return True, ""

    def _enter_mode(self, mode: Mode) -> None:
        leaving_show = self.mode == Mode.DRONE_SHOW and mode != Mode.DRONE_SHOW
        self.mode = mode
        if leaving_show:
            self.show.exit()
        if mode == Mode.DRONE_SHOW:
            self.show.enter()
            return
        self.start_submode(mode)

    def start_submode(self, mode: int) -> None:
        """Set up a mode's targets (entering it, or a drone-show stage that runs it)."""
        mode = Mode(mode)
        self.holding = False
        self.landed_for_s = 0.0
        if self.phase == Phase.LANDING and mode != Mode.LAND:
            self.phase = Phase.IN_AIR  # e.g. GUIDED or LOITER taken back during a landing
        self.setpoint_stream = False
        self.climb_limit_m_s = None
        pos = self.est_pos_ned_m()
        self.ctrl.speed_xy_limit_m_s = self.cfg.max_speed_xy_m_s
        if mode == Mode.GUIDED and self.phase == Phase.TAKEOFF and not self.spooling():
            self.phase = Phase.IN_AIR  # GUIDED taken over from a takeoff (a drone-show performance)
        if mode in (Mode.LOITER, Mode.GUIDED, Mode.BRAKE):
            # BRAKE (MAVSDK's "hold" on ArduPilot) stops and holds, as LOITER does without sticks
            self.target = Target(pos_ned_m=pos, yaw_rad=self.dyn.state.yaw_rad)
        elif mode == Mode.LAND:
            self.target = Target(pos_ned_m=pos)
            if self.is_flying():
                self.phase = Phase.LANDING
        elif mode == Mode.RTL:
            self.rtl_stage = 0
            self.target = Target(pos_ned_m=(pos[0], pos[1], min(pos[2], -self.cfg.rtl_alt_m)))

    def arm(self, force: bool) -> tuple[bool, str]:
        """Arm after the pre-arm checks (skipped when forced); returns (accepted, reason)."""
        if self.armed:
            return True, ""
        if not force:
            reason = self.prearm_failure()
            if reason:
                return False, reason
        self.armed = True
        self.set_home(*self.est_latlon_alt())  # ArduPilot re-sets home at every arming
        self.armed_on_ground_s = 0.0
        self.ctrl.reset()
        self.events.say(6, "Arming motors")
        return True, ""

    def prearm_failure(self) -> str:
        """The first failing pre-arm check as ArduPilot words it, or '' when all pass."""
        if not self.cfg.arming_check:
            return ""
        s = self.dyn.state
        if self.crashed:
            return "PreArm: Vehicle crashed"
        if self.mode not in ARMABLE_MODES:
            return f"PreArm: Mode {self.mode.name} not armable"
        if max(abs(s.roll_rad), abs(s.pitch_rad)) > math.radians(25):
            return "PreArm: Leaning"
        if self.cfg.battery_capacity_mah - self.consumed_mah <= self.cfg.battery_low_mah:
            return "PreArm: Battery below minimum"
        if self.cfg.fence_enable and self._fence_breach(self.est_pos_ned_m()):
            return "PreArm: Vehicle outside fence"
        return ""

    def disarm(self, force: bool) -> tuple[bool, str]:
        """Disarm; refused in the air unless forced."""
        if self.is_flying() and not force:
            return False, "Disarm: vehicle is flying"
        self._disarm("Disarming motors")
        return True, ""

    def _disarm(self, text: str) -> None:
        if self.armed:
            self.events.say(6, text)
        self.armed = False
        self.phase = Phase.ON_GROUND
        self.holding = False
        self.setpoint_stream = False

    def takeoff(self, alt_m: float) -> tuple[bool, str]:
        """MAV_CMD_NAV_TAKEOFF: climb to ``alt_m`` above home; GUIDED, armed and still on the ground only
        (in DRONE_SHOW: the show's test takeoff to SHOW_TAKEOFF_ALT, then loiter)."""
        if self.mode == Mode.DRONE_SHOW:
            return self.show.user_takeoff()
        if self.mode != Mode.GUIDED:
            return False, "Takeoff: mode is not GUIDED"
        if not self.armed:
            return False, "Takeoff: not armed"
        if self.is_flying() and not self.spooling():
            return False, "Takeoff: already flying"
        if not math.isfinite(alt_m) or alt_m <= 0.0:
            return False, "Takeoff: bad altitude"
        self.takeoff_alt_m = min(alt_m, self.cfg.fence_alt_max_m) if self.cfg.fence_enable else alt_m
        if self.spooling():
            # ArduPilot (Mode::do_user_takeoff) refuses only once land_complete clears, i.e. once it
            # has left the ground: a repeat (a GCS retry after a lost ACK) during the spool-up is
            # accepted and restarts nothing but the target altitude
            return True, ""
        self.start_takeoff(self.takeoff_alt_m)
        return True, ""

    def start_takeoff(self, alt_m: float, spool_s: float | None = None) -> None:
        """Begin a takeoff to ``alt_m`` above the local frame's zero: spool-up (``spool_s``, default
        takeoff_spool_s), then the climb."""
        self.takeoff_alt_m = alt_m
        self._spool_s = self.cfg.takeoff_spool_s if spool_s is None else spool_s
        pos = self.est_pos_ned_m()
        # spool-up first: the target stays on the ground for takeoff_spool_s (ArduPilot: motors spool
        # up, then the throttle ramps until it leaves the ground, about 3 s after the ACK)
        self.target = Target(pos_ned_m=(pos[0], pos[1], pos[2]), yaw_rad=self.dyn.state.yaw_rad)
        self.takeoff_start_s = self.time_s
        self.phase = Phase.TAKEOFF
        self.ctrl.reset()

    def land(self) -> tuple[bool, str]:
        """MAV_CMD_NAV_LAND: switch to LAND."""
        return self.set_mode(Mode.LAND)

    def set_guided_target(self, target: Target, stream: bool = True) -> bool:
        """A GUIDED setpoint (local NED, home-relative); False when not accepted (not flying GUIDED).

        ``stream`` setpoints (SET_POSITION_TARGET_*) arm the setpoint-loss failsafe; a one-off
        go-to (DO_REPOSITION) does not.
        """
        if self.mode != Mode.GUIDED or not self.armed or self.phase in (Phase.ON_GROUND, Phase.LANDING):
            return False
        if self.spooling():
            return False  # still on the ground: the takeoff is not over before it has left
        self.target = target
        if self.phase == Phase.TAKEOFF:
            self.climb_limit_m_s = None  # ArduPilot: pva_control_start sets WPNAV_SPEED_UP again
        self.phase = Phase.IN_AIR  # a setpoint during takeoff ends the takeoff, as in ArduPilot
        self.ctrl.speed_up_limit_m_s = self.climb_limit_m_s or self.cfg.max_speed_up_m_s
        self.last_setpoint_s = self.time_s
        self.setpoint_stream = stream
        if self.holding:
            self.holding = False
            self.events.say(6, "Guided: setpoints resumed")
        return True

    def spooling(self) -> bool:
        """Taking off but still spooling up on the ground."""
        return self.phase == Phase.TAKEOFF and self.time_s - self.takeoff_start_s < self._spool_s

    def set_led(self, rgb: tuple[int, int, int]) -> bool:
        """LED_CONTROL with custom_len 3: solid colour (only with NTF_LED_OVERRIDE)."""
        if not self.cfg.led_override:
            return False
        self.led_rgb = rgb
        return True

    def set_speed(self, speed_m_s: float, speed_type: float = 1.0) -> bool:
        """MAV_CMD_DO_CHANGE_SPEED: type 0/1 the horizontal speed limit for this flight; type 2 (climb) in
        GUIDED the climb speed (its takeoff's too) until the next setpoint control starts, as ArduPilot's
        ModeGuided::set_speed_up; type 3 (descent) is refused (not modelled)."""
        if not math.isfinite(speed_m_s) or speed_m_s <= 0 or not math.isfinite(speed_type):
            return False
        if speed_type > 2.9:
            return False
        if speed_type > 1.9:
            if self.mode != Mode.GUIDED:
                return False
            self.climb_limit_m_s = speed_m_s
            self.ctrl.speed_up_limit_m_s = speed_m_s
            return True
        self.ctrl.speed_xy_limit_m_s = min(speed_m_s, self.cfg.max_speed_xy_m_s)
        return True

    # ------------------------------------------------------------------ stepping
    def step(self, dt: float) -> None:
        """Advance control, physics, battery and failsafes by one physics step."""
        self.time_s += dt
        s = self.dyn.state
        self.show.update()
        if self.mode == Mode.DRONE_SHOW:
            self.show.run(dt)
        if self.armed and self.phase != Phase.ON_GROUND:
            self._mode_logic(dt)
            pos = self.est_pos_ned_m()
            cmd = self.ctrl.update(
                self.target, pos, s.vel_ned_m_s, s.roll_rad, s.pitch_rad, s.yaw_rad, s.rates_frd_rad_s, dt
            )
        elif self.armed:
            idle = IDLE_FRACTION * self.cfg.airframe.rotor_max_thrust_n
            cmd = [idle] * 4
            self.armed_on_ground_s += dt
            if self.armed_on_ground_s > self.cfg.disarm_delay_s:
                self._disarm("Auto disarm: not taken off")
        else:
            cmd = [0.0, 0.0, 0.0, 0.0]
        self.dyn.step(cmd)
        # the slow checks run at about 10 Hz, as an autopilot's do (and it saves CPU in big fleets)
        self._slow_dt += dt
        if self._slow_dt >= SLOW_PERIOD_S - 1e-9:
            slow_dt, self._slow_dt = self._slow_dt, 0.0
            self._battery(slow_dt)
            if self.cfg.gps_noise_m > 0.0 or self._gps_noise != (0.0, 0.0, 0.0):
                self._update_gps_noise(slow_dt)
            self._crash_check(slow_dt)
            if self.armed and self.is_flying():
                self._failsafes()
            elif not self.armed and self.time_s >= self._next_prearm_text_s:
                # as ArduPilot: a failing pre-arm check is said every 30 s while disarmed
                self._next_prearm_text_s = self.time_s + PREARM_REPEAT_S
                reason = self.prearm_failure()
                if reason:
                    self.events.say(4, reason)

    def _mode_logic(self, dt: float) -> None:
        cfg = self.cfg
        mode = self.flown_mode()
        pos = self.est_pos_ned_m()
        vz = self.dyn.state.vel_ned_m_s[2]
        if self.phase == Phase.TAKEOFF:
            # GUIDED's takeoff climbs at PILOT_SPEED_UP; the drone show's auto-takeoff at WPNAV_SPEED_UP
            show = self.mode == Mode.DRONE_SHOW
            self.ctrl.speed_up_limit_m_s = cfg.max_speed_up_m_s if show else (self.climb_limit_m_s or cfg.takeoff_speed_m_s)
            tp0 = self.target.pos_ned_m
            if not self.spooling() and tp0 is not None and tp0[2] > -self.takeoff_alt_m:
                self.target.pos_ned_m = (tp0[0], tp0[1], -self.takeoff_alt_m)
            if pos[2] <= -0.95 * self.takeoff_alt_m:
                self.phase = Phase.IN_AIR
                self.ctrl.speed_up_limit_m_s = cfg.max_speed_up_m_s
                self.events.say(6, "Takeoff complete")
        tp = self.target.pos_ned_m
        if mode == Mode.GUIDED and tp is not None and self.phase == Phase.IN_AIR and not self.holding:
            # between setpoints the position target moves on with its velocity (ArduPilot's pos-vel
            # guided mode), so a 10-20 Hz stream does not make a staircase
            tv = self.target.vel_ned_m_s
            if tv != (0.0, 0.0, 0.0):
                self.target.pos_ned_m = (tp[0] + tv[0] * dt, tp[1] + tv[1] * dt, tp[2] + tv[2] * dt)
        if mode == Mode.GUIDED and self.setpoint_stream and not self.holding:
            if self.time_s - self.last_setpoint_s > cfg.guided_hold_timeout_s:
                self.holding = True
                # as ArduPilot: velocity and acceleration zeroed, the last position target held
                self.target = Target(pos_ned_m=self.target.pos_ned_m or pos, yaw_rad=self.target.yaw_rad)
                self.events.say(4, "Guided: setpoints lost, holding")
        if mode == Mode.GUIDED and self.holding and cfg.guided_land_timeout_s > 0:
            if self.time_s - self.last_setpoint_s > cfg.guided_land_timeout_s:
                self.events.say(2, "Failsafe: setpoints lost, landing")
                self._enter_mode(Mode.LAND)
        if mode == Mode.RTL:
            self._rtl_logic(pos)
        if mode == Mode.LAND or (mode == Mode.RTL and self.rtl_stage == 2):
            self.phase = Phase.LANDING
            speed = cfg.max_speed_down_m_s if -pos[2] > cfg.land_slow_alt_m else cfg.land_speed_m_s
            xy = self.target.pos_ned_m or pos
            # hold x/y, descend at `speed` (z error kept at zero: pure velocity control on z)
            self.target = Target(pos_ned_m=(xy[0], xy[1], pos[2]), vel_ned_m_s=(0.0, 0.0, speed))
            # landed (as ArduPilot's land detector): low, not moving although the controller asks to
            # descend, so its thrust has wound down below 80 % of the weight, for a second
            weight_n = cfg.airframe.mass_kg * self.dyn.gravity_m_s2
            if -pos[2] < 2.0 and abs(vz) < 0.3 and self.ctrl.thrust_n < 0.8 * weight_n:
                self.landed_for_s += dt
            else:
                self.landed_for_s = 0.0
            if self.landed_for_s > 1.0:
                self.landed_for_s = 0.0
                self.events.say(6, "Landed")
                self._disarm("Disarming motors")

    def _rtl_logic(self, pos: tuple[float, float, float]) -> None:
        # stage 0: climb to RTL_ALT (or stay higher); 1: fly home; 2: land (in _mode_logic)
        if self.rtl_stage == 0 and self.target.pos_ned_m is not None:
            tz = self.target.pos_ned_m[2]
            if abs(pos[2] - tz) < 0.5:
                self.rtl_stage = 1
                self.target = Target(pos_ned_m=(0.0, 0.0, tz))
        if self.rtl_stage == 1 and math.hypot(pos[0], pos[1]) < 0.5:
            self.rtl_stage = 2
            self.target = Target(pos_ned_m=(0.0, 0.0, pos[2]))

    def _update_gps_noise(self, dt: float) -> None:
        # first-order Gauss-Markov (2 s correlation), 1 sigma = SIM_GPS_NOISE horizontally, half vertically
        sigma = self.cfg.gps_noise_m
        a = math.exp(-dt / 2.0)
        k = sigma * math.sqrt(1.0 - a * a)
        g = self._rng.gauss
        n = self._gps_noise
        self._gps_noise = (a * n[0] + k * g(0.0, 1.0), a * n[1] + k * g(0.0, 1.0), a * n[2] + 0.5 * k * g(0.0, 1.0))

    def _battery(self, dt: float) -> None:
        # ideal rotor power T^1.5 / sqrt(2 rho A), 9.5" props; figure of merit x motor efficiency 0.48
        t0, t1, t2, t3 = self.dyn.rotor_thrust_n
        p_w = (t0 * math.sqrt(t0) + t1 * math.sqrt(t1) + t2 * math.sqrt(t2) + t3 * math.sqrt(t3)) / 0.332 / 0.48
        self.current_a = 0.3 + p_w / max(self.battery_voltage_v(), 1.0)
        self.consumed_mah += self.current_a * dt / 3.6

    def _fence_breach(self, pos: tuple[float, float, float]) -> str:
        if math.hypot(pos[0], pos[1]) > self.cfg.fence_radius_m:
            return "radius"
        if -pos[2] > self.cfg.fence_alt_max_m:
            return "altitude"
        return ""

    def _failsafes(self) -> None:
        cfg = self.cfg
        if cfg.fence_enable and not self.fence_breached and self.flown_mode() != Mode.LAND:
            breach = self._fence_breach(self.est_pos_ned_m())
            if breach:
                self.fence_breached = True
                self.events.say(2, f"Fence breach ({breach}): landing")
                self._enter_mode(Mode.LAND)
        self._gcs_failsafe()
        remaining = cfg.battery_capacity_mah - self.consumed_mah
        if (not self.battery_failsafe and cfg.battery_low_mah > 0 and remaining <= cfg.battery_low_mah
                and self.flown_mode() != Mode.LAND):
            self.battery_failsafe = True
            self.events.say(2, "Battery failsafe: landing")
            self._enter_mode(Mode.LAND)

    def _gcs_failsafe(self) -> None:
        """FS_GCS_ENABLE: a GCS heard once, then silent for FS_GCS_TIMEOUT while flying -> RTL (1) or LAND."""
        cfg = self.cfg
        silent = self.time_s - self.gcs_heard_s > cfg.gcs_timeout_s and self.gcs_heard_s > -math.inf
        if not silent:
            if self.gcs_failsafe:
                self.gcs_failsafe = False
                self.events.say(6, "GCS Failsafe Cleared")
            return
        if self.gcs_failsafe or not cfg.gcs_failsafe or not self.armed or not self.is_flying():
            return
        if self.flown_mode() in (Mode.LAND, Mode.RTL):
            return
        self.gcs_failsafe = True
        if cfg.gcs_failsafe == 1:
            self.events.say(2, "GCS Failsafe On: RTL")
            self._enter_mode(Mode.RTL)
        else:
            self.events.say(2, "GCS Failsafe On: Land")
            self._enter_mode(Mode.LAND)

    def _crash_check(self, dt: float) -> None:
        s = self.dyn.state
        tilted = max(abs(s.roll_rad), abs(s.pitch_rad)) > math.radians(60)
        self.tilt_for_s = self.tilt_for_s + dt if (tilted and self.armed) else 0.0
        hard_hit = s.agl_m < self.cfg.airframe.cg_height_m + 0.05 and s.vel_ned_m_s[2] > 4.0
        if not self.crashed and (self.tilt_for_s > 0.5 or hard_hit or not math.isfinite(s.pos_ned_m[2])):
            self.crashed = True
            self.events.say(0, "Crash: Disarming")
            self._disarm("Disarming motors")
