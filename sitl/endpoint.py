"""The MAVLink 2 endpoint of one vehicle: a UDP socket on 127.0.0.1:port, parsing, signing and telemetry.

Contract (docs/sitl.md): the vehicle listens (udpin) on ``host:port`` and answers every peer that sent
it a valid (and, with a key, correctly signed) message in the last ``PEER_TIMEOUT_S``; it sends nothing
until some client has spoken. Each UDP datagram is parsed on its own; garbage is counted, never fatal.
Or, as ArduPilot SITL's ``--serial0`` options: ``udp_client`` (udpclient:, sends to host:port from boot),
``tcp_server`` (tcp:, one GCS connects) or ``tcp_client`` (tcpclient:, connects to a GCS listening on
host:port, trying again every ``TCP_RETRY_S`` while it does not and after it closed).
"""

from __future__ import annotations

import errno
import math
import random
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.errors import SigningStateError
from sitl.handlers import Handlers
from sitl.signing import (
    PERSIST_AT_ONCE,
    SignedMAVLink,
    SigningStore,
    Stream,
    wall_timestamp,
)
from sitl.vehicle import Mode, Vehicle

#: forget a client that has been silent this long, seconds (wall clock)
PEER_TIMEOUT_S = 30.0
MAX_PEERS = 4
#: messages accepted unsigned when signing is on (ArduPilot accepts only RADIO_STATUS)
UNSIGNED_OK = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})
#: wall seconds between saves of the signing state (commands are saved before they are obeyed)
SIGNING_SAVE_PERIOD_S = 1.0

SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | mavlink.MAV_SYS_STATUS_SENSOR_GPS | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | mavlink.MAV_SYS_STATUS_AHRS | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK | mavlink.MAV_SYS_STATUS_GEOFENCE
)


@dataclass
class Counters:
    """What the endpoint received; bad + unknown + rejected are what a fuzz test expects to grow."""

    datagrams: int = 0
    messages: int = 0
    #: bytes that were not a valid MAVLink frame (bad prefix, CRC, length, leftovers)
    bad: int = 0
    #: well-formed frames of a message id this dialect does not know
    unknown: int = 0
    #: unsigned, wrongly signed or replayed frames refused while signing is on
    rejected_signature: int = 0
    #: signing state that could not be written (a command is then refused)
    store_errors: int = 0
    #: valid messages addressed to another system, or that this vehicle does not handle
    ignored: int = 0
    #: datagrams dropped by an injected link loss
    link_dropped: int = 0
    sent: int = 0
    send_errors: int = 0
    by_type: dict[str, int] = field(default_factory=dict)


#: tcp_client: seconds between connection attempts while no GCS listens (or after it went away)
TCP_RETRY_S = 1.0

#: frames are packed into datagrams of at most this many bytes (as ArduPilot does on UDP)
DATAGRAM_BYTES = 1200


class _Out:
    """File-like sink for pymavlink: collects packed frames; ``flush`` sends them to every live peer.

    Several MAVLink frames share one datagram, as ArduPilot's UDP links do; every MAVLink parser
    (pymavlink's mavutil, MAVSDK, QGroundControl) reads them as a stream.
    """

    def __init__(self, ep: Endpoint) -> None:
        self.ep = ep
        self.pending: list[bytes] = []
        self.size = 0

    def write(self, buf: bytes) -> None:
        if self.size + len(buf) > DATAGRAM_BYTES:
            self.flush()
        self.pending.append(bytes(buf))
        self.size += len(buf)
        self.ep.counters.sent += 1

    def flush(self) -> None:
        if not self.pending:
            return
        ep = self.ep
        data = b"".join(self.pending)
        self.pending.clear()
        self.size = 0
        if ep.link_down or (ep.loss_rate > 0.0 and ep._loss_rng.random() < ep.loss_rate):
            return
        if ep.tcp:
            if ep.conn is not None:
                try:
                    ep.conn.send(data)  # a full send buffer drops the frames, as a saturated serial link
                except (BlockingIOError, InterruptedError):
                    ep.counters.send_errors += 1
                except OSError:
                    ep._drop_conn()
            return
        for peer in ep.peers:
            try:
                ep.sock.sendto(data, peer)
            except OSError:
                ep.counters.send_errors += 1  # a peer that went away must not take the vehicle down


#: stream groups (ArduPilot's SR0_* parameters, by VehicleConfig field) -> their messages
GROUPS: dict[str, tuple[int, ...]] = {
    "telemetry_hz": (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT),
    "ext_stat_hz": (mavlink.MAVLINK_MSG_ID_SYS_STATUS, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT),
    "extra1_hz": (mavlink.MAVLINK_MSG_ID_ATTITUDE,),
    "extra2_hz": (mavlink.MAVLINK_MSG_ID_VFR_HUD,),
}
#: messages a GCS may ask for by SET_MESSAGE_INTERVAL besides the groups' (none is sent unasked)
STREAMABLE = (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, mavlink.MAVLINK_MSG_ID_HOME_POSITION,
              mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,
              mavlink.MAVLINK_MSG_ID_DATA16)


class Endpoint:
    """MAVLink endpoint bound to ``host:port`` for ``vehicle``; call ``poll`` and ``tick`` every step."""

    def __init__(self, vehicle: Vehicle, port: int, host: str = "127.0.0.1", signing_key: bytes | None = None,
                 signing_state_dir: str | Path | None = None, udp_client: bool = False,
                 tcp_server: bool = False, tcp_client: bool = False) -> None:
        if udp_client + tcp_server + tcp_client > 1:
            raise ValueError("an endpoint is one of udp_client, tcp_server, tcp_client (or a UDP server)")
        self.vehicle = vehicle
        self.port = port
        self.host = host
        #: tcp_server: as ArduPilot SITL's --serial0 tcp:PORT, one GCS connects (a GCS's tcp:HOST:PORT);
        #: tcp_client: as --serial0 tcpclient:HOST:PORT, we connect to a GCS listening there (its tcpin:)
        self.tcp = tcp_server or tcp_client
        self.tcp_client = tcp_client
        #: the TCP connection (accepted, or ours once connected), else None
        self.conn: socket.socket | None = None
        #: tcp_client: a connection attempt is in progress on ``sock``; the next attempt not before this (wall s)
        self._connecting = False
        self._next_try_s = 0.0
        #: tcp_client: connections made (the first and every reconnection)
        self.connects = 0
        if tcp_client:
            self.sock = self._new_client_socket()
        elif tcp_server:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind((host, port))
            self.sock.listen(1)
        else:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 18)
            # udp_client: as ArduPilot's --serial0 udpclient:HOST:PORT, send to HOST:PORT from the start (a GCS
            # listening there with udpin:) from a port of our own; otherwise listen on HOST:PORT
            self.sock.bind((host, 0) if udp_client else (host, port))
        self.sock.setblocking(False)
        #: a peer that is always sent to and never expires (udp_client; tcp_client while connected), else None
        self.fixed_peer: tuple[str, int] | None = (host, port) if udp_client or tcp_client else None
        self.peers: list[tuple[str, int]] = [self.fixed_peer] if self.fixed_peer and udp_client else []
        self._peer_seen: dict[tuple[str, int], float] = {}
        self.link_down = False
        #: probability of dropping each datagram in and out (packet_loss fault); deterministic per vehicle
        self.loss_rate = 0.0
        self._loss_rng = random.Random(1000 + vehicle.number)
        self.counters = Counters()
        self.out = _Out(self)
        self.mav = SignedMAVLink(self.out, srcSystem=vehicle.sysid, srcComponent=mavlink.MAV_COMP_ID_AUTOPILOT1)
        self.mav.robust_parsing = True
        #: persisted stream timestamps (None: kept in memory only, forgotten at a restart)
        self.store: SigningStore | None = None
        self.signing = signing_key is not None
        if signing_key is not None:
            try:
                self._setup_signing(bytes(signing_key), signing_state_dir)
            except BaseException:
                self.sock.close()
                raise
        self.handlers = Handlers(self)
        self._senders = self._make_senders()
        self.boot_wall_s = time.time()
        #: message id -> interval (s); <= 0 disables. As ArduPilot: HEARTBEAT always, the rest by the
        #: SR0_* stream-group rates (0 by default: sent only when a GCS asks, SET_MESSAGE_INTERVAL)
        self.intervals: dict[int, float] = {mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0}
        for msg_id in (*STREAMABLE, *(m for group in GROUPS.values() for m in group)):
            self.intervals.setdefault(msg_id, 0.0)
        for param_field, group in GROUPS.items():
            hz = float(getattr(vehicle.cfg, param_field))
            for msg_id in group:
                self.intervals[msg_id] = 1.0 / min(hz, 50.0) if hz > 0 else 0.0
        if vehicle.cfg.skybrush_streams:  # Skybrush's fork starts these at boot
            for msg_id, interval_s in ((mavlink.MAVLINK_MSG_ID_DATA16, 0.5), (mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 0.5),
                                       (mavlink.MAVLINK_MSG_ID_SYS_STATUS, 1.0), (mavlink.MAVLINK_MSG_ID_GPS_RAW_INT, 1.0)):
                self.intervals[msg_id] = interval_s
        self.default_intervals = dict(self.intervals)
        # stagger vehicles' 1 Hz messages so a fleet does not burst all at once
        phase = (vehicle.number * 0.037) % 1.0
        self._due: dict[int, float] = {k: phase * v for k, v in self.intervals.items()}
        self._next_any = 0.0

    def _setup_signing(self, key: bytes, state_dir: str | Path | None) -> None:
        s = self.mav.signing
        s.secret_key = key
        s.sign_outgoing = True
        s.link_id = 0
        s.timestamp = wall_timestamp()
        s.allow_unsigned_callback = lambda _mav, msg_id: msg_id in UNSIGNED_OK
        if state_dir is not None:
            self.store = SigningStore(state_dir, key, self.vehicle.number)
            own, table = self.store.load()  # SigningStateError (a ConfigError) for a corrupt file
            s.timestamp = max(s.timestamp, own)
            s.stream_timestamps.update(table)
            if table:  # a restart: nothing stamped before this boot is fresh (a GCS stamps wall-clock time)
                self.mav.replay_floor = wall_timestamp()
            self.mav.on_accept = self._on_signed

    def _on_signed(self, stream: Stream, timestamp: int, msg_id: int) -> bool:
        """A correctly signed, fresh frame: a command's timestamp is stored before it is obeyed."""
        assert self.store is not None
        self.store.dirty = True
        if msg_id not in PERSIST_AT_ONCE:
            return True
        table = dict(self.mav.signing.stream_timestamps)
        table[stream] = timestamp
        try:
            self.store.save(max(self.mav.signing.timestamp, timestamp), table)
        except SigningStateError:
            self.counters.store_errors += 1
            return False  # not obeyed: it could be replayed after a restart
        return True

    def save_signing_state(self, force: bool = False) -> None:
        """Write the stream table if it changed (at most once a second unless ``force``)."""
        st = self.store
        if st is None or not (st.dirty or force):
            return
        if not force and time.monotonic() - st.saved_wall_s < SIGNING_SAVE_PERIOD_S:
            return
        try:
            st.save(self.mav.signing.timestamp, dict(self.mav.signing.stream_timestamps))
        except SigningStateError:
            self.counters.store_errors += 1

    def fileno(self) -> int:
        """The socket's file descriptor (for selectors)."""
        return self.sock.fileno()

    def close(self) -> None:
        """Save the signing state and close the socket."""
        try:
            self.save_signing_state(force=self.store is not None and self.store.dirty)
        finally:
            self._drop_conn()
            self.sock.close()  # (tcp_client: the socket of a connection attempt, or the closed connection)

    def _drop_conn(self) -> None:
        if self.conn is not None:
            self.conn.close()
            self.conn = None
            self.peers.clear()
            self._peer_seen.clear()
            if self.tcp_client:  # the GCS went away: try again TCP_RETRY_S from now
                self._next_try_s = time.monotonic() + TCP_RETRY_S

    # ------------------------------------------------------------------ receive
    def poll(self) -> None:
        """Read and handle every datagram waiting on the socket (TCP: accept, then the byte stream)."""
        if self.tcp:
            self._poll_tcp()
            return
        while True:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. ICMP port unreachable reported on a UDP socket
            self.counters.datagrams += 1
            if self.link_down or (self.loss_rate > 0.0 and self._loss_rng.random() < self.loss_rate):
                self.counters.link_dropped += 1
                continue
            self._datagram(data, addr)
            self.out.flush()

    def _new_client_socket(self) -> socket.socket:
        """A fresh non-blocking TCP socket with a connection to host:port under way (tcp_client)."""
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setblocking(False)
        s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._next_try_s = time.monotonic() + TCP_RETRY_S
        code = s.connect_ex((self.host, self.port))
        self._connecting = code in (0, errno.EINPROGRESS, errno.EWOULDBLOCK)
        if not self._connecting:
            s.close()  # refused at once: the next attempt makes a new socket
        return s

    def _client_step(self) -> None:
        """tcp_client: finish a connection attempt, or start the next one once TCP_RETRY_S has passed.
        ArduPilot 4.5.7's tcpclient: connects once at boot (exits when nobody listens) and never again
        after the GCS closes; ours keeps trying, so a fleet and its GCS can start in either order."""
        if self._connecting:
            s = self.sock
            if s.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR) == 0:
                try:
                    peer, me = s.getpeername(), s.getsockname()
                except OSError:
                    if time.monotonic() < self._next_try_s:
                        return  # still connecting
                    peer = me = None
                if peer is not None and peer != me:  # (a port connected to itself is nobody)
                    self._connecting = False
                    self.conn, self._conn_addr = s, (self.host, self.port)
                    self.mav.buf, self.mav.buf_index = bytearray(), 0
                    self.peers[:] = [(self.host, self.port)]
                    self.connects += 1
                    return
            self._connecting = False
            s.close()
        if time.monotonic() >= self._next_try_s:
            self.sock = self._new_client_socket()

    def _poll_tcp(self) -> None:
        if self.tcp_client:
            if self.conn is None:
                self._client_step()
        else:
            try:
                conn, addr = self.sock.accept()
            except (BlockingIOError, InterruptedError):
                pass
            else:  # a new GCS replaces the old one (ArduPilot's SITL serves one at a time too)
                self._drop_conn()
                conn.setblocking(False)
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                self.conn, self._conn_addr = conn, addr
                self.mav.buf, self.mav.buf_index = bytearray(), 0
        while self.conn is not None:
            try:
                data = self.conn.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                data = b""
            if not data:
                self._drop_conn()
                break
            self.counters.datagrams += 1
            if self.link_down or (self.loss_rate > 0.0 and self._loss_rng.random() < self.loss_rate):
                self.counters.link_dropped += 1
                continue
            self._datagram(data, self._conn_addr, stream=True)
            self.out.flush()

    def _datagram(self, data: bytes, addr: tuple[str, int], stream: bool = False) -> None:
        mav, c = self.mav, self.counters
        if not stream:
            # a datagram is a unit: never let a truncated frame swallow the next datagram
            mav.buf = bytearray()
            mav.buf_index = 0
            mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        msgs = mav.parse_buffer(data) or []
        if mav.buf_len() > 0 and not stream:
            c.bad += 1
        for msg in msgs:
            msg_id = msg.get_msgId()
            if msg_id == mavlink.MAVLINK_MSG_ID_BAD_DATA:
                if "signature" in getattr(msg, "reason", ""):
                    c.rejected_signature += 1
                else:
                    c.bad += 1
                continue
            if isinstance(msg, mavlink.MAVLink_unknown):
                c.unknown += 1
                continue
            c.messages += 1
            name = msg.get_type()
            c.by_type[name] = c.by_type.get(name, 0) + 1
            if not self.signing or msg.get_signed():
                # with a key, only a correctly signed frame makes its sender a peer (an unsigned
                # RADIO_STATUS is let through, as ArduPilot does, but must not evict the GCS)
                self._learn_peer(addr)
            try:
                handled = self.handlers.handle(msg)
            except (ValueError, TypeError, OverflowError, KeyError, IndexError, UnicodeError):
                handled = False  # a message with absurd fields is malformed traffic, not a crash
                c.bad += 1
            if not handled:
                c.ignored += 1

    def _learn_peer(self, addr: tuple[str, int]) -> None:
        now = time.monotonic()
        if addr == self.fixed_peer:
            return
        if addr not in self._peer_seen:
            if len(self.peers) >= MAX_PEERS:
                oldest = min((p for p in self.peers if p != self.fixed_peer), key=lambda p: self._peer_seen[p])
                self.peers.remove(oldest)
                del self._peer_seen[oldest]
            self.peers.append(addr)
        self._peer_seen[addr] = now

    def _expire_peers(self) -> None:
        now = time.monotonic()
        for p in [p for p in self.peers if p != self.fixed_peer and now - self._peer_seen[p] > PEER_TIMEOUT_S]:
            self.peers.remove(p)
            del self._peer_seen[p]

    # ------------------------------------------------------------------ send
    def time_boot_ms(self) -> int:
        """Milliseconds of simulated time since boot."""
        return int(self.vehicle.time_s * 1000.0) & 0xFFFFFFFF

    def tick(self) -> None:
        """Send the status texts the vehicle queued and every telemetry stream that is due."""
        v = self.vehicle
        if self.store is not None and self.store.dirty:
            self.save_signing_state()
        if v.events.pending:
            for severity, text in v.events.pending:
                if self.peers:
                    self.mav.statustext_send(severity, text.encode("ascii", "replace"))
            v.events.pending.clear()
        if v.rgb_out:
            for ms, (r, g, b) in v.rgb_out:
                if self.peers:
                    self.mav.debug_vect_send(b"rgb", ms, r / 255.0, g / 255.0, b / 255.0)
            v.rgb_out.clear()
        t = v.time_s
        if t < self._next_any:
            self.out.flush()
            return
        if not self.peers:
            self._next_any = t + 0.1
            self.out.flush()
            return
        nxt = math.inf
        for msg_id, interval in self.intervals.items():
            if interval <= 0:
                continue
            due = self._due.get(msg_id, 0.0)
            if t >= due:
                self.send_message(msg_id)
                due = due + interval if t - due < interval else t + interval
                self._due[msg_id] = due
            nxt = min(nxt, due)
        self._next_any = nxt
        self.out.flush()

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """MESSAGE_INTERVAL of one stream as MAV_CMD_SET_MESSAGE_INTERVAL means it: 0 the default rate,
        < 0 off, else every ``interval_us`` microseconds (at most 50 Hz). False for a stream this
        endpoint does not send or a value that is not finite."""
        if msg_id not in self.default_intervals or not math.isfinite(interval_us):
            return False
        if interval_us == 0:  # "the default rate": the stream group's (0 = off)
            self.intervals[msg_id] = self.default_intervals[msg_id]
        elif interval_us < 0:
            self.intervals[msg_id] = 0.0
        else:
            self.intervals[msg_id] = max(interval_us / 1e6, 0.02)
        self._due[msg_id] = self.vehicle.time_s
        self._next_any = 0.0
        return True

    def send_param_value(self, name: str, value: float, count: int, index: int) -> None:
        """PARAM_VALUE of one parameter (REAL32, as ArduPilot reports them)."""
        self.mav.param_value_send(name.encode("ascii"), float(value), mavlink.MAV_PARAM_TYPE_REAL32, count, index)

    def send_ping(self, time_usec: int, seq: int, target_system: int, target_component: int) -> None:
        """PING reply."""
        self.mav.ping_send(time_usec, seq, target_system, target_component)

    def send_timesync(self, tc1: int, ts1: int) -> None:
        """TIMESYNC reply."""
        self.mav.timesync_send(tc1, ts1)

    def send_message(self, msg_id: int) -> bool:
        """Send one message by id now; False if this endpoint cannot produce it."""
        fn = self._senders.get(msg_id)
        if fn is None:
            return False
        fn()
        return True

    def _make_senders(self) -> dict[int, Callable[[], None]]:
        return {
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self.send_heartbeat,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self.send_sys_status,
            mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: self.send_gps_raw,
            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.send_ext_state,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: self.send_home,
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.send_local_position,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.send_global_position,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: self.send_attitude,
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.send_autopilot_version,
            mavlink.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: self.send_origin,
            mavlink.MAVLINK_MSG_ID_VFR_HUD: self.send_vfr_hud,
            mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: self.send_system_time,
            mavlink.MAVLINK_MSG_ID_DATA16: self.send_show_status,
        }

    def send_heartbeat(self) -> None:
        """HEARTBEAT as ArduPilot Copter: quadrotor, custom mode = Copter mode number."""
        self._expire_peers()
        sg = self.mav.signing
        if sg.sign_outgoing:
            # pymavlink only counts up by one per frame: keep the signing clock on wall time (10 us units),
            # or a GCS that (re)starts later would refuse our "old" stream
            sg.timestamp = max(sg.timestamp, wall_timestamp())
        v = self.vehicle
        # ArduPilot Copter's base_mode: stabilize + manual input + custom mode, guided in the
        # navigating modes (not LAND), armed
        base = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
                | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)
        if v.mode in (Mode.GUIDED, Mode.RTL, Mode.LOITER, Mode.BRAKE, Mode.DRONE_SHOW):
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        if v.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if v.crashed:
            status = mavlink.MAV_STATE_EMERGENCY
        elif v.fence_breached or v.battery_failsafe or v.holding:
            status = mavlink.MAV_STATE_CRITICAL
        elif v.armed:
            status = mavlink.MAV_STATE_ACTIVE
        else:
            status = mavlink.MAV_STATE_STANDBY
        self.mav.heartbeat_send(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, int(v.mode), status, 3
        )

    def send_sys_status(self) -> None:
        """SYS_STATUS with the battery and, in errors_comm, the count of malformed traffic."""
        v = self.vehicle
        c = self.counters
        health = SENSORS
        if v.prearm_failure():
            health &= ~mavlink.MAV_SYS_STATUS_PREARM_CHECK
        if v.fence_breached:
            health &= ~mavlink.MAV_SYS_STATUS_GEOFENCE
        self.mav.sys_status_send(
            SENSORS, SENSORS, health, 0,
            int(v.battery_voltage_v() * 1000), int(min(v.current_a * 100, 32767)), int(round(v.battery_remaining_pct())),
            0, min(c.bad + c.unknown, 65535), min(c.rejected_signature, 65535), min(c.ignored, 65535), 0, 0,
        )

    def send_gps_raw(self) -> None:
        """GPS_RAW_INT: a 3D fix of 12 satellites at the estimated (possibly glitched) position."""
        v = self.vehicle
        lat, lon, alt = v.est_latlon_alt()
        vn, ve, _ = v.dyn.state.vel_ned_m_s
        cog = (math.degrees(math.atan2(ve, vn)) + 360.0) % 360.0
        self.mav.gps_raw_int_send(
            int(v.time_s * 1e6), mavlink.GPS_FIX_TYPE_3D_FIX, int(lat * 1e7), int(lon * 1e7), int(alt * 1000),
            80, 120, int(math.hypot(vn, ve) * 100), int(cog * 100), 12,
        )

    def send_ext_state(self) -> None:
        """EXTENDED_SYS_STATE: landed state (on ground, taking off, in air, landing)."""
        self.mav.extended_sys_state_send(mavlink.MAV_VTOL_STATE_UNDEFINED, int(self.vehicle.phase))

    def send_home(self) -> None:
        """HOME_POSITION: where the vehicle last armed (or DO_SET_HOME put it); x, y, z its position in
        the local frame, whose zero is the EKF origin (the boot point), as ArduPilot."""
        v = self.vehicle
        lat, lon, alt = v.home_lat_deg, v.home_lon_deg, v.home_alt_amsl_m
        x, y, z = v.home_local_ned_m()
        self.mav.home_position_send(
            int(lat * 1e7), int(lon * 1e7), int(alt * 1000),
            x, y, z, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(v.time_s * 1e6),
        )

    def send_origin(self) -> None:
        """GPS_GLOBAL_ORIGIN: the EKF origin, the local frame's zero (the boot point; never moves)."""
        v = self.vehicle
        self.mav.gps_global_origin_send(int(v.origin_lat_deg * 1e7), int(v.origin_lon_deg * 1e7),
                                        int(v.origin_alt_amsl_m * 1000), int(v.time_s * 1e6))

    def send_vfr_hud(self) -> None:
        """VFR_HUD: speeds, heading, throttle %, altitude AMSL, climb rate (as ArduPilot's)."""
        v = self.vehicle
        s = v.dyn.state
        vn, ve, vd = s.vel_ned_m_s
        hdg = int((math.degrees(s.yaw_rad) + 360.0) % 360.0) % 360
        throttle = int(max(0.0, min(100.0, 100.0 * v.ctrl.thrust_n / (4 * v.cfg.airframe.rotor_max_thrust_n)))) \
            if v.armed else 0
        _, _, alt = v.est_latlon_alt()
        gs = math.hypot(vn, ve)
        self.mav.vfr_hud_send(gs, gs, hdg, throttle, alt, -vd)

    def send_local_position(self) -> None:
        """LOCAL_POSITION_NED relative to the EKF origin (the boot point)."""
        v = self.vehicle
        x, y, z = v.est_pos_ned_m()
        vx, vy, vz = v.dyn.state.vel_ned_m_s
        self.mav.local_position_ned_send(self.time_boot_ms(), x, y, z, vx, vy, vz)

    def send_global_position(self) -> None:
        """GLOBAL_POSITION_INT (altitude AMSL and relative to home, mm)."""
        v = self.vehicle
        lat, lon, alt = v.est_latlon_alt()
        vx, vy, vz = v.dyn.state.vel_ned_m_s
        hdg = int(((math.degrees(v.dyn.state.yaw_rad) + 360.0) % 360.0) * 100)
        self.mav.global_position_int_send(
            self.time_boot_ms(), int(lat * 1e7), int(lon * 1e7), int(alt * 1000),
            int(-v.est_pos_ned_m()[2] * 1000), int(vx * 100), int(vy * 100), int(vz * 100), hdg,
        )

    def send_attitude(self) -> None:
        """ATTITUDE (radians, body rates rad/s)."""
        s = self.vehicle.dyn.state
        p, q, r = s.rates_frd_rad_s
        self.mav.attitude_send(self.time_boot_ms(), s.roll_rad, s.pitch_rad, s.yaw_rad, p, q, r)

    def send_autopilot_version(self) -> None:
        """AUTOPILOT_VERSION: ArduCopter 4.5.0-official-like capabilities."""
        caps = (
            mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        )
        version = (4 << 24) | (5 << 16) | (0 << 8) | mavlink.FIRMWARE_VERSION_TYPE_OFFICIAL
        uid = 0x5C15_0000_0000 + self.vehicle.number
        self.mav.autopilot_version_send(caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, uid)

    def send_ftp(self, payload: bytes, target_system: int, target_component: int) -> None:
        """FILE_TRANSFER_PROTOCOL (one reply of the vehicle's FTP server) to its requester."""
        self.mav.file_transfer_protocol_send(0, target_system, target_component, list(payload))

    def send_system_time(self) -> None:
        """SYSTEM_TIME: the vehicle's GPS clock as UNIX time (us) and its boot time (ms)."""
        v = self.vehicle
        self.mav.system_time_send(int((v.gps_epoch_unix_s + v.time_s) * 1e6), self.time_boot_ms())

    def send_show_status(self) -> None:
        """DATA16 type 0x5B: Skybrush's drone-show status packet (14 bytes, sitl.show.DroneShow.status_payload)."""
        payload = self.vehicle.show.status_payload()
        self.mav.data16_send(0x5B, len(payload), payload.ljust(16, b"\0"))

    def send_ack(self, command: int, result: int, target_system: int, target_component: int) -> None:
        """COMMAND_ACK to the sender of a command."""
        self.mav.command_ack_send(command, result, 0, 0, target_system, target_component)


__all__ = ["Counters", "Endpoint"]
