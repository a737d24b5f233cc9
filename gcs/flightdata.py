"""What a flight is configured with and what it records: :class:`FlightConfig`, the vehicles'
:class:`Role`, :class:`Event` and :class:`FlightRecord` (the report is built from it)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from gcs.ftp import FtpConfig
from gcs.orca import OrcaConfig
from shows.errors import SettingError
from shows.flags import bounded, one_of, validate


class Role(IntEnum):
    """What the ground station is doing with a vehicle."""

    GROUND = 0  # armed on the ground, waiting for its liftoff time
    TAKEOFF = 1  # NAV_TAKEOFF sent, climbing
    SHOW = 2  # flown by setpoints
    LAND = 3  # LAND commanded at the end of its show
    FAILSAFE = 4  # landing because of a failsafe (ours or its own)
    ABORT = 5  # operator abort: flown to its landing column, then down
    DONE = 6  # landed and disarmed
    OUT = 7  # never flew (command failed) or was left on the ground


FLYING = (Role.TAKEOFF, Role.SHOW, Role.LAND, Role.FAILSAFE, Role.ABORT)


@dataclass(frozen=True)
class OnboardConfig:
    """Onboard mode (``--mode onboard``): upload, start and monitoring."""

    countdown_s: float = bounded(20.0, ge=11, le=3600, unit="s")
    """The show starts this long (show seconds) after the vehicles are configured: the start time (GPS
    time of week) is now + this. The firmware calibrates its barometer 10 s and starts its motors 8 s
    before its takeoff, so at least 11 s."""
    auth: str = one_of("live", ("live", "rehearsal"))
    """Authorisation scope sent with the start (Skybrush: rehearsal makes the vehicles' bubble fence report only)."""
    status_hz: float = bounded(2.0, ge=0.2, le=10, unit="Hz")
    """Show status (DATA16) rate asked of every vehicle."""
    position_hz: float = bounded(2.0, ge=0.2, le=10, unit="Hz")
    """LOCAL_POSITION_NED rate asked of every vehicle once the show is uploaded (monitoring only)."""
    link_timeout_s: float = bounded(3.0, ge=0.5, le=60, unit="s")
    """A vehicle silent this long (show seconds) is lost: it flies its show unheard (an obstacle to an abort)."""
    resend_s: float = bounded(1.0, ge=0.1, le=60, unit="s")
    """The start time and authorisation are sent again this often (show seconds) to each vehicle whose
    status does not confirm them yet."""
    confirm_by_s: float = bounded(9.0, ge=0, le=600, unit="s")
    """A vehicle whose status has not confirmed the start and the authorisation this long (show seconds)
    before its takeoff is held on the ground (the firmware arms 8 s before)."""
    late_start_s: float = bounded(7.0, ge=0, le=600, unit="s")
    """A vehicle still on the ground this long after its takeoff time missed the start: held on the
    ground (the firmware gives up 5 s late) and reported."""
    load_timeout_s: float = bounded(10.0, gt=0, le=600, unit="s")
    """Wait this long (wall seconds) for every vehicle's status to say the show is loaded, with its origin."""
    landed_alt_m: float = bounded(10.0, gt=0, le=50, unit="m")
    """A disarmed vehicle whose show stage says LANDED (or EXTENDED_SYS_STATE ON_GROUND) is down if it reports
    itself below this height and still (Skybrush's SITL reports 2-5 m standing on the ground in show mode)."""
    landed_speed_m_s: float = bounded(0.5, gt=0, le=5, unit="m/s")
    """... and moving slower than this, in every axis (a vehicle falling disarmed is not down)."""
    ftp: FtpConfig = field(default_factory=FtpConfig)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class FlightConfig:
    """Every flight default (shown by ``clipswarm fly --help``)."""

    mode: str = one_of("stream", ("stream", "onboard"))
    """How the show is flown: stream (setpoints and LED colours from the ground station at rate_hz;
    stock ArduPilot) or onboard (each vehicle's .skyb uploaded by MAVLink FTP and flown by the vehicle
    itself from one start time, Skybrush's firmware; the ground station monitors and intervenes)."""

    rate_hz: float = bounded(10.0, ge=1, le=50, unit="Hz")
    """Setpoint rate per vehicle, per second of show time."""
    speedup: float = bounded(1.0, gt=0, le=100, unit="x")
    """Show seconds per wall second (a simulated fleet run faster than real time)."""
    clock: str = "wall"
    """Show clock source: 'wall' (real vehicles) or 'vehicle' (follow a simulated fleet's clock)."""
    takeoff_alt_m: float = bounded(2.5, ge=0.5, le=50, unit="m")
    """NAV_TAKEOFF altitude (Skybrush SHOW_TAKEOFF_ALT)."""
    stream_alt_m: float = bounded(0.5, ge=0.1, le=50, unit="m")
    """Setpoints take over from the takeoff once the vehicle is this high (the plan is vertical there).
    Low, because the takeoff climbs at the vehicle's own speed (ArduPilot's GUIDED takeoff: WPNAV_SPEED_UP,
    2.5 m/s), not the plan's: handed over at 1 m it had overshot the plan by ~1 m, neighbours at the same
    height, 3 m apart on the takeoff grid (closest pair 2.97 m on ArduPilot; see docs/gcs.md)."""
    landing_alt_m: float = bounded(2.5, ge=0.5, le=50, unit="m")
    """LAND is commanded when the plan crosses this altitude downwards for the last time."""
    start_lead_s: float = bounded(1.0, ge=0, le=60, unit="s")
    """The show clock starts this long before the first takeoff command."""
    takeoff_lead_s: float = bounded(2.6, ge=0, le=30, unit="s")
    """NAV_TAKEOFF goes out this long before the plan's liftoff: the vehicle's spool-up, so it is where the plan says when setpoints take over (ArduPilot 4.5.7 SITL: 2.76 s from the command to 0.3 m up, where a plan leaving at 0.2 m is ~0.15 s after its liftoff: at 3 s it left 0.4 s before the plan)."""
    takeoff_climb_match: bool = True
    """Before its NAV_TAKEOFF each vehicle is told its plan's climb speed (MAV_CMD_DO_CHANGE_SPEED, speed
    type 2: ArduPilot's GUIDED takeoff then climbs at it instead of WPNAV_SPEED_UP, 2.5 m/s; its own limits
    come back when the setpoints take over), so that it leaves the ground as its plan does and not ahead:
    plans climb at 0.8-1.4 m/s, and neighbours 3 m apart on the takeoff grid that both climb at 2.5 m/s
    lose the height difference their plans keep between them."""
    accel_ff: bool = True
    """Send the plan's acceleration with each setpoint (SET_POSITION_TARGET_LOCAL_NED acceleration
    feed-forward): ArduPilot's position controller shapes its target with jerk limits (PSC_JERK_*) and
    lags a trajectory whose acceleration it has to find itself. Off: position + velocity only."""
    drift_flag_m: float = bounded(3.0, gt=0, le=1000, unit="m")
    """Tracking error that raises a drift flag (Skybrush SHOW_MAX_XY_ERR)."""
    drift_land_m: float = bounded(10.0, gt=0, le=1000, unit="m")
    """Tracking error beyond which the vehicle is sent to land (bubble fence)."""
    link_timeout_s: float = bounded(1.5, ge=0.1, le=60, unit="s")
    """A vehicle silent this long (show seconds) is lost: an obstacle at its last position/velocity."""
    takeoff_timeout_s: float = bounded(20.0, ge=1, le=600, unit="s")
    """A vehicle still climbing this long after liftoff is sent to land."""
    landed_timeout_s: float = bounded(60.0, ge=1, le=3600, unit="s")
    """After the show ends, wait this long (show seconds) for every vehicle to land."""
    led_refresh_s: float = bounded(1.0, ge=0.05, le=60, unit="s")
    """Resend each vehicle's colour at least this often (show seconds)."""
    abort_speed_m_s: float = bounded(2.0, ge=0.1, le=20, unit="m/s")
    """Speed of the abort move to each vehicle's landing column."""
    stall_timeout_s: float = bounded(20.0, ge=1, le=3600, unit="s")
    """The show clock standing still this long (wall seconds; on the vehicle clock: no vehicle heard) ends the flight: LAND is sent, the report says so, exit 1."""
    ground_alt_m: float = bounded(0.5, gt=0, le=10, unit="m")
    """Height that separates the ground from the air: a disarmed vehicle below it counts as down, a
    written-off vehicle above it as airborne (sent to LAND), and separation is measured above it."""
    takeoff_done_frac: float = bounded(0.9, gt=0, le=1)
    """Setpoints also take over once the climb reaches this fraction of the takeoff altitude."""
    takeoff_tries: int = bounded(3, ge=1, le=10)
    """NAV_TAKEOFF attempts for a vehicle that disarmed itself on the ground before its liftoff
    (re-armed before each)."""
    climbing_alt_m: float = bounded(0.3, gt=0, le=10, unit="m")
    """A vehicle this high (or saying it is in the air) when its NAV_TAKEOFF retry is refused took the
    first one: its ACK was lost."""
    takeoff_grace_s: float = bounded(2.0, ge=0, le=60, unit="s")
    """A vehicle found disarmed on the ground this soon after its liftoff (show seconds) is not yet
    counted as down: it may still be arming."""
    heartbeat_fresh_s: float = bounded(2.0, gt=0, le=60, unit="s")
    """A vehicle counts as landed only when its last HEARTBEAT (the armed flag) is at most this much
    older than its last position (wall seconds: both are times of reception)."""
    ground_disarm_s: float = bounded(5.0, gt=0, le=600, unit="s")
    """A landed vehicle still armed this long on the ground (show seconds) is sent DISARM again."""
    failsafe_text_s: float = bounded(3.0, ge=0, le=60, unit="s")
    """A vehicle's own failsafe is reported with the STATUSTEXT it sent in the last this many wall
    seconds."""
    drift_clear_frac: float = bounded(0.5, ge=0, le=1)
    """The drift flag clears once the tracking error is below this fraction of drift_flag_m."""
    abort_column_m: float = bounded(1.0, gt=0, le=100, unit="m")
    """Abort: a vehicle starts down once it is this close (horizontally) to its landing column."""
    abort_clearance_m: float = bounded(1.0, ge=0, le=100, unit="m")
    """Abort: the move to the landing column is flown at the vehicle's own height, but at least this
    far above landing_alt_m."""
    abort_land_margin_m: float = bounded(0.3, ge=0, le=10, unit="m")
    """Abort: LAND is sent once the descent is within this height above landing_alt_m."""
    end_wait_s: float = bounded(5.0, ge=0, le=60, unit="s")
    """A flight that ends early (clock stalled, vehicles not landed in time) waits this long (wall
    seconds) for the LAND commands it sent to be acknowledged."""
    orca: OrcaConfig = field(default_factory=OrcaConfig)
    onboard: OnboardConfig = field(default_factory=OnboardConfig)

    def __post_init__(self) -> None:
        validate(self)
        if self.clock not in ("wall", "vehicle"):
            raise SettingError("clock", f"must be 'wall' or 'vehicle', got {self.clock!r}")
        if self.drift_flag_m > self.drift_land_m:
            raise SettingError("drift_flag_m,drift_land_m", f"the drift flag ({self.drift_flag_m:g} m) must not "
                               f"exceed the landing drift ({self.drift_land_m:g} m)")
        if self.stream_alt_m > self.takeoff_alt_m:
            raise SettingError("stream_alt_m,takeoff_alt_m", f"setpoints take over at {self.stream_alt_m:g} m, "
                               f"above the takeoff altitude {self.takeoff_alt_m:g} m")


@dataclass
class Event:
    """Something the report lists: failsafes, retries, aborts, command failures."""

    t_s: float
    sysid: int
    kind: str
    text: str


@dataclass
class FlightRecord:
    """Per-tick recording: t_s (T,), pos/plan (T, N, 3) show ENU (NaN: unknown), role (T, N)."""

    sysids: list[int]
    t_s: list[float] = field(default_factory=list)
    wall_s: list[float] = field(default_factory=list)
    pos_enu_m: list[np.ndarray] = field(default_factory=list)
    plan_enu_m: list[np.ndarray] = field(default_factory=list)
    role: list[np.ndarray] = field(default_factory=list)
    lost: list[np.ndarray] = field(default_factory=list)
    corrected: list[np.ndarray] = field(default_factory=list)
    #: (t_s, vehicle index, r, g, b) for every LED_CONTROL sent
    led_sent: list[tuple[float, int, int, int, int]] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    final_armed: list[bool] = field(default_factory=list)
    final_role: list[int] = field(default_factory=list)
    #: wall milliseconds spent computing each tick (telemetry in, roles, ORCA, setpoints and LEDs out)
    tick_ms: list[float] = field(default_factory=list)
    setpoints_sent: int = 0
    overruns: int = 0
    aborted: bool = False
    #: system ids of the vehicles that reported a crash (MAV_STATE_EMERGENCY)
    crashed: list[int] = field(default_factory=list)
    #: per vehicle: flew its whole show (reached its landing time in the show, not by a failsafe)
    completed: list[bool] = field(default_factory=list)
    #: the flight ended because the show clock stood still (no vehicle heard)
    stalled: bool = False
    #: colour difference (per channel) still counted as the keyframe's colour in ``led_sent`` (0: exact;
    #: onboard colours known only from the show status are RGB565)
    led_colour_tol: int = 0
