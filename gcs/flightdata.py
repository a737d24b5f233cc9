"""What a flight is configured with and what it records: :class:`FlightConfig`, the vehicles'
:class:`Role`, :class:`Event` and :class:`FlightRecord` (the report is built from it)."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from gcs.orca import OrcaConfig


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
class FlightConfig:
    """Every flight default (shown by ``clipswarm fly --help``)."""

    rate_hz: float = 10.0
    """Setpoint rate per vehicle, per second of show time."""
    speedup: float = 1.0
    """Show seconds per wall second (a simulated fleet run faster than real time)."""
    clock: str = "wall"
    """Show clock source: 'wall' (real vehicles) or 'vehicle' (follow a simulated fleet's clock)."""
    takeoff_alt_m: float = 2.5
    """NAV_TAKEOFF altitude (Skybrush SHOW_TAKEOFF_ALT)."""
    stream_alt_m: float = 1.0
    """Setpoints take over from the takeoff once the vehicle is this high (the plan is vertical there)."""
    landing_alt_m: float = 2.5
    """LAND is commanded when the plan crosses this altitude downwards for the last time."""
    start_lead_s: float = 1.0
    """The show clock starts this long before the first liftoff."""
    drift_flag_m: float = 3.0
    """Tracking error that raises a drift flag (Skybrush SHOW_MAX_XY_ERR)."""
    drift_land_m: float = 10.0
    """Tracking error beyond which the vehicle is sent to land (bubble fence)."""
    link_timeout_s: float = 1.5
    """A vehicle silent this long (show seconds) is lost: an obstacle at its last position/velocity."""
    takeoff_timeout_s: float = 20.0
    """A vehicle still climbing this long after liftoff is sent to land."""
    landed_timeout_s: float = 60.0
    """After the show ends, wait this long (show seconds) for every vehicle to land."""
    led_refresh_s: float = 1.0
    """Resend each vehicle's colour at least this often (show seconds)."""
    abort_speed_m_s: float = 2.0
    """Speed of the abort move to each vehicle's landing column."""
    orca: OrcaConfig = field(default_factory=OrcaConfig)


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
