"""The Skybrush firmware's ground-side wire formats (pure: bytes in, dataclasses out).

Facts from the firmware (skybrush-io/ardupilot, branch CMCopter-4.5, libraries/AC_DroneShowManager)
and its ground station (skybrush-io/skybrush-server, ext/mavlink/packets.py, driver.py):

- GCS -> drone custom packets are DATA16 (or wider) of type 0x5C whose first data byte is the real
  type; type 1, START_CONFIG, is ``<iBi``: start time as GPS time of week in whole seconds (negative
  clears it, >= 604800 leaves it alone), the authorisation scope (0 revoked, 1 live, 2 rehearsal, 3
  lights only) and the milliseconds until the start (used by a drone synchronised on its own clock,
  SHOW_SYNC_MODE 0). skybrush-server adds a ``<H`` millisecond part of the start; the firmware
  ignores what it does not know.
- drone -> GCS show status is DATA16 of type 0x5B: ``<IHBBBBhBB`` = start time (GPS seconds of
  week, all ones when unset), light colour RGB565, flags (bit 7 show loaded, 6 start time set, 5
  origin, 4 orientation, 3 geofence, 2 authorised, 1 GPS time bad, 0 fence breached), flags2 (low
  nibble the execution stage), GPS health (fix type in bits 0-2, satellites above), flags3 (bits
  0-1 boot count, 2-3 authorisation scope, bit 7 far from its expected position), elapsed show
  seconds (int16) and two RTCM counters.
- the show origin, orientation and AMSL reference: MAV_CMD_USER_2 as COMMAND_INT, param1 0, param4
  orientation (degrees, the show's +x... heading), x latitude degE7, y longitude degE7, z AMSL in mm
  (-32768000: unset, heights relative to the takeoff point); parameters SHOW_ORIGIN_LAT/LNG
  (degE7) and SHOW_ORIENTATION as the fallback of firmware without it.
- MAV_CMD_USER_1 param1 0 reloads the show file, 1 removes it.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from enum import IntEnum

#: DATA16 type of GCS -> drone packets; the first data byte is the real type
CUSTOM_PACKET_TYPE = 0x5C
#: DATA16 type of the drone's show status packet
STATUS_PACKET_TYPE = 0x5B
START_CONFIG = 1
#: where the firmware reads its show from
SHOW_PATH = "/collmot/show.skyb"
#: MAV_CMD_USER_1 command codes
RELOAD_SHOW, REMOVE_SHOW = 0, 1
#: MAV_CMD_USER_2 param7 meaning "no AMSL reference" (heights relative to the takeoff point)
AMSL_UNSET_MM = -32768000
#: Copter custom mode number of the firmware's drone show mode
DRONE_SHOW_MODE = 127

SECONDS_PER_WEEK = 604800
#: the GPS epoch (1980-01-06 00:00:00 UTC) as a unix time
GPS_EPOCH_UNIX_S = 315964800
#: GPS - UTC in seconds (unchanged since 2017-01-01; none announced)
GPS_LEAP_S = 18

_STATUS = struct.Struct("<IHBBBBhBB")


class Authorization(IntEnum):
    """The firmware's DroneShowAuthorization."""

    REVOKED = 0
    LIVE = 1
    REHEARSAL = 2
    LIGHTS_ONLY = 3


class Stage(IntEnum):
    """The firmware's DroneShowModeStage (the status packet's low nibble of flags2)."""

    UNKNOWN = -1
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


#: stages of a vehicle that left its show on its own (a failsafe of the firmware)
OWN_FAILSAFE_STAGES = (Stage.RTL, Stage.LOITER, Stage.ERROR)


def unix_to_gps_week_s(unix_s: float) -> tuple[int, float]:
    """UTC unix seconds -> (GPS week, seconds of the week), with :data:`GPS_LEAP_S`."""
    gps = unix_s - GPS_EPOCH_UNIX_S + GPS_LEAP_S
    week = int(gps // SECONDS_PER_WEEK)
    return week, gps - week * SECONDS_PER_WEEK


def gps_week_s_to_unix(week: int, tow_s: float) -> float:
    """(GPS week, seconds of the week) -> UTC unix seconds."""
    return week * SECONDS_PER_WEEK + tow_s + GPS_EPOCH_UNIX_S - GPS_LEAP_S


def start_config(start_unix_s: float | None, auth: Authorization, now_unix_s: float,
                 keep_start: bool = False) -> bytes:
    """The DATA16 payload (type 0x5C; 12 bytes, the ``len`` skybrush-server sends) that sets the start
    time and the authorisation.

    ``start_unix_s`` None clears the start; ``keep_start`` leaves the drone's start time alone and
    sets only the authorisation. The start goes as whole GPS seconds of the week (what the firmware
    keeps, SHOW_START_TIME) plus the milliseconds until it (for a drone on its own clock) and the
    millisecond part (as skybrush-server sends; the firmware ignores it).
    """
    if keep_start:
        tow, countdown_ms, msec = 0x7FFFFFFF, 0x7FFFFFFF, 0
    elif start_unix_s is None:
        tow, countdown_ms, msec = -0x80000000, -0x80000000, 0
    else:
        whole_ms = int(round(start_unix_s * 1000.0))
        _, tow_s = unix_to_gps_week_s(whole_ms // 1000)
        tow, msec = int(round(tow_s)) % SECONDS_PER_WEEK, whole_ms % 1000
        countdown_ms = max(-SECONDS_PER_WEEK * 1000, min(SECONDS_PER_WEEK * 1000,
                                                       int(round((start_unix_s - now_unix_s) * 1000.0))))
    return bytes([START_CONFIG]) + struct.pack("<iBiH", tow, int(auth), countdown_ms, msec)


@dataclass(frozen=True)
class ShowStatus:
    """One decoded show status packet."""

    start_tow_s: int | None
    """Scheduled start, GPS seconds of the week (None: not set)."""
    rgb: tuple[int, int, int]
    """The light's colour, expanded from RGB565 (each channel 0..255)."""
    flags: int
    stage: Stage
    gps_fix: int
    satellites: int
    auth: Authorization
    elapsed_s: int
    """Whole seconds since the show start (negative before it)."""
    far_from_expected: bool

    @property
    def has_show(self) -> bool:
        """A show file is loaded (with a valid takeoff time)."""
        return bool(self.flags & 0x80)

    @property
    def has_start_time(self) -> bool:
        """A start time is scheduled."""
        return bool(self.flags & 0x40)

    @property
    def has_origin(self) -> bool:
        """The origin was set (USER_2 or SHOW_ORIGIN_*)."""
        return bool(self.flags & 0x20)

    @property
    def has_orientation(self) -> bool:
        """The orientation was set."""
        return bool(self.flags & 0x10)

    @property
    def authorised(self) -> bool:
        """Authorised to start (any scope but revoked)."""
        return bool(self.flags & 0x04)

    @property
    def gps_time_bad(self) -> bool:
        """The drone syncs on GPS time and its GPS time is not usable."""
        return bool(self.flags & 0x02)

    @property
    def fence_breached(self) -> bool:
        """A geofence is breached."""
        return bool(self.flags & 0x01)


def rgb565_to_rgb(value: int) -> tuple[int, int, int]:
    """RGB565 -> 8-bit channels (the low bits refilled from the high ones)."""
    r5, g6, b5 = (value >> 11) & 0x1F, (value >> 5) & 0x3F, value & 0x1F
    return (r5 << 3) | (r5 >> 2), (g6 << 2) | (g6 >> 4), (b5 << 3) | (b5 >> 2)


def rgb_to_rgb565(rgb: tuple[int, int, int]) -> int:
    """8-bit channels -> RGB565 (as libskybrush's sb_rgb_color_encode_rgb565: truncated)."""
    r, g, b = (max(0, min(255, int(c))) for c in rgb)
    return ((r >> 3) << 11) | ((g >> 2) << 5) | (b >> 3)


def decode_status(data: bytes) -> ShowStatus:
    """A show status packet's payload (the DATA16's first ``len`` bytes) -> :class:`ShowStatus`.

    Shorter packets are zero-padded, as the firmware relies on MAVLink 2's trailing-zero truncation.
    """
    raw = bytes(data[:16]).ljust(_STATUS.size, b"\x00")
    start, light, flags, flags2, gps, flags3, elapsed, _rtcm1, _rtcm2 = _STATUS.unpack(raw[:_STATUS.size])
    try:
        stage = Stage(flags2 & 0x0F)
    except ValueError:
        stage = Stage.UNKNOWN
    signed = start - (1 << 32) if start & 0x80000000 else start
    return ShowStatus(
        start_tow_s=None if signed < 0 else int(signed & 0xFFFFF),
        rgb=rgb565_to_rgb(light), flags=flags, stage=stage, gps_fix=gps & 0x07, satellites=gps >> 3,
        auth=Authorization((flags3 >> 2) & 0x03), elapsed_s=int(elapsed), far_from_expected=bool(flags3 & 0x80))


def origin_command(lat_deg: float, lon_deg: float, orientation_deg: float,
                   amsl_m: float | None = None) -> tuple[tuple[float, ...], tuple[int, int, float]]:
    """MAV_CMD_USER_2 (COMMAND_INT) params 1-4 and (x, y, z) that set origin, orientation and AMSL."""
    z = AMSL_UNSET_MM if amsl_m is None else int(round(amsl_m * 1000.0))
    return (0.0, 0.0, 0.0, float(orientation_deg % 360.0)), (int(round(lat_deg * 1e7)), int(round(lon_deg * 1e7)), float(z))


def origin_params(lat_deg: float, lon_deg: float, orientation_deg: float) -> list[tuple[str, float]]:
    """The parameter fallback of :func:`origin_command` (firmware without USER_2; no AMSL there)."""
    return [("SHOW_ORIGIN_LAT", float(int(round(lat_deg * 1e7)))), ("SHOW_ORIGIN_LNG", float(int(round(lon_deg * 1e7)))),
            ("SHOW_ORIENTATION", float(orientation_deg % 360.0))]
