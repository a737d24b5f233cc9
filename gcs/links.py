"""MAVLink links: one pymavlink MAVLink 2 connection (ardupilotmega dialect) per vehicle over UDP.

``Link`` owns one UDP socket (``udpout:HOST:PORT``: we send first, the vehicle answers the address we
sent from), decodes every datagram into :class:`VehicleState` and, with a key, signs what it sends and
drops whatever is unsigned or wrongly signed. ``Fleet`` polls every link through one selector and
tracks commands (COMMAND_LONG) until their COMMAND_ACK, retrying on timeout; failures name the vehicle
and the command. Nothing here blocks except :meth:`Fleet.wait`, :meth:`Fleet.run_commands` and
:meth:`Fleet.set_param`, each with a deadline. Signing: ``gcs/signing.py``.
"""

from __future__ import annotations

import functools
import math
import re
import selectors
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.errors import CommandError, CommandRejected, CommandSuperseded, CommandTimeout, ConfigError
from gcs.signing import SignedMAVLink, wall_timestamp
from gcs.transport import Transport, open_transport
from shows.flags import bounded, validate

#: ArduPilot Copter custom mode numbers
#: (127 = DRONE_SHOW is Skybrush's firmware: the vehicle flies its uploaded show itself)
COPTER_MODES = {"STABILIZE": 0, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9, "DRONE_SHOW": 127}
MODE_NAMES = {v: k for k, v in COPTER_MODES.items()}
#: MAV_RESULT value -> name, for error messages
RESULT_NAMES = {
    getattr(mavlink, n): n[len("MAV_RESULT_"):] for n in dir(mavlink)
    if n.startswith("MAV_RESULT_") and n != "MAV_RESULT_ENUM_END" and isinstance(getattr(mavlink, n), int)
}
CMD_NAMES = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: "ARM_DISARM",
    mavlink.MAV_CMD_DO_SET_MODE: "DO_SET_MODE",
    mavlink.MAV_CMD_NAV_TAKEOFF: "NAV_TAKEOFF",
    mavlink.MAV_CMD_DO_CHANGE_SPEED: "DO_CHANGE_SPEED",
    mavlink.MAV_CMD_NAV_LAND: "NAV_LAND",
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: "SET_MESSAGE_INTERVAL",
    mavlink.MAV_CMD_REQUEST_MESSAGE: "REQUEST_MESSAGE",
    mavlink.MAV_CMD_USER_1: "USER_1",
    mavlink.MAV_CMD_USER_2: "USER_2",
}
#: DATA16 type of the Skybrush firmware's drone show status packet (drone -> GCS)
SHOW_STATUS_TYPE = 0x5B
#: type_mask for position + velocity feed-forward (accelerations, yaw and yaw rate ignored)
MASK_POS_VEL = 0b0000_1101_1100_0000
#: type_mask for position + velocity + acceleration feed-forward (yaw and yaw rate ignored)
MASK_POS_VEL_ACC = 0b0000_1100_0000_0000


#: MAVLink's system id is one byte (255 is the ground station's): one network holds at most 250 vehicles
MAX_PER_NETWORK = 250


def network_of(index: int, network_size: int = MAX_PER_NETWORK) -> tuple[int, int]:
    """(network, MAVLink system id) of the fleet's vehicle ``index`` (from 0): vehicle k is on network
    k // ``network_size`` with system id k % ``network_size`` + 1 (Skybrush's practice: networks of at
    most 250 vehicles, system ids unique only inside a network). A fleet of up to ``network_size`` is one
    network, vehicle k with system id k + 1."""
    if not 1 <= network_size <= MAX_PER_NETWORK:
        raise ValueError(f"network size must be 1..{MAX_PER_NETWORK}, got {network_size}")
    return index // network_size, index % network_size + 1


_URL = re.compile(r"^(udpout|udpin|tcp|tcpin):([A-Za-z0-9_.\-]+):(\d{1,5})(?:\+(\d{1,5}))?$")

#: a vehicle's address: (host, port) is ``udpout:``; (kind, host, port) any of :data:`gcs.transport.KINDS`
Address = tuple


def parse_fleet(specs: str | Iterable[str]) -> list[Address]:
    """Fleet spec -> one address per vehicle, in fleet order: vehicle k (from 0) has system id k + 1 on a
    fleet of up to 250; a larger fleet is several MAVLink networks (:func:`network_of`, each vehicle on
    its own port, known to the ground station by its link and system id together).

    Each item is ``KIND:HOST:PORT`` or ``KIND:HOST:PORT+N`` (N ports from the base), KIND one of
    udpout, udpin, tcp, tcpin (as pymavlink names them); several items may be given, comma separated
    or as a list, in fleet order. ``udpout`` addresses come back as (host, port), the others as
    (kind, host, port).
    """
    items = [s for spec in ([specs] if isinstance(specs, str) else specs) for s in spec.split(",") if s.strip()]
    if not items:
        raise ConfigError("--fleet: no vehicle given (e.g. udpout:127.0.0.1:14550+30)")
    out: list[Address] = []
    for item in items:
        m = _URL.match(item.strip())
        if not m:
            raise ConfigError(f"--fleet: {item!r} is not KIND:HOST:PORT or KIND:HOST:PORT+N "
                              "(KIND udpout, udpin, tcp or tcpin)")
        kind, host, port, count = m.group(1), m.group(2), int(m.group(3)), int(m.group(4) or 1)
        if count < 1 or port < 1 or port + count - 1 > 65535:
            raise ConfigError(f"--fleet: {item!r} gives ports outside 1..65535 or no vehicle")
        out += [(host, port + k) if kind == "udpout" else (kind, host, port + k) for k in range(count)]
    seen: set[Address] = set()
    for a in out:
        key = a if len(a) == 3 else ("udpout", *a)
        if key[0] in ("udpin", "tcpin") and key in seen:
            raise ConfigError(f"--fleet: {key[0]}:{key[1]}:{key[2]} given twice (one listening port per vehicle)")
        seen.add(key)
    return out


def address_parts(address: Address) -> tuple[str, str, int]:
    """(kind, host, port) of an address."""
    if len(address) == 2:
        return "udpout", str(address[0]), int(address[1])
    kind, host, port = address
    return str(kind), str(host), int(port)


class LandedState(IntEnum):
    """MAV_LANDED_STATE, as EXTENDED_SYS_STATE reports it."""

    UNDEFINED = mavlink.MAV_LANDED_STATE_UNDEFINED
    ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND
    IN_AIR = mavlink.MAV_LANDED_STATE_IN_AIR
    TAKEOFF = mavlink.MAV_LANDED_STATE_TAKEOFF
    LANDING = mavlink.MAV_LANDED_STATE_LANDING

    @classmethod
    def of(cls, value: int) -> LandedState:
        """The state a report names (a value outside the enum reads as UNDEFINED)."""
        try:
            return cls(value)
        except ValueError:
            return cls.UNDEFINED

    @property
    def airborne(self) -> bool:
        """The vehicle says it is off the ground (in the air or taking off)."""
        return self in (LandedState.IN_AIR, LandedState.TAKEOFF)

    @property
    def maybe_down(self) -> bool:
        """The vehicle says it is on the ground, or does not say (a vehicle without the message)."""
        return self in (LandedState.UNDEFINED, LandedState.ON_GROUND)


@dataclass
class VehicleState:
    """What telemetry says about one vehicle; wall times are ``time.monotonic()`` seconds."""

    sysid: int
    heard_wall_s: float = -math.inf
    heartbeat_wall_s: float = -math.inf
    armed: bool = False
    custom_mode: int = -1
    system_status: int = 0
    pos_ned_m: tuple[float, float, float] | None = None
    vel_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pos_wall_s: float = -math.inf
    #: the vehicle's own clock (time_boot_ms of LOCAL_POSITION_NED), seconds
    boot_time_s: float | None = None
    home_lat_lon_deg: tuple[float, float] | None = None
    home_alt_amsl_m: float | None = None
    #: SYS_STATUS battery_remaining, percent (None: not reported)
    battery_pct: float | None = None
    battery_v: float | None = None
    #: SYS_STATUS pre-arm check bit (None: not reported)
    prearm_ok: bool | None = None
    #: what EXTENDED_SYS_STATE last said (UNDEFINED until it is heard)
    landed_state: LandedState = LandedState.UNDEFINED
    gps_fix: int = 0
    statustexts: deque = field(default_factory=lambda: deque(maxlen=20))
    #: frames dropped: other system id, bad signature, bad CRC
    dropped: int = 0
    #: parameters the vehicle reported (PARAM_VALUE), by name
    params: dict[str, float] = field(default_factory=dict)
    #: when each parameter was last reported (wall)
    param_wall_s: dict[str, float] = field(default_factory=dict)
    #: the EKF origin (GPS_GLOBAL_ORIGIN): where the local NED frame has its zero (None: not reported)
    origin_lat_lon_deg: tuple[float, float] | None = None
    origin_alt_amsl_m: float | None = None
    #: signed frames heard while this link has no key (the vehicle signs: it ignores us)
    signed_heard: int = 0
    #: frames dropped for a missing or wrong signature (this link has a key)
    bad_signature: int = 0
    #: arrival wall times of the latest messages of each type (stream rate checks)
    arrivals: dict[str, deque] = field(default_factory=dict)
    #: the latest Skybrush show status (DATA16 type 0x5B) payload, and when it came (wall)
    show_status: bytes | None = None
    show_status_wall_s: float = -math.inf
    #: SYSTEM_TIME: the vehicle's UTC (unix seconds) at its boot clock ``system_time_boot_s``
    system_time_unix_s: float | None = None
    system_time_boot_s: float | None = None
    #: the light as the vehicle reports it (DEBUG_VECT "rgb", Skybrush's MAVLink LED): (boot s, (r, g, b))
    led_reports: deque = field(default_factory=lambda: deque(maxlen=256))

    @property
    def mode_name(self) -> str:
        """Copter mode name (or the number)."""
        return MODE_NAMES.get(self.custom_mode, str(self.custom_mode))

    def last_text(self, since_wall_s: float = -math.inf, prefix: str = "", skip_prefix: str = "") -> str:
        """The latest STATUSTEXT heard after ``since_wall_s`` ('' if none); when given, only one that
        starts with ``prefix``, and none that starts with ``skip_prefix``."""
        for wall, _sev, text in reversed(self.statustexts):
            if wall >= since_wall_s and text.startswith(prefix) and not (skip_prefix and text.startswith(skip_prefix)):
                return text
        return ""


class Link:
    """The MAVLink 2 link to one vehicle over one :mod:`gcs.transport`.

    ``sysid`` is the ground station's number of the vehicle, unique in the fleet (its position in the
    fleet + 1: commands, events and reports name it); ``mav_sysid`` the MAVLink system id it has on its
    network ``network`` (what goes on the wire and what its frames must carry). On a fleet of one network
    the two are the same; with several (:func:`network_of`) vehicle 251 is network 1's system id 1.
    """

    def __init__(self, sysid: int, host: str, port: int, signing_key: bytes | None = None,
                 source_system: int = 255, source_component: int = mavlink.MAV_COMP_ID_MISSIONPLANNER,
                 kind: str = "udpout", network: int = 0, mav_sysid: int | None = None) -> None:
        self.sysid = sysid
        self.network = network
        self.mav_sysid = sysid if mav_sysid is None else mav_sysid
        if not 1 <= self.mav_sysid <= 255:
            raise ValueError(f"MAVLink system id {self.mav_sysid} outside 1..255 (vehicle {sysid})")
        self.address = (host, port)
        self.state = VehicleState(sysid)
        self.transport: Transport = open_transport(kind, host, port)
        self.keyed = signing_key is not None
        self.mav = SignedMAVLink(self, srcSystem=source_system, srcComponent=source_component)
        self.mav.robust_parsing = True
        self.sent = 0
        if signing_key is not None:
            s = self.mav.signing
            s.secret_key = bytes(signing_key)
            s.sign_outgoing = True
            s.link_id = 1
            s.timestamp = wall_timestamp()
            s.allow_unsigned_callback = lambda _mav, _msg_id: False
        self.on_ack: Callable[[Link, Any], None] | None = None
        #: FILE_TRANSFER_PROTOCOL replies go here (gcs.ftp.FtpClient installs itself)
        self.on_ftp: Callable[[Link, Any], None] | None = None

    @property
    def name(self) -> str:
        """How a person is told which vehicle: 'sysid 7' on one network, 'vehicle 257 (network 1 sysid 7)'
        on several."""
        if self.network == 0 and self.mav_sysid == self.sysid:
            return f"sysid {self.sysid}"
        return f"vehicle {self.sysid} (network {self.network} sysid {self.mav_sysid})"

    @property
    def sock(self) -> Any:
        """The transport's current socket (None while a TCP link is down)."""
        return self.transport.sock

    # pymavlink calls write() with every packed frame
    def write(self, buf: bytes) -> None:
        """Send one packed frame (errors such as 'connection refused' are left to the link timeout)."""
        if self.transport.send(buf):
            self.sent += 1

    def fileno(self) -> int:
        """The socket's descriptor (-1 while there is none)."""
        return self.transport.fileno()

    def close(self) -> None:
        """Close the socket."""
        self.transport.close()

    def receive(self, now_wall_s: float) -> int:
        """Read and decode everything waiting; returns the number of messages taken."""
        n = 0
        mav = self.mav
        for data in self.transport.recv():
            if self.transport.datagrams:
                mav.buf = bytearray()  # a datagram is a unit: a truncated frame must not eat the next one
                mav.buf_index = 0
                mav.expected_length = mavlink.HEADER_LEN_V1 + 2
            try:
                msgs = mav.parse_buffer(data) or []
            except mavlink.MAVError:
                self.state.dropped += 1
                continue
            for msg in msgs:
                if msg.get_msgId() == mavlink.MAVLINK_MSG_ID_BAD_DATA:
                    self.state.dropped += 1
                    if "signature" in str(getattr(msg, "reason", "")).lower():
                        self.state.bad_signature += 1
                    continue
                if msg.get_srcSystem() != self.mav_sysid:
                    self.state.dropped += 1
                    continue
                if not self.keyed and msg.get_signed():
                    self.state.signed_heard += 1
                self._update(msg, now_wall_s)
                n += 1
        return n

    def _update(self, msg: Any, now: float) -> None:
        st = self.state
        st.heard_wall_s = now
        kind = msg.get_type()
        times = st.arrivals.get(kind)
        if times is None:
            times = st.arrivals[kind] = deque(maxlen=64)
        times.append(now)
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS or msg.get_srcComponent() != mavlink.MAV_COMP_ID_AUTOPILOT1:
                return
            st.heartbeat_wall_s = now
            st.armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            st.custom_mode = int(msg.custom_mode)
            st.system_status = int(msg.system_status)
        elif kind == "LOCAL_POSITION_NED":
            st.pos_ned_m = (float(msg.x), float(msg.y), float(msg.z))
            st.vel_ned_m_s = (float(msg.vx), float(msg.vy), float(msg.vz))
            st.pos_wall_s = now
            st.boot_time_s = msg.time_boot_ms / 1000.0
        elif kind == "SYS_STATUS":
            st.battery_pct = None if msg.battery_remaining < 0 else float(msg.battery_remaining)
            st.battery_v = None if msg.voltage_battery == 0xFFFF else msg.voltage_battery / 1000.0
            bit = mavlink.MAV_SYS_STATUS_PREARM_CHECK
            st.prearm_ok = bool(msg.onboard_control_sensors_health & bit) if msg.onboard_control_sensors_present & bit else None
        elif kind == "HOME_POSITION":
            st.home_lat_lon_deg = (msg.latitude / 1e7, msg.longitude / 1e7)
            st.home_alt_amsl_m = msg.altitude / 1000.0
        elif kind == "GPS_GLOBAL_ORIGIN":
            st.origin_lat_lon_deg = (msg.latitude / 1e7, msg.longitude / 1e7)
            st.origin_alt_amsl_m = msg.altitude / 1000.0
        elif kind == "EXTENDED_SYS_STATE":
            st.landed_state = LandedState.of(int(msg.landed_state))
        elif kind == "GPS_RAW_INT":
            st.gps_fix = int(msg.fix_type)
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("ascii", "replace")
            st.statustexts.append((now, int(msg.severity), text.rstrip("\x00")))
        elif kind == "PARAM_VALUE":
            name = msg.param_id if isinstance(msg.param_id, str) else bytes(msg.param_id).decode("ascii", "replace")
            name = name.split("\x00", 1)[0]
            st.params[name] = float(msg.param_value)
            st.param_wall_s[name] = now
        elif kind == "DATA16" and int(msg.type) == SHOW_STATUS_TYPE:
            st.show_status = bytes(msg.data[: max(0, min(16, int(msg.len)))])
            st.show_status_wall_s = now
        elif kind == "SYSTEM_TIME" and msg.time_unix_usec > 0:
            st.system_time_unix_s = msg.time_unix_usec / 1e6
            st.system_time_boot_s = msg.time_boot_ms / 1000.0
        elif kind == "DEBUG_VECT":
            name = msg.name if isinstance(msg.name, str) else bytes(msg.name).decode("ascii", "replace")
            if name.split("\x00", 1)[0] == "rgb":
                rgb = tuple(int(round(max(0.0, min(1.0, float(c))) * 255)) for c in (msg.x, msg.y, msg.z))
                # the firmware fills time_usec with AP_HAL::millis() (DroneShowLED_MAVLink): milliseconds
                st.led_reports.append((msg.time_usec / 1000.0, rgb))
        elif kind == "COMMAND_ACK" and self.on_ack is not None:
            self.on_ack(self, msg)
        elif kind == "FILE_TRANSFER_PROTOCOL" and self.on_ftp is not None:
            self.on_ftp(self, msg)

    # ------------------------------------------------------------------ sending
    def heartbeat(self) -> None:
        """GCS heartbeat (also tells the vehicle where to send its telemetry)."""
        sg = self.mav.signing
        if sg.sign_outgoing:
            # pymavlink counts up by one per frame: keep our signing clock on wall time, so that a
            # vehicle that restarts (and remembers our stream) never sees us as a replay
            sg.timestamp = max(sg.timestamp, wall_timestamp())
        self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)

    def command_long(self, command: int, params: tuple[float, ...], confirmation: int = 0) -> None:
        """COMMAND_LONG to the vehicle's autopilot (7 params)."""
        p = tuple(params) + (0.0,) * (7 - len(params))
        self.mav.command_long_send(self.mav_sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, command, confirmation, *p)

    def command_int(self, command: int, params: tuple[float, ...], x: int, y: int, z: float,
                    frame: int = mavlink.MAV_FRAME_GLOBAL) -> None:
        """COMMAND_INT to the vehicle's autopilot: params 1-4, then integer x, y and float z."""
        p = tuple(params)[:4] + (0.0,) * (4 - len(tuple(params)[:4]))
        self.mav.command_int_send(self.mav_sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, frame, command, 0, 0,
                                  *p, int(x), int(y), float(z))

    def data16(self, kind: int, payload: bytes) -> None:
        """DATA16: ``kind`` and up to 16 bytes (zero-padded; ``len`` says how many count)."""
        data = bytes(payload)
        if len(data) > 16:
            raise ValueError(f"DATA16 carries at most 16 bytes, got {len(data)}")
        self.mav.data16_send(kind, len(data), list(data + bytes(16 - len(data))))

    def param_set(self, name: str, value: float) -> None:
        """PARAM_SET (REAL32); the vehicle answers with PARAM_VALUE."""
        self.mav.param_set_send(self.mav_sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, name.encode("ascii"), float(value),
                                mavlink.MAV_PARAM_TYPE_REAL32)

    def param_read(self, name: str) -> None:
        """PARAM_REQUEST_READ by name."""
        self.mav.param_request_read_send(self.mav_sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, name.encode("ascii"), -1)

    def setpoint(self, boot_ms: int, pos_ned_m: Iterable[float], vel_ned_m_s: Iterable[float],
                 acc_ned_m_s2: Iterable[float] | None = None) -> None:
        """SET_POSITION_TARGET_LOCAL_NED: position + velocity (+ acceleration) feed-forward, local NED."""
        x, y, z = (float(v) for v in pos_ned_m)
        vx, vy, vz = (float(v) for v in vel_ned_m_s)
        ax, ay, az = (0.0, 0.0, 0.0) if acc_ned_m_s2 is None else (float(v) for v in acc_ned_m_s2)
        self.mav.set_position_target_local_ned_send(
            boot_ms & 0xFFFFFFFF, self.mav_sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, mavlink.MAV_FRAME_LOCAL_NED,
            MASK_POS_VEL if acc_ned_m_s2 is None else MASK_POS_VEL_ACC, x, y, z, vx, vy, vz, ax, ay, az, 0.0, 0.0,
        )

    def led(self, rgb: Iterable[int]) -> None:
        """LED_CONTROL custom_len 3: solid RGB (ArduPilot with NTF_LED_OVERRIDE; instance/pattern 42 as Skybrush)."""
        r, g, b = (max(0, min(255, int(c))) for c in rgb)
        self.mav.led_control_send(self.mav_sysid, mavlink.MAV_COMP_ID_AUTOPILOT1, 42, 42, 3, [r, g, b] + [0] * 21)


def command_name(command_id: int, params: tuple[float, ...]) -> str:
    """How errors name a command: 'arm', 'set mode GUIDED', 'NAV_TAKEOFF', ..."""
    if command_id == mavlink.MAV_CMD_DO_SET_MODE and len(params) > 1:
        return f"set mode {MODE_NAMES.get(int(params[1]), int(params[1]))}"
    if command_id == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and params:
        return "arm" if params[0] > 0.5 else "disarm"
    return CMD_NAMES.get(command_id, str(command_id))


@dataclass
class CommandResult:
    """How one command to one vehicle ended."""

    sysid: int
    command: str
    ok: bool
    result: int | None
    attempts: int
    error: CommandError | None = None


@dataclass
class _Pending:
    command_id: int
    name: str
    params: tuple[float, ...]
    first_wall_s: float
    sent_wall_s: float
    attempts: int
    done: Callable[[CommandResult], None] | None
    #: a COMMAND_INT's (x, y, z); None: a COMMAND_LONG
    xyz: tuple[int, int, float] | None = None


@dataclass(frozen=True)
class LinkConfig:
    """Timing of the links and commands (wall-clock seconds)."""

    ack_timeout_s: float = bounded(1.0, ge=0.01, le=60, unit="s")
    """Wait this long (wall seconds; divided by the speed-up of a sped-up fleet, down to 0.2 s) for a COMMAND_ACK before sending again."""
    retries: int = bounded(3, ge=0, le=100)
    """Sends of a command after the first before giving up."""
    heartbeat_period_s: float = bounded(1.0, ge=0.05, le=60, unit="s")
    """GCS HEARTBEAT period."""
    telemetry_hz: float = bounded(10.0, ge=0.5, le=100, unit="Hz")
    """LOCAL_POSITION_NED rate asked of every vehicle (SET_MESSAGE_INTERVAL)."""
    network_size: int = bounded(MAX_PER_NETWORK, ge=1, le=MAX_PER_NETWORK)
    """Vehicles per MAVLink network: vehicle k of the fleet (from 0) is on network k // N with system id k % N + 1 (as clipswarm sitl --network-size; one network up to N, as before)."""

    def __post_init__(self) -> None:
        validate(self)


class Fleet:
    """Every link, one selector, and the commands in flight."""

    def __init__(self, addresses: list[tuple[str, int]], signing_key: bytes | None = None,
                 config: LinkConfig | None = None) -> None:
        self.cfg = config or LinkConfig()
        self.links: list[Link] = []
        self.sel = selectors.DefaultSelector()
        self.pending: dict[tuple[int, int], _Pending] = {}
        self.finished: list[CommandResult] = []
        self._last_heartbeat = -math.inf
        try:
            for i, address in enumerate(addresses):
                kind, host, port = address_parts(address)
                network, mav_sysid = network_of(i, self.cfg.network_size)
                try:
                    link = Link(i + 1, host, port, signing_key, kind=kind, network=network, mav_sysid=mav_sysid)
                except OSError as exc:
                    raise ConfigError(f"--fleet: {kind}:{host}:{port} (vehicle {i + 1}: network {network} "
                                      f"sysid {mav_sysid}): {exc.strerror or exc}") from exc
                link.on_ack = self._on_ack
                self.links.append(link)
            self._registered: dict[int, Any] = {}
            self._register(self.links)
            #: the links whose socket can change (TCP: reconnects, a listener then a connection), checked
            #: at every poll; a UDP link keeps its socket until closed (checking 1,000 of them each poll
            #: was the largest per-vehicle cost of a monitoring tick)
            self._changing = [link for link in self.links if not link.transport.datagrams]
        except BaseException:
            self.close()
            raise

    def __len__(self) -> int:
        return len(self.links)

    def link(self, sysid: int) -> Link:
        """The link of vehicle ``sysid`` (the ground station's number: the system id on one network)."""
        return self.links[sysid - 1]

    @property
    def networks(self) -> int:
        """How many MAVLink networks the fleet spans (:func:`network_of`)."""
        return 1 + max((link.network for link in self.links), default=0)

    def _register(self, links: list[Link]) -> None:
        """Keep the selector on each of ``links``' current socket (a TCP link's changes when it reconnects)."""
        for link in links:
            sock = link.transport.selectable()
            old = self._registered.get(link.sysid)
            if sock is old:
                continue
            if old is not None:
                try:
                    self.sel.unregister(old)
                except (KeyError, ValueError, OSError):
                    pass
                del self._registered[link.sysid]
            if sock is not None:
                try:
                    self.sel.register(sock, selectors.EVENT_READ, link)
                    self._registered[link.sysid] = sock
                except (KeyError, ValueError, OSError):
                    pass

    def close(self) -> None:
        """Close every socket (idempotent)."""
        for fd in getattr(self, "_registered", {}).values():
            try:
                self.sel.unregister(fd)
            except (KeyError, ValueError, OSError):
                pass
        self._registered = {}
        for link in self.links:
            link.close()
        self.links = []
        self.sel.close()

    def __enter__(self) -> Fleet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ I/O
    def poll(self, timeout_s: float = 0.0) -> int:
        """Read whatever arrived (waiting up to ``timeout_s``), send due heartbeats, retry commands."""
        n = 0
        if self._changing:
            self._register(self._changing)
        if not self._registered:
            time.sleep(max(0.0, min(timeout_s, 0.05)))
        else:
            for key, _ in self.sel.select(max(0.0, timeout_s)):
                n += key.data.receive(time.monotonic())
        now = time.monotonic()
        if now - self._last_heartbeat >= self.cfg.heartbeat_period_s:
            self._last_heartbeat = now
            for link in self.links:
                link.heartbeat()
        self._service(now)
        return n

    def sleep_until(self, wall_s: float) -> None:
        """Keep polling until ``time.monotonic()`` reaches ``wall_s`` (a finite time)."""
        if not math.isfinite(wall_s):
            raise ValueError(f"sleep_until needs a finite time, got {wall_s!r}")
        while True:
            left = wall_s - time.monotonic()
            if left <= 0:
                self.poll(0.0)
                return
            self.poll(min(left, 0.05))

    def request_streams(self) -> None:
        """Ask every vehicle for LOCAL_POSITION_NED at the configured rate and for its home (no wait)."""
        us = 1e6 / self.cfg.telemetry_hz
        for link in self.links:
            self.send_command(link.sysid, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                              (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, us))
            self.send_command(link.sysid, mavlink.MAV_CMD_REQUEST_MESSAGE, (mavlink.MAVLINK_MSG_ID_HOME_POSITION,))

    # ------------------------------------------------------------------ commands
    def send_command(self, sysid: int, command_id: int, params: tuple[float, ...],
                     done: Callable[[CommandResult], None] | None = None,
                     xyz: tuple[int, int, float] | None = None) -> None:
        """Send a COMMAND_LONG now (a COMMAND_INT with ``xyz``: params 1-4 and integer x, y, float z);
        it is retried until acknowledged, then ``done`` (if any) is called.

        A COMMAND_ACK names only the command id, so one command of each id can be in flight per
        vehicle: a newer one supersedes an unacknowledged older one, whose ``done`` is then called at
        once with a :class:`CommandSuperseded` error (never lost).
        """
        now = time.monotonic()
        name = command_name(command_id, params)
        old = self.pending.pop((sysid, command_id), None)
        if old is not None:
            err = CommandSuperseded(sysid, old.name, name)
            self._finish(CommandResult(sysid, old.name, False, None, old.attempts, err), old)
        self.pending[(sysid, command_id)] = _Pending(command_id, name, tuple(params), now, now, 1, done, xyz)
        self._send(sysid, self.pending[(sysid, command_id)])

    def _send(self, sysid: int, p: _Pending) -> None:
        if p.xyz is None:
            self.link(sysid).command_long(p.command_id, p.params, confirmation=min(p.attempts - 1, 255))
        else:
            self.link(sysid).command_int(p.command_id, p.params, *p.xyz)

    def set_mode(self, sysid: int, mode: str, done: Callable[[CommandResult], None] | None = None) -> None:
        """MAV_CMD_DO_SET_MODE with a Copter custom mode (GUIDED, LAND, RTL, LOITER)."""
        self.send_command(sysid, mavlink.MAV_CMD_DO_SET_MODE,
                          (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, COPTER_MODES[mode]), done)

    def _on_ack(self, link: Link, msg: Any) -> None:
        p = self.pending.pop((link.sysid, int(msg.command)), None)
        if p is None:
            return
        if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
            self.pending[(link.sysid, int(msg.command))] = p  # the final ACK is still to come
            p.sent_wall_s = time.monotonic()
            return
        ok = msg.result == mavlink.MAV_RESULT_ACCEPTED
        err = None
        if not ok:
            text = link.state.last_text(p.first_wall_s - 0.05)
            err = CommandRejected(link.sysid, p.name, RESULT_NAMES.get(int(msg.result), str(msg.result)), text)
        self._finish(CommandResult(link.sysid, p.name, ok, int(msg.result), p.attempts, err), p)

    def _service(self, now: float) -> None:
        for key, p in list(self.pending.items()):
            if now - p.sent_wall_s < self.cfg.ack_timeout_s:
                continue
            if p.attempts > self.cfg.retries:
                del self.pending[key]
                err = CommandTimeout(key[0], p.name, p.attempts, self.cfg.ack_timeout_s)
                self._finish(CommandResult(key[0], p.name, False, None, p.attempts, err), p)
                continue
            p.attempts += 1
            p.sent_wall_s = now
            self._send(key[0], p)

    def _finish(self, result: CommandResult, p: _Pending) -> None:
        self.finished.append(result)
        if p.done is not None:
            p.done(result)

    def run_commands(self, requests: list[tuple]) -> list[CommandResult]:
        """Send (sysid, command_id, params) to many vehicles at once (or (sysid, command_id, params,
        xyz): a COMMAND_INT, see :meth:`send_command`); wait for every ACK or give-up.

        Returns one result per request, in request order. Requests with the same vehicle and command
        id go one after the other (a COMMAND_ACK cannot tell them apart); the wait is bounded by the
        retries of every command plus a margin, after which the rest are reported as timed out.
        """
        results: list[CommandResult | None] = [None] * len(requests)
        waiting = list(range(len(requests)))
        busy: set[tuple[int, int]] = set()
        per_try = self.cfg.ack_timeout_s * (self.cfg.retries + 1)

        def start_ready() -> None:
            for k in list(waiting):
                sysid, cmd, params, *xyz = requests[k]
                if (sysid, cmd) in busy:
                    continue
                waiting.remove(k)
                busy.add((sysid, cmd))
                self.send_command(sysid, cmd, params, done=functools.partial(finish, k, (sysid, cmd)),
                                  xyz=xyz[0] if xyz else None)

        def finish(k: int, key: tuple[int, int], r: CommandResult) -> None:
            results[k] = r
            busy.discard(key)

        waves = max((sum(1 for r in requests if r[:2] == r0[:2]) for r0 in requests), default=0)
        deadline = time.monotonic() + waves * per_try + 2.0
        start_ready()
        while any(r is None for r in results) and time.monotonic() < deadline:
            self.poll(0.02)
            start_ready()
        for k, r in enumerate(results):
            if r is None:
                sysid, cmd, params = requests[k][:3]
                name = command_name(cmd, params)
                self.pending.pop((sysid, cmd), None)
                err = CommandTimeout(sysid, name, self.cfg.retries + 1, self.cfg.ack_timeout_s)
                results[k] = CommandResult(sysid, name, False, None, self.cfg.retries + 1, err)
        return [r for r in results if r is not None]

    def set_param(self, name: str, value: float, sysids: Iterable[int] | None = None) -> list[int]:
        """PARAM_SET on every vehicle (or those of ``sysids``) until its PARAM_VALUE echoes ``value``;
        returns the sysids that did not (see :meth:`param_refusal` for why).

        A vehicle that answers with another value has refused (ArduPilot keeps the old value and says
        why): it is not asked again. One that does not answer is asked again, up to the retries; the
        whole wait is bounded by (retries + 1) x the ack timeout.
        """
        def confirmed(link: Link) -> bool:
            got = link.state.params.get(name)
            return got is not None and abs(got - value) <= 1e-3 * max(1.0, abs(value))

        links = self.links if sysids is None else [self.link(s) for s in sysids]
        for link in links:
            link.state.params.pop(name, None)  # only an answer to this PARAM_SET counts
        for _ in range(self.cfg.retries + 1):
            todo = [link for link in links if name not in link.state.params]
            if not todo:
                break
            for link in todo:
                link.param_set(name, value)
            self.wait(lambda: all(name in lk.state.params for lk in links), self.cfg.ack_timeout_s)
        if any(name in lk.state.params and not confirmed(lk) for lk in links):
            self.poll(0.05)  # the vehicle's STATUSTEXT with its reason comes right after the PARAM_VALUE
        return [link.sysid for link in links if not confirmed(link)]

    def param_refusal(self, sysid: int, name: str) -> str:
        """Why vehicle ``sysid`` did not take the last :meth:`set_param` of ``name``: its own words."""
        st = self.link(sysid).state
        got = st.params.get(name)
        if got is None:
            return f"not answered after {self.cfg.retries + 1} attempts ({self.cfg.ack_timeout_s:g} s each)"
        said = st.last_text(st.param_wall_s.get(name, -math.inf) - 1.0, prefix="Param")
        return f"refused: it keeps {got:g}" + (f" ({said})" if said else "")

    def read_param(self, name: str) -> dict[int, float]:
        """PARAM_REQUEST_READ on every vehicle; the values that came back within the retries, by sysid."""
        for _ in range(self.cfg.retries + 1):
            todo = [link for link in self.links if name not in link.state.params]
            for link in todo:
                link.param_read(name)
            if self.wait(lambda: all(name in lk.state.params for lk in self.links), self.cfg.ack_timeout_s):
                break
        return {link.sysid: link.state.params[name] for link in self.links if name in link.state.params}

    def wait(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Poll until ``predicate()`` holds or ``timeout_s`` (finite) passes; returns the predicate."""
        if not math.isfinite(timeout_s):
            raise ValueError(f"wait needs a finite timeout, got {timeout_s!r}")
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if predicate():
                return True
            self.poll(0.02)
        return bool(predicate())
