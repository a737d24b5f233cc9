"""Skybrush's drone-show flight mode (custom mode 127) and its show manager, as the Skybrush ArduPilot fork
(CMCopter-4.5: ArduCopter/mode_drone_show.cpp, libraries/AC_DroneShowManager) runs them.

The show file is read from the vehicle's file store at ``/collmot/show.skyb`` (reloaded by MAV_CMD_USER_1);
origin, orientation and altitude reference come from MAV_CMD_USER_2 or the SHOW_ORIGIN_* parameters; the start
time (GPS time of week) and the authorisation from a DATA16 start packet or SHOW_START_TIME / SHOW_START_AUTH.
The mode waits for the start, arms 8 s before its takeoff time, takes off, follows the trajectory with the
GUIDED position controller, lights the light program, lands and disarms; it reports its state in DATA16
status packets (:meth:`DroneShow.status_payload`). Differences from the fork on purpose: docs/sitl.md.

Pure logic on a vehicle object (no sockets): the vehicle calls :meth:`update` every step (the manager's
25 Hz part runs on its own clock) and :meth:`run` every control step while in mode 127.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

from sitl.control import Target
from sitl.errors import ShowFileError
from sitl.geo import latlon_to_ne
from sitl.skyb import LightPlayer, Trajectory, parse_skyb, trajectory_stats

#: where the fork's SITL build keeps the show (``HAL_BOARD_COLLMOT_DIRECTORY "/show.skyb"``; MAVLink FTP path)
SHOW_FILE = "/collmot/show.skyb"
#: Copter mode numbers this module needs (sitl.vehicle.Mode; not imported: the vehicle imports us)
MODE_GUIDED, MODE_LOITER, MODE_RTL, MODE_LAND, MODE_DRONE_SHOW = 4, 5, 6, 9, 127
#: MAVLink commands of the fork: USER_1 reload (param1 0) / clear (param1 1) the show; USER_2 param1 0 origin
MAV_CMD_USER_1, MAV_CMD_USER_2 = 31010, 31011
#: DATA* type of GCS -> drone packets (the first payload byte is the real type) and of the status packet
DATA_TYPE_COMMAND, DATA_TYPE_STATUS = 0x5C, 0x5B
PACKET_START_CONFIG, PACKET_CRTL_TRIGGER = 1, 2
GPS_WEEK_S = 604800
GPS_WEEK_MS = GPS_WEEK_S * 1000
#: UNIX time of the GPS epoch (1980-01-06) and GPS - UTC since 2017
GPS_EPOCH_UNIX_S = 315964800
GPS_LEAP_S = 18
SMALLEST_VALID_AMSL_MM = -9999999
LARGEST_VALID_AMSL_MM = 10000000
#: MOT_SPOOL_TIME default: the fork starts the takeoff this much earlier
MOT_SPOOL_TIME_S = 0.5
#: the manager's periodic part (parameters, preflight checks, lights) runs at this rate, as the fork's
MANAGER_PERIOD_S = 0.04
#: arm this long before the takeoff time; give up this long after it
ARM_BEFORE_S, GIVE_UP_AFTER_S = 8.0, 5.0
#: MAV_RESULT
ACCEPTED, FAILED, UNSUPPORTED = 0, 4, 3

RGB = tuple[int, int, int]
_BLACK, _RED, _YELLOW, _GREEN, _GREEN_DIM = (0, 0, 0), (255, 0, 0), (255, 255, 0), (0, 255, 0), (0, 128, 0)
_ORANGE, _WHITE, _LIGHT_BLUE = (255, 128, 0), (255, 255, 255), (0, 128, 255)
_BLINK, _BLINK_TWICE, _FLASH_ONCE, _FLASH_TWICE, _FLASH_FOUR = 0xF0, 0xCC, 0x80, 0xA0, 0xAA


#: SHOW_LED0_TYPE 1: the light's colour goes out as MAVLink DEBUG_VECT "rgb" (DroneShowLEDType_MAVLink)
LED_TYPE_MAVLINK = 1


def _gamma(color: RGB, gamma: float) -> RGB:
    """DroneShowLED's gamma table: round((c / 255) ** gamma * 255); 1 (or out of range) leaves it."""
    if gamma == 1.0 or not 0 < gamma < 10:
        return color
    r, g, b = (min(max(round((c / 255) ** gamma * 255), 0), 255) for c in color)
    return (r, g, b)


class Stage(IntEnum):
    """DroneShowModeStage (the status packet's stage nibble)."""

    OFF = 0
    INIT = 1
    WAIT_FOR_START_TIME = 2
    TAKEOFF = 3
    PERFORMING = 4
    RTL = 5
    LOITER = 6
    LANDING = 7
    LANDED = 8
    ERROR = 9
    TESTING_LIGHTS = 10


class Auth(IntEnum):
    """SHOW_START_AUTH / DroneShowAuthorization."""

    REVOKED = 0
    LIVE = 1
    REHEARSAL = 2
    LIGHTS_ONLY = 3


PREFLIGHT_NOT_CONFIGURED = 1 << 0
PREFLIGHT_NOT_AT_TAKEOFF = 1 << 7


def gps_week_and_ms(unix_ms: float) -> tuple[int, int]:
    """(GPS week, GPS time of week ms) of a UNIX time in ms (leap seconds applied)."""
    g = int(math.floor(unix_ms)) - GPS_EPOCH_UNIX_S * 1000 + GPS_LEAP_S * 1000
    return g // GPS_WEEK_MS, g % GPS_WEEK_MS


def gps_to_unix_ms(week: int, tow_ms: int) -> int:
    """UNIX ms of a GPS week and time of week (ArduPilot's istate_time_to_epoch_ms)."""
    return week * GPS_WEEK_MS + tow_ms + GPS_EPOCH_UNIX_S * 1000 - GPS_LEAP_S * 1000


def rgb565(c: RGB) -> int:
    """libskybrush's sb_rgb_color_encode_rgb565."""
    return ((c[0] >> 3) & 0x1F) << 11 | ((c[1] >> 2) & 0x3F) << 5 | ((c[2] >> 3) & 0x1F)


@dataclass(frozen=True)
class CoordinateSystem:
    """The show frame on the Earth: origin (1e-7 deg), AMSL reference (mm, when valid), orientation (rad)."""

    lat_e7: int
    lng_e7: int
    amsl_mm: int
    amsl_valid: bool
    orientation_rad: float


class DroneShow:
    """The fork's AC_DroneShowManager plus ModeDroneShow's stage machine, for one vehicle."""

    def __init__(self, vehicle: Any) -> None:
        self.v = vehicle
        self.stage = Stage.OFF
        self.trajectory: Trajectory | None = None
        self.lights = LightPlayer(b"")
        self.takeoff_time_s = -1.0
        self.landing_time_s = -1.0
        self.duration_s = 0.0
        self.circular = False
        self.takeoff_pos_mm = (0.0, 0.0, 0.0)
        self.start_unix_us = 0  # GPS sync mode: start as UNIX time, us (0: none)
        self.start_internal_s = 0.0  # countdown mode: start on the vehicle's clock (0: none)
        self.cs: CoordinateSystem | None = None  # in flight (copied at takeoff)
        self.tentative: CoordinateSystem | None = None  # from the parameters
        self.preflight = 0
        self.cancel_requested = False
        self.last_rgb: RGB = _BLACK
        self.last_setpoint_ned: tuple[float, float, float] | None = None
        self.bubble_breach_s = 0.0
        self.bubble_acted = False
        #: the light signal requested by LED_CONTROL instance 42 / pattern 42
        self.signal: dict[str, Any] | None = None
        # change detection (the fork's static "last seen" values)
        self._seen_start = -1
        self._seen_auth_bool = False
        self._seen_cs: tuple | None = None
        self._seen_rate = 10
        self._mode_seen_start = 0
        self._mode_seen_auth = 0
        self.ctrl_period_s = 0.1
        self._next_manager_s = 0.0
        self._next_preflight_s = 0.0
        # mode-stage state
        self._stage_since_s = 0.0
        self._next_after_takeoff = Stage.PERFORMING
        self._motors_started = False
        self._home_set = False
        self._prevent_arming_until_s = 0.0
        self._last_command_s = -math.inf
        self._alt_locked = False
        self._armed_yaw_rad: float | None = None
        self._booted = False
        self.load()

    # ------------------------------------------------------------------ parameters and clock
    @property
    def p(self) -> Any:
        """The SHOW_* parameters (``VehicleConfig.show``)."""
        return self.v.cfg.show

    def gps_unix_ms(self) -> float:
        """The vehicle's GPS clock as UNIX ms (World: epoch + simulated time)."""
        return (self.v.gps_epoch_unix_s + self.v.time_s) * 1000.0

    def uses_gps_time(self) -> bool:
        """SHOW_SYNC_MODE 1."""
        return int(self.p.sync_mode) == 1

    def has_start_time(self) -> bool:
        """A scheduled start (GPS: SHOW_START_TIME interpreted; countdown: a countdown received)."""
        return self.start_unix_us > 0 if self.uses_gps_time() else self.start_internal_s > 0

    def elapsed_s(self) -> float:
        """Seconds since the show start (truncated to ms, as the fork); -86400 without a start time."""
        if self.uses_gps_time():
            if self.start_unix_us <= 0:
                return -86400.0
            diff_us = int(self.gps_unix_ms() * 1000.0) - self.start_unix_us
        else:
            if self.start_internal_s <= 0:
                return -86400.0
            diff_us = int((self.v.time_s - self.start_internal_s) * 1e6)
        return int(diff_us / 1000) / 1000.0

    def time_until_takeoff_s(self) -> float:
        """Seconds until the takeoff must begin."""
        return -self.elapsed_s() + self.takeoff_time_s

    def time_until_landing_s(self) -> float:
        """Seconds until the landing must begin."""
        return -self.elapsed_s() + self.landing_time_s

    def authorization(self) -> Auth:
        """SHOW_START_AUTH as the scope enum (unknown values read as revoked)."""
        try:
            return Auth(int(self.p.start_auth))
        except ValueError:
            return Auth.REVOKED

    def has_authorization(self) -> bool:
        """Any scope but revoked."""
        return int(self.p.start_auth) != 0

    def may_start_motors(self) -> bool:
        """Live authorisation only (the fork: rehearsal is 'to be added')."""
        return int(self.p.start_auth) == Auth.LIVE

    def has_origin(self) -> bool:
        """SHOW_ORIGIN_LAT and _LNG both non-zero."""
        return int(self.p.origin_lat_e7) != 0 and int(self.p.origin_lng_e7) != 0

    def has_orientation(self) -> bool:
        """SHOW_ORIENTATION >= 0."""
        return float(self.p.orientation_deg) >= 0

    def has_amsl(self) -> bool:
        """SHOW_ORIGIN_AMSL >= -9999999 mm."""
        return int(self.p.origin_amsl_mm) >= SMALLEST_VALID_AMSL_MM

    def loaded(self) -> bool:
        """A trajectory was parsed (the fork's loaded_show_data_successfully)."""
        return self.trajectory is not None

    def has_valid_takeoff_time(self) -> bool:
        """Takeoff at or after the start and a landing after it."""
        return self.takeoff_time_s >= 0 and self.landing_time_s > self.takeoff_time_s

    def _set_param(self, **changes: Any) -> None:
        import dataclasses

        self.v.set_config(dataclasses.replace(self.v.cfg, show=dataclasses.replace(self.p, **changes)))

    # ------------------------------------------------------------------ show file
    def load(self) -> bool:
        """Load ``/collmot/show.skyb`` from the vehicle's file store: True when there is no file or it holds a
        show with a valid takeoff and landing time; False for a corrupt one (the previous show is dropped)."""
        self.trajectory = None
        self.lights = LightPlayer(b"")
        self.takeoff_time_s = self.landing_time_s = -1.0
        self.duration_s = 0.0
        files = getattr(self.v, "files", None)
        data = files.read(SHOW_FILE) if files is not None else None
        if data is None:
            return True
        try:
            show = parse_skyb(data)
        except ShowFileError as exc:
            self.v.events.say(3, f"Show file: {exc}"[:50])
            return False
        if show.light_program is not None:
            self.lights = LightPlayer(show.light_program)
        if show.trajectory is None:
            return False
        self.trajectory = show.trajectory
        self._recalculate()
        return self.has_valid_takeoff_time()

    def _recalculate(self) -> None:
        traj = self.trajectory
        assert traj is not None
        self.takeoff_pos_mm = traj.position_mm(0.0)
        cfg = self.v.cfg
        alt_mm = int(float(self.p.takeoff_alt_m) * 100.0) * 10.0
        speed = cfg.max_speed_up_m_s if cfg.max_speed_up_m_s > 0 else 1.0
        accel = cfg.max_accel_z_m_s2 if cfg.max_accel_z_m_s2 > 0 else 1.0
        st = trajectory_stats(traj, alt_mm, speed * 1000.0, accel * 1000.0)
        self.duration_s = st.duration_s
        self.circular = st.start_to_end_xy_mm <= 500.0
        takeoff = max(st.takeoff_time_s - MOT_SPOOL_TIME_S, 0.0)
        if st.landing_time_s >= takeoff:
            self.takeoff_time_s, self.landing_time_s = takeoff, st.landing_time_s
        else:
            self.takeoff_time_s = self.landing_time_s = -1.0

    def reload_or_clear(self, clear: bool) -> bool:
        """MAV_CMD_USER_1: refused while armed; clear removes the file first."""
        if self.v.armed:
            return False
        if clear:
            files = getattr(self.v, "files", None)
            remove = getattr(files, "remove", None)
            if remove is not None:
                remove(SHOW_FILE)
        return self.load()

    # ------------------------------------------------------------------ GCS input
    def command(self, cmd: int, param1: float, param4: float, x: int, y: int, z: float) -> int:
        """MAV_CMD_USER_1 / USER_2 as the fork's handle_command_int_packet (x, y as COMMAND_INT's integers)."""
        if cmd == MAV_CMD_USER_1:
            if param1 == 0:
                return ACCEPTED if self.reload_or_clear(False) else FAILED
            if param1 == 1:
                return ACCEPTED if self.reload_or_clear(True) else FAILED
            return UNSUPPORTED
        if cmd == MAV_CMD_USER_2:
            if param1 == 0:
                # static_cast<int32_t>(z): NaN and out-of-range floats come out as INT32_MIN on x86
                amsl = int(z) if math.isfinite(z) and -2**31 <= z < 2**31 else -2**31
                return ACCEPTED if self.configure_origin(x, y, amsl, param4) else FAILED
            return UNSUPPORTED
        return UNSUPPORTED

    def configure_origin(self, lat_e7: int, lng_e7: int, amsl_mm: int, orientation_deg: float) -> bool:
        """Set SHOW_ORIGIN_LAT/LNG/AMSL and SHOW_ORIENTATION in one go (check_latlng, AMSL < 1e7 mm)."""
        if not (abs(lat_e7) <= 900000000 and abs(lng_e7) <= 1800000000) or amsl_mm >= LARGEST_VALID_AMSL_MM:
            return False
        if not math.isfinite(orientation_deg):
            return False
        self._set_param(origin_lat_e7=int(lat_e7), origin_lng_e7=int(lng_e7), origin_amsl_mm=int(amsl_mm),
                        orientation_deg=float(orientation_deg))
        return True

    def handle_data(self, kind: int, payload: bytes) -> bool:
        """A DATA16/32/64/96 packet: type 0x5C, first byte the real type (1 start config, 2 collective RTL)."""
        if kind != DATA_TYPE_COMMAND or len(payload) < 1:
            return False
        real, body = payload[0], payload[1:]
        if real == PACKET_START_CONFIG:
            if len(body) < 5:
                return False
            start, auth = struct.unpack_from("<iB", body, 0)
            auth = struct.unpack_from("<b", body, 4)[0]
            if start < 0:
                self._set_param(start_time_gps_s=-1)
            elif start < GPS_WEEK_S:
                self._set_param(start_time_gps_s=int(start))
            self._set_param(start_auth=int(auth))
            if len(body) >= 9 and not self.uses_gps_time():
                countdown = struct.unpack_from("<i", body, 5)[0]
                if countdown < -GPS_WEEK_MS:
                    self.clear_start_time()
                elif 0 <= countdown < GPS_WEEK_MS:
                    self.schedule_start_after(countdown)
            return True
        return False  # CRTL_TRIGGER: collective RTL is not simulated

    def clear_start_time(self, force: bool = False) -> bool:
        """Only while waiting for the start (unless forced)."""
        if not force and self.stage != Stage.WAIT_FOR_START_TIME:
            return False
        self._set_param(start_time_gps_s=-1)
        self.start_internal_s = 0.0
        self.start_unix_us = 0
        return True

    def schedule_start_after(self, delay_ms: int) -> bool:
        """Start ``delay_ms`` from now (countdown packets; only while waiting for the start)."""
        self.cancel_requested = False
        if self.stage != Stage.WAIT_FOR_START_TIME:
            return False
        if self.uses_gps_time():
            _, tow = gps_week_and_ms(self.gps_unix_ms())
            self._set_param(start_time_gps_s=((tow + delay_ms) // 1000) % GPS_WEEK_S)
        else:
            self.start_internal_s = self.v.time_s + delay_ms / 1000.0
        return True

    def handle_led_control(self, target_system: int, custom_len: int, data: bytes) -> bool:
        """LED_CONTROL instance 42 / pattern 42 (the caller checked those): the GCS's light signal."""
        if custom_len >= 8 or custom_len in (2, 4):
            return False
        now = self.v.time_s * 1000.0
        prio = 1 if target_system == 0 else 2
        old = self.signal
        if old is not None and prio < old["prio"] and old["start"] + old["duration"] >= now:
            return True
        mask = 0
        sig = {"start": now, "prio": prio, "duration": 0, "color": _WHITE, "effect": 1, "period": 0,
               "sync": target_system == 0}
        if custom_len < 2:
            mask = data[0] if custom_len == 1 else 0
            sig.update(duration=5 * 300 - 200, effect=2, period=300)
        elif custom_len in (3, 5):
            sig.update(color=(data[0], data[1], data[2]), effect=1,
                       duration=5000 if custom_len == 3 else data[3] + (data[4] << 8))
        else:
            mask = data[6] if custom_len == 7 else 0
            sig.update(color=(data[0], data[1], data[2]), duration=data[3] + (data[4] << 8), period=5000,
                       effect=min(int(data[5]), 3))
        if mask and not mask & (1 << int(self.p.group)):
            return True
        self.signal = sig if sig["duration"] > 0 else None
        return True

    # ------------------------------------------------------------------ periodic manager (25 Hz)
    def update(self) -> None:
        """The manager's periodic work: parameter changes, preflight checks (1 Hz), lights."""
        t = self.v.time_s
        if t < self._next_manager_s:
            return
        if not self._booted:
            self._booted = True
            if int(self.p.mode_boot) & 1 and self.v.mode != MODE_DRONE_SHOW:
                self.v.set_mode(MODE_DRONE_SHOW)  # SHOW_MODE_BOOT bit 0: boot in show mode
        self._next_manager_s = t + MANAGER_PERIOD_S - 1e-9
        self._check_parameters()
        if t >= self._next_preflight_s:
            self._update_preflight()
        self._update_lights()

    def _tentative_from_params(self) -> CoordinateSystem | None:
        if not self.has_origin() or not self.has_orientation():
            return None
        amsl = int(self.p.origin_amsl_mm)
        valid = self.has_amsl()
        return CoordinateSystem(int(self.p.origin_lat_e7), int(self.p.origin_lng_e7),
                                min(amsl, LARGEST_VALID_AMSL_MM) if valid else 0, valid,
                                math.radians(float(self.p.orientation_deg)))

    def _check_parameters(self) -> None:
        p = self.p
        cs_key = (int(p.origin_lat_e7), int(p.origin_lng_e7), int(p.origin_amsl_mm), float(p.orientation_deg))
        if cs_key != self._seen_cs:
            self._seen_cs = cs_key
            self.tentative = self._tentative_from_params()
        start = int(p.start_time_gps_s)
        if start != self._seen_start and self.stage in (Stage.OFF, Stage.INIT, Stage.WAIT_FOR_START_TIME,
                                                         Stage.LANDED) and self.uses_gps_time():
            self._seen_start = start
            if start >= 0:
                week, tow = gps_week_and_ms(self.gps_unix_ms())
                start_ms = start * 1000
                self.start_unix_us = gps_to_unix_ms(week if tow < start_ms else week + 1, start_ms) * 1000
            else:
                self.start_unix_us = 0
        auth = int(p.start_auth)
        if auth != int(self._seen_auth_bool):  # the fork keeps the last value in a bool
            self._seen_auth_bool = bool(auth)
            if auth != 0 and int(p.mode_boot) & 2 and not self.v.armed and self.v.mode != MODE_DRONE_SHOW:
                self.v.set_mode(MODE_DRONE_SHOW)
        rate = int(p.ctrl_rate_hz)
        if rate != self._seen_rate:
            self._seen_rate = rate
            self.ctrl_period_s = 1.0 if rate < 1 else (0.02 if rate > 50 else (1000 // rate) / 1000.0)

    def _show_to_local(self, cs: CoordinateSystem, vec_mm: tuple[float, float, float]) -> tuple[float, float, float]:
        """Show frame (mm) -> the vehicle's local NED (m, relative to its EKF origin)."""
        v = self.v
        c, s = math.cos(cs.orientation_rad), math.sin(cs.orientation_rad)
        north = (c * vec_mm[0] + s * vec_mm[1]) / 1000.0
        east = (s * vec_mm[0] - c * vec_mm[1]) / 1000.0
        on, oe = latlon_to_ne(v.origin_lat_deg, v.origin_lon_deg, cs.lat_e7 / 1e7, cs.lng_e7 / 1e7)
        alt_m = int(vec_mm[2] / 10.0) / 100.0  # the fork truncates to whole centimetres
        if cs.amsl_valid:
            down = -(alt_m + cs.amsl_mm / 1000.0 - v.origin_alt_amsl_m)
        else:
            down = -(alt_m + v.home_alt_amsl_m - v.origin_alt_amsl_m)
        return on + north, oe + east, down

    def _rotate(self, cs: CoordinateSystem, vec: tuple[float, float, float], scale: float) -> tuple[float, float, float]:
        """A show-frame vector (mm/s or mm/s^2) -> NED (m/s, m/s^2) times ``scale``."""
        c, s = math.cos(cs.orientation_rad), math.sin(cs.orientation_rad)
        return ((c * vec[0] + s * vec[1]) / 1000.0 * scale, (s * vec[0] - c * vec[1]) / 1000.0 * scale,
                -vec[2] / 1000.0 * scale)

    def _alt_above_home(self, down_m: float) -> float:
        v = self.v
        return (v.origin_alt_amsl_m - down_m) - v.home_alt_amsl_m

    def at_takeoff_position(self, threshold_m: float = 0.0) -> bool:
        """Within SHOW_TAKEOFF_ERR (or ``threshold_m``) of the trajectory's first point, horizontally."""
        if self.tentative is None:
            return False
        limit = threshold_m if threshold_m > 0 else float(self.p.takeoff_err_m)
        if limit <= 0:
            return True
        n, e, _ = self._show_to_local(self.tentative, self.takeoff_pos_mm)
        pos = self.v.est_pos_ned_m()
        return math.hypot(pos[0] - n, pos[1] - e) <= limit

    def _update_preflight(self) -> None:
        self._next_preflight_s = self.v.time_s + 1.0
        self.preflight = 0
        if self.stage != Stage.WAIT_FOR_START_TIME:
            return
        if not self.loaded() or not self.has_origin() or not self.has_orientation():
            self.preflight |= PREFLIGHT_NOT_CONFIGURED
        if self.tentative is not None and not self.at_takeoff_position():
            self.preflight |= PREFLIGHT_NOT_AT_TAKEOFF

    def prepared_to_take_off(self) -> bool:
        """No preflight failure (GPS time is always good here)."""
        return self.preflight == 0

    def at_expected_position(self) -> bool:
        """Within SHOW_MAX_XY_ERR / _Z_ERR of the last setpoint while performing (True otherwise)."""
        if self.stage != Stage.PERFORMING or self.last_setpoint_ned is None:
            return True
        sp, pos = self.last_setpoint_ned, self.v.est_pos_ned_m()
        xy_lim, z_lim = float(self.p.max_xy_err_m), float(self.p.max_z_err_m)
        if xy_lim > 0 and math.hypot(pos[0] - sp[0], pos[1] - sp[1]) > xy_lim:
            return False
        return not (z_lim > 0 and abs(pos[2] - sp[2]) > z_lim)

    # ------------------------------------------------------------------ lights
    def light_program_color(self, t_s: float) -> RGB:
        """The light program's colour ``t_s`` after the start (time 0 before the start)."""
        return self.lights.color_at(0 if t_s < 0 or t_s > 86400000 else int(t_s * 1000))

    def _lights_ts_ms(self) -> int:
        return int(self.gps_unix_ms()) & 0xFFFFFFFF

    def _update_lights(self) -> None:
        v = self.v
        color: RGB = _BLACK
        dim = True
        pattern, pulse = 0xFF, 0.0
        show_mode = v.mode == MODE_DRONE_SHOW
        stage = self.stage if show_mode else None
        flying = v.is_flying() and not v.spooling()
        sig = self.signal
        if sig is not None and v.time_s * 1000.0 - sig["start"] > sig["duration"]:
            self.signal = sig = None
        if sig is not None:
            ts = self._lights_ts_ms() if sig["sync"] else int(v.time_s * 1000.0 - sig["start"])
            k = _effect_factor(ts, sig["effect"], sig["period"])
            color = tuple(int(x * k) for x in sig["color"])  # type: ignore[assignment]
            dim = False
        elif v.battery_failsafe or v.gcs_failsafe:
            color, pattern = _RED, _BLINK
        elif flying:
            dim = False
            if v.mode == MODE_RTL or stage == Stage.RTL:
                color, pattern = _ORANGE, _BLINK
            elif v.mode == MODE_LAND or stage == Stage.LANDING:
                color = _ORANGE
            elif show_mode:
                if stage == Stage.ERROR:
                    color, pattern = _RED, _BLINK
                elif stage == Stage.LOITER:
                    color = _WHITE
                else:
                    color = self.light_program_color(self.elapsed_s()) if self.elapsed_s() >= 0 else (128, 128, 128)
            else:
                color = _WHITE
        elif v.armed:
            if v.mode == MODE_LAND or stage == Stage.LANDING:
                color, pattern = _ORANGE, _FLASH_FOUR
            elif show_mode and self.elapsed_s() >= 0:
                color, dim = self.light_program_color(self.elapsed_s()), False
            else:
                color, pattern = _GREEN, _BLINK_TWICE
        elif v.prearm_failure():
            color, pattern = _YELLOW, _FLASH_ONCE
        elif v.mode == MODE_LAND or stage == Stage.LANDED:
            color = _GREEN_DIM
        elif show_mode:
            if stage == Stage.ERROR:
                color, pattern = _RED, _BLINK
            elif self.preflight:
                color, pulse = _YELLOW, 0.5
            elif self.has_authorization():
                if self.time_until_landing_s() < 0:
                    color = _GREEN_DIM
                elif self.time_until_takeoff_s() > 10:
                    color, pulse = _GREEN_DIM, 0.5
                elif self.may_start_motors():
                    color, pattern = _GREEN, _FLASH_TWICE
                else:
                    color = self.light_program_color(self.elapsed_s()) if self.elapsed_s() >= 0 else (128, 128, 128)
            else:
                color = _LIGHT_BLUE
                pulse = 0.5 if self.has_start_time() and self.time_until_takeoff_s() >= 0 else 0.3
        else:
            color = _GREEN_DIM
        ts = self._lights_ts_ms()
        if pulse > 0:
            k = pulse * _effect_factor(ts, 3, 5000)
            color = (int(color[0] * k), int(color[1] * k), int(color[2] * k))
        elif pattern < 0xFF and not pattern & (0x80 >> ((ts % 1000) // 125)):
            color = _BLACK
        if dim:
            color = _dim(color, int(self.p.pre_lights))
        if color != self.last_rgb and int(self.p.led0_type) == LED_TYPE_MAVLINK:
            # DroneShowLED_MAVLink: each change of colour, gamma-corrected, as DEBUG_VECT "rgb" stamped
            # with the boot clock in milliseconds (in its time_usec field, as the fork sends it)
            v.rgb_out.append((int(v.time_s * 1000.0) & 0xFFFFFFFF, _gamma(color, float(self.p.led0_gamma))))
        self.last_rgb = color
        if show_mode:
            v.led_rgb = color

    # ------------------------------------------------------------------ the flight mode
    def _set_stage(self, stage: Stage) -> None:
        self.stage = stage
        self._stage_since_s = self.v.time_s
        self._alt_locked = stage == Stage.PERFORMING
        self.bubble_breach_s, self.bubble_acted = 0.0, False
        if stage == Stage.LANDED:
            self.cancel_requested = False
        self._update_preflight()

    def enter(self) -> None:
        """The vehicle switched to mode 127 (ModeDroneShow::init)."""
        self._set_stage(Stage.INIT)
        self._next_after_takeoff = Stage.PERFORMING
        self._prevent_arming_until_s = 0.0
        self._home_set = False
        self.cancel_requested = False

    def exit(self) -> None:
        """The vehicle left mode 127."""
        self._prevent_arming_until_s = 0.0
        self._home_set = False
        self._set_stage(Stage.OFF)
        self.cancel_requested = False
        self.last_setpoint_ned = None

    def flown_mode(self) -> int:
        """The Copter mode whose controller the current stage runs (the fork calls mode_guided.run() etc.)."""
        s = self.stage
        if s == Stage.LANDING:
            return MODE_LAND
        if s == Stage.RTL:
            return MODE_RTL
        if s == Stage.LOITER:
            return MODE_LOITER
        return MODE_GUIDED

    def user_takeoff(self) -> tuple[bool, str]:
        """MAV_CMD_NAV_TAKEOFF in mode 127: a test takeoff to SHOW_TAKEOFF_ALT, then loiter."""
        if self.stage != Stage.WAIT_FOR_START_TIME:
            return False, "Takeoff: not waiting for the show start"
        if self.prepared_to_take_off() and self._start_motors():
            self._takeoff_start()
        if self.stage == Stage.TAKEOFF:
            self._next_after_takeoff = Stage.LOITER
            return True, ""
        return False, "Takeoff: show not prepared"

    def stop(self) -> None:
        """Cancel the show as soon as possible (the fork's stop_if_running)."""
        self.cancel_requested = True

    def run(self, dt: float) -> None:
        """One control step of mode 127."""
        self._mode_check_changes()
        s = self.stage
        if s == Stage.INIT:
            self._init_run()
        elif s == Stage.WAIT_FOR_START_TIME:
            self._wait_run()
        elif s == Stage.TAKEOFF:
            self._takeoff_run()
        elif s == Stage.PERFORMING:
            self._performing_run(dt)
        elif s == Stage.LANDING:
            if not self.v.armed and not self.v.is_flying():
                self._set_stage(Stage.LANDED)
        elif s == Stage.RTL:
            if not self.v.armed and not self.v.is_flying():
                self._set_stage(Stage.LANDED)
        elif s == Stage.LANDED:
            self._landed_run()
        elif s == Stage.ERROR:
            self._force_disarm()
        elif s == Stage.TESTING_LIGHTS:
            self._force_disarm()
            if not self.has_authorization():
                self.enter()
            elif self.time_until_landing_s() <= 0:
                self._set_stage(Stage.LANDED)

    def _mode_check_changes(self) -> None:
        start = self.start_unix_us if self.uses_gps_time() else int(self.start_internal_s * 1e6)
        if start != self._mode_seen_start:
            self._mode_seen_start = start
            self._home_set = False
        auth = int(self.p.start_auth)
        if auth != self._mode_seen_auth:
            self._mode_seen_auth = auth
            if self.stage == Stage.WAIT_FOR_START_TIME and self.has_authorization():
                self._try_set_home()

    def _force_disarm(self) -> None:
        if self.v.armed:
            self.v.disarm(force=True)

    def _try_set_home(self) -> bool:
        v = self.v
        if v.is_flying():
            return False
        v.set_home(*v.est_latlon_alt())
        return True

    def _init_run(self) -> None:
        v = self.v
        if not v.armed or not v.is_flying():
            self._set_stage(Stage.WAIT_FOR_START_TIME)
            self._motors_started = False
            self._try_set_home()
        else:
            self._loiter_start()

    def _wait_run(self) -> None:
        v = self.v
        until = self.time_until_takeoff_s()
        since = -until
        if since > GIVE_UP_AFTER_S + 1:
            if not v.is_flying():
                self._set_stage(Stage.LANDED)
            else:
                self._loiter_start()
            return
        if until <= 10:
            if not self._home_set:
                self._home_set = self._try_set_home()
        else:
            self._home_set = False
        if self.may_start_motors():
            if until <= ARM_BEFORE_S and not self._motors_started:
                if since < GIVE_UP_AFTER_S:
                    if self.prepared_to_take_off() and self._start_motors():
                        self._motors_started = True
                else:
                    v.events.say(2, "Failed to start motors, giving up")
                    self._set_stage(Stage.ERROR)
                    return
            if until <= 0 and self._motors_started and self._home_set:
                self._takeoff_start()
        else:
            if self._motors_started:
                if v.armed:
                    v.disarm(force=True)
                self._motors_started = False
            if self.authorization() == Auth.LIGHTS_ONLY and -self.elapsed_s() <= 0:
                self._set_stage(Stage.TESTING_LIGHTS)

    def _start_motors(self) -> bool:
        v = self.v
        if v.armed:
            return True
        if self._prevent_arming_until_s > v.time_s:
            return False
        ok, reason = v.arm(force=False)
        if ok:
            self._armed_yaw_rad = v.dyn.state.yaw_rad
            return True
        self._prevent_arming_until_s = v.time_s + 1.0
        return False

    def _takeoff_start(self) -> None:
        v = self.v
        if not self.prepared_to_take_off():
            v.events.say(2, "Takeoff cancelled by show manager")
            self._set_stage(Stage.ERROR)
            return
        cs = self._tentative_from_params()
        if cs is None:
            v.events.say(2, "Takeoff cancelled by show manager")
            self._set_stage(Stage.ERROR)
            return
        self.cs = cs
        self._set_stage(Stage.TAKEOFF)
        if self._armed_yaw_rad is None:
            self._armed_yaw_rad = v.dyn.state.yaw_rad
        v.start_takeoff(-v.est_pos_ned_m()[2] + float(self.p.takeoff_alt_m), v.cfg.show_takeoff_spool_s)

    def _takeoff_run(self) -> None:
        v = self.v
        if self.cancel_requested:
            self._landing_start()
        elif not v.armed:
            v.events.say(2, "Motors disarmed during takeoff")
            self._set_stage(Stage.ERROR)
        elif self._takeoff_completed():
            nxt = self._next_after_takeoff
            self._next_after_takeoff = Stage.PERFORMING
            if nxt == Stage.LOITER:
                self._loiter_start()
            elif nxt in (Stage.LANDING, Stage.LANDED, Stage.TESTING_LIGHTS):
                self._landing_start()
            else:
                self._performing_start()

    def _takeoff_completed(self) -> bool:
        v = self.v
        alt = self._alt_above_home(v.est_pos_ned_m()[2])
        takeoff_alt = int(float(self.p.takeoff_alt_m) * 100.0) / 100.0
        if self._next_after_takeoff == Stage.PERFORMING:
            if alt < 0.7 * takeoff_alt or self.cs is None or self.trajectory is None:
                return False
            want = self._show_to_local(self.cs, self.trajectory.position_mm(self.elapsed_s()))
            return self._alt_above_home(want[2]) >= alt
        reached = v.phase != 3  # Phase.TAKEOFF over: within reach of the takeoff altitude
        return reached and v.time_s - self._stage_since_s > 10.0

    def _performing_start(self) -> None:
        self._set_stage(Stage.PERFORMING)
        self._last_command_s = -math.inf
        self.v.start_submode(MODE_GUIDED)  # GUIDED's init ends the takeoff

    def _performing_run(self, dt: float) -> None:
        v = self.v
        if v.time_s - self._last_command_s >= self.ctrl_period_s - 1e-9:
            self._last_command_s = v.time_s
            self._send_guided_command()
        if self.cancel_requested:
            self._rtl_start()
        elif not v.armed:
            v.events.say(2, "Motors disarmed during show")
            self._set_stage(Stage.ERROR)
        elif self.time_until_landing_s() <= 0:
            action = int(self.p.post_action)
            if action == 3:
                action = 2 if self.at_takeoff_position(1.0) and self.circular else 1
            if action == 2:
                self._rtl_start()
            elif action == 0:
                self._loiter_start()
            else:
                self._landing_start()
        else:
            self._bubble_fence(dt)

    def _send_guided_command(self) -> None:
        v, cs, traj = self.v, self.cs, self.trajectory
        if cs is None or traj is None:
            return
        t = self.elapsed_s()
        pos = self._show_to_local(cs, traj.position_mm(t))
        zero = (0.0, 0.0, 0.0)
        mode_flags, gain = int(self.p.ctrl_mode), float(self.p.vel_ff_gain)
        vel = self._rotate(cs, traj.velocity_mm_s(t), gain) if mode_flags & 1 and gain > 0 else zero
        acc = self._rotate(cs, traj.acceleration_mm_s2(t), 1.0) if mode_flags & 2 else zero
        if self._alt_locked:
            floor_alt = int(float(self.p.takeoff_alt_m) * 100.0) / 100.0
            if self._alt_above_home(pos[2]) < floor_alt:
                pos = (pos[0], pos[1], -(floor_alt + v.home_alt_amsl_m - v.origin_alt_amsl_m))
                vel, acc = (vel[0], vel[1], 0.0), (acc[0], acc[1], 0.0)
            else:
                self._alt_locked = False
        v.target = Target(pos_ned_m=pos, vel_ned_m_s=vel, acc_ned_m_s2=acc, yaw_rad=self._armed_yaw_rad)
        v.ctrl.speed_up_limit_m_s = v.cfg.max_speed_up_m_s
        self.last_setpoint_ned = pos

    def _bubble_fence(self, dt: float) -> None:
        p = self.p
        if not int(p.bfence_en) or self.last_setpoint_ned is None:
            return
        sp, pos = self.last_setpoint_ned, self.v.est_pos_ned_m()
        dxy, dz = float(p.bfence_dxy_m), float(p.bfence_dz_m)
        out = (dxy > 0 and math.hypot(pos[0] - sp[0], pos[1] - sp[1]) > dxy) or (dz > 0 and abs(pos[2] - sp[2]) > dz)
        self.bubble_breach_s = self.bubble_breach_s + dt if out else 0.0
        if not out:
            self.bubble_acted = False  # back inside: a new breach acts again
        if self.bubble_acted or self.bubble_breach_s <= float(p.bfence_to_s):
            return
        self.bubble_acted = True
        act = int(p.bfence_act)
        if act >= 1:
            self.v.events.say(2, "Bubble fence breached")
        if act == 3:
            self._rtl_start()
        elif act == 4:
            self._landing_start()
        elif act == 5:
            self.v.disarm(force=True)

    def _landing_start(self) -> None:
        self._set_stage(Stage.LANDING)
        self.v.start_submode(MODE_LAND)

    def _rtl_start(self) -> None:
        self._set_stage(Stage.RTL)
        self.v.start_submode(MODE_RTL)

    def _loiter_start(self) -> None:
        self._set_stage(Stage.LOITER)
        self.v.start_submode(MODE_LOITER)

    def _landed_run(self) -> None:
        self._force_disarm()
        if self.has_start_time():
            until = -self.elapsed_s()
            if 10.0 < until <= 43200.0:
                self.enter()

    # ------------------------------------------------------------------ status report
    def status_payload(self) -> bytes:
        """The 14 bytes of the fork's DATA16 status packet (type 0x5B, len 14)."""
        v = self.v
        flags = 0
        if self.loaded() and self.has_valid_takeoff_time():
            flags |= 1 << 7
        if self.has_start_time():
            flags |= 1 << 6
        if self.has_origin():
            flags |= 1 << 5
        if self.has_orientation():
            flags |= 1 << 4
        if v.cfg.fence_enable:
            flags |= 1 << 3
        if self.has_authorization():
            flags |= 1 << 2
        if v.fence_breached:
            flags |= 1 << 0
        flags2 = (self.preflight & 0xF0) | (int(self.stage) & 0x0F)
        gps_health = 3 | (12 << 3)  # 3D fix, 12 satellites (what GPS_RAW_INT says)
        flags3 = 1 | (int(self.authorization()) & 0x03) << 2  # boot count 1 (STAT_BOOTCNT of a first boot)
        if not self.at_expected_position():
            flags3 |= 1 << 7
        elapsed = self.elapsed_s()
        enc_elapsed = 32767 if elapsed > 32767 else (-32768 if elapsed <= -32768 else int(elapsed))
        return struct.pack("<iHBBBBhBB", int(self.p.start_time_gps_s), rgb565(self.last_rgb), flags, flags2,
                           gps_health, flags3, enc_elapsed, 0, 0)


def _effect_factor(ts: int, effect: int, period: int) -> float:
    """get_modulation_factor_for_light_effect: 0 off, 1 solid, 2 blinking (on a third), 3 breathing."""
    if effect == 0:
        return 0.0
    if effect == 1 or period == 0:
        return 1.0
    ts = ts % period
    if effect == 2:
        return 1.0 if ts < period / 3.0 else 0.0
    if effect == 3:
        return 0.5 * (1 + math.sin(ts / 5000.0 * 2.0 * math.pi))
    return 0.0


def _dim(c: RGB, brightness: int) -> RGB:
    """SHOW_PRE_LIGHTS dimming of the ground status lights."""
    if brightness < 4:
        shift = 8 if brightness <= 0 else (2 if brightness == 1 else (1 if brightness == 2 else 0))
        return (c[0] >> shift, c[1] >> shift, c[2] >> shift)
    k = brightness / 100.0 if brightness <= 100 else 1.0
    return (int(c[0] * k), int(c[1] * k), int(c[2] * k))


__all__ = ["Auth", "DroneShow", "SHOW_FILE", "Stage", "gps_to_unix_ms", "gps_week_and_ms", "rgb565"]
