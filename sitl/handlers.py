"""What a vehicle does with each incoming MAVLink message (the GCS -> vehicle half of the subset)."""

from __future__ import annotations

import math
import time
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl.control import Target
from sitl.errors import ParamRefused
from sitl.ftp import FtpServer
from sitl.geo import latlon_to_ne
from sitl.params import get_param, param_names, set_param
from sitl.vehicle import FORCE_MAGIC, Mode, Vehicle


class Replies(Protocol):
    """What the handlers use of their endpoint (:class:`sitl.endpoint.Endpoint`): its vehicle and its
    public senders. Nothing else of the endpoint is theirs to touch."""

    vehicle: Vehicle

    def send_ack(self, command: int, result: int, target_system: int, target_component: int) -> None:
        """COMMAND_ACK."""

    def send_message(self, msg_id: int) -> bool:
        """One message by id now; False when the endpoint cannot produce it."""

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """MESSAGE_INTERVAL of one stream (0 default, < 0 off); False when refused."""

    def send_param_value(self, name: str, value: float, count: int, index: int) -> None:
        """PARAM_VALUE."""

    def send_ping(self, time_usec: int, seq: int, target_system: int, target_component: int) -> None:
        """PING reply."""

    def send_timesync(self, tc1: int, ts1: int) -> None:
        """TIMESYNC reply."""

    def send_ftp(self, payload: bytes, target_system: int, target_component: int) -> None:
        """FILE_TRANSFER_PROTOCOL reply."""

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
FAILED = mavlink.MAV_RESULT_FAILED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED

#: SET_POSITION_TARGET_* type_mask groups (a group is used only when none of its bits is set)
MASK_POS = 0b111
MASK_VEL = 0b111 << 3
MASK_ACC = 0b111 << 6
MASK_YAW = 1 << 10
MASK_YAW_RATE = 1 << 11

LOCAL_FRAMES = (
    mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_OFFSET_NED,
    mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED,
)
GLOBAL_FRAMES = (
    mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
)


def _finite(*values: float) -> bool:
    return all(math.isfinite(x) for x in values)


class Handlers:
    """Dispatch of incoming messages for one endpoint; ``handle`` returns False for ignored messages."""

    def __init__(self, ep: Replies) -> None:
        self.ep = ep
        self.v = ep.vehicle
        self.names = param_names()
        self._table = {
            "HEARTBEAT": self.heartbeat,
            "COMMAND_LONG": self.command_long,
            "COMMAND_INT": self.command_int,
            "SET_MODE": self.set_mode,
            "SET_POSITION_TARGET_LOCAL_NED": self.set_position_target_local,
            "SET_POSITION_TARGET_GLOBAL_INT": self.set_position_target_global,
            "LED_CONTROL": self.led_control,
            "DATA16": self.data_packet,
            "DATA32": self.data_packet,
            "DATA64": self.data_packet,
            "DATA96": self.data_packet,
            "PARAM_REQUEST_LIST": self.param_request_list,
            "PARAM_REQUEST_READ": self.param_request_read,
            "PARAM_SET": self.param_set,
            "REQUEST_DATA_STREAM": self.request_data_stream,
            "PING": self.ping,
            "TIMESYNC": self.timesync,
            "FILE_TRANSFER_PROTOCOL": self.file_transfer_protocol,
        }
        #: MAVLink FTP, one session per vehicle (ArduPilot's GCS_FTP), on the vehicle's files
        self.ftp = FtpServer(self.v.files, lambda: self.v.time_s)

    def handle(self, msg: Any) -> bool:
        """Handle one decoded message; False when it is not for this vehicle or not handled."""
        fn = self._table.get(msg.get_type())
        if fn is None:
            return False
        target = getattr(msg, "target_system", None)
        if target is not None and target not in (0, self.v.sysid):
            return False
        return bool(fn(msg))

    # ------------------------------------------------------------------ commands
    def _say_failure(self, reason: str) -> None:
        if reason:
            self.v.events.say(mavlink.MAV_SEVERITY_WARNING if reason.startswith("PreArm") else 5, reason)

    def command_long(self, m: Any) -> bool:
        """COMMAND_LONG: run the command and always answer with COMMAND_ACK."""
        if m.target_component not in (0, mavlink.MAV_COMP_ID_AUTOPILOT1):
            return False
        params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        if m.command in (mavlink.MAV_CMD_USER_1, mavlink.MAV_CMD_USER_2):
            # ArduPilot runs a COMMAND_LONG as COMMAND_INT: x, y = (int32) param5, param6 for these
            result = self.v.show.command(m.command, m.param1, m.param4, _c_int(m.param5), _c_int(m.param6), m.param7)
        else:
            result = self.command(m.command, params, None)
        self.ep.send_ack(m.command, result, m.get_srcSystem(), m.get_srcComponent())
        return True

    def command_int(self, m: Any) -> bool:
        """COMMAND_INT: as COMMAND_LONG, with x/y as degE7 and a frame."""
        if m.target_component not in (0, mavlink.MAV_COMP_ID_AUTOPILOT1):
            return False
        params = (m.param1, m.param2, m.param3, m.param4, m.x / 1e7, m.y / 1e7, m.z)
        if m.command in (mavlink.MAV_CMD_USER_1, mavlink.MAV_CMD_USER_2):
            result = self.v.show.command(m.command, m.param1, m.param4, m.x, m.y, m.z)  # Skybrush's commands
        else:
            result = self.command(m.command, params, m.frame)
        self.ep.send_ack(m.command, result, m.get_srcSystem(), m.get_srcComponent())
        return True

    def command(self, cmd: int, p: tuple[float, ...], frame: int | None) -> int:
        """Execute one MAV_CMD; returns its MAV_RESULT."""
        v = self.v
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            force = abs(p[1] - FORCE_MAGIC) < 0.5
            ok, reason = v.arm(force) if p[0] > 0.5 else v.disarm(force)
            self._say_failure(reason)
            return ACCEPTED if ok else FAILED
        if cmd == mavlink.MAV_CMD_DO_SET_MODE:
            if not int(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED or not _finite(p[1]):
                return UNSUPPORTED
            ok, reason = v.set_mode(int(p[1]))
            self._say_failure(reason)
            return ACCEPTED if ok else DENIED
        if cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            ok, reason = v.takeoff(p[6])
            self._say_failure(reason)
            return ACCEPTED if ok else FAILED
        if cmd == mavlink.MAV_CMD_NAV_LAND:
            return ACCEPTED if v.land()[0] else FAILED
        if cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return ACCEPTED if v.set_mode(Mode.RTL)[0] else FAILED
        if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            return ACCEPTED if v.set_speed(p[1], p[0]) else FAILED
        if cmd == mavlink.MAV_CMD_DO_REPOSITION:
            return self._reposition(p, frame)
        if cmd == mavlink.MAV_CMD_DO_SET_HOME:
            if p[0] > 0.5:
                v.set_home(*v.est_latlon_alt())
            elif _finite(p[4], p[5], p[6]) and abs(p[4]) <= 90 and abs(p[5]) <= 180:
                v.set_home(p[4], p[5], p[6])
            else:
                return DENIED
            return ACCEPTED
        if cmd == mavlink.MAV_CMD_DO_FENCE_ENABLE:
            v.set_config(_replace(v.cfg, fence_enable=p[0] > 0.5))
            return ACCEPTED
        if cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(int(p[0]) if _finite(p[0]) else -1, p[1])
        if cmd in (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                   mavlink.MAV_CMD_GET_HOME_POSITION):
            msg_id = {
                mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
                mavlink.MAV_CMD_GET_HOME_POSITION: mavlink.MAVLINK_MSG_ID_HOME_POSITION,
            }.get(cmd, int(p[0]) if _finite(p[0]) else -1)
            return ACCEPTED if self.ep.send_message(msg_id) else UNSUPPORTED
        return UNSUPPORTED

    def _set_interval(self, msg_id: int, interval_us: float) -> int:
        return ACCEPTED if self.ep.set_interval(msg_id, interval_us) else UNSUPPORTED

    def _reposition(self, p: tuple[float, ...], frame: int | None) -> int:
        v = self.v
        lat, lon, alt = p[4], p[5], p[6]
        if not _finite(lat, lon, alt) or v.mode != Mode.GUIDED and not int(p[1]) & 1:
            return DENIED if _finite(lat, lon, alt) else FAILED
        if v.mode != Mode.GUIDED:
            v.set_mode(Mode.GUIDED)
        north, east = latlon_to_ne(v.home_lat_deg, v.home_lon_deg, lat, lon)
        down = -(alt if frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT)
                 else alt - v.home_alt_amsl_m)
        if not v.set_guided_target(Target(pos_ned_m=(north, east, down)), stream=False):
            return FAILED
        if p[0] > 0 and _finite(p[0]):
            v.set_speed(p[0])
        return ACCEPTED

    def set_mode(self, m: Any) -> bool:
        """SET_MODE message; ArduPilot answers it with a COMMAND_ACK whose command is SET_MODE's id (11)."""
        ok = bool(m.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) and self.v.set_mode(m.custom_mode)[0]
        self.ep.send_ack(mavlink.MAVLINK_MSG_ID_SET_MODE, ACCEPTED if ok else DENIED,
                         m.get_srcSystem(), m.get_srcComponent())
        return True

    # ------------------------------------------------------------------ setpoints
    def set_position_target_local(self, m: Any) -> bool:
        """SET_POSITION_TARGET_LOCAL_NED with type_mask honoured (pos, vel, acc, yaw, yaw rate)."""
        if m.coordinate_frame not in LOCAL_FRAMES:
            return False
        v = self.v
        cur = v.est_pos_ned_m()
        pos = (m.x, m.y, m.z)
        vel = (m.vx, m.vy, m.vz)
        acc = (m.afx, m.afy, m.afz)
        if m.coordinate_frame in (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED):
            c, s = math.cos(v.dyn.state.yaw_rad), math.sin(v.dyn.state.yaw_rad)
            pos = (c * pos[0] - s * pos[1], s * pos[0] + c * pos[1], pos[2])
            vel = (c * vel[0] - s * vel[1], s * vel[0] + c * vel[1], vel[2])
            acc = (c * acc[0] - s * acc[1], s * acc[0] + c * acc[1], acc[2])
        if m.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            pos = (cur[0] + pos[0], cur[1] + pos[1], cur[2] + pos[2])
        return self._apply_target(m.type_mask, pos, vel, acc, m.yaw, m.yaw_rate)

    def set_position_target_global(self, m: Any) -> bool:
        """SET_POSITION_TARGET_GLOBAL_INT: converted to the local frame, then as the local message."""
        if m.coordinate_frame not in GLOBAL_FRAMES:
            return False
        v = self.v
        north, east = latlon_to_ne(v.origin_lat_deg, v.origin_lon_deg, m.lat_int / 1e7, m.lon_int / 1e7)
        relative = m.coordinate_frame in (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT)
        down = -(m.alt - (v.home_alt_amsl_m - v.origin_alt_amsl_m) if relative else m.alt - v.origin_alt_amsl_m)
        return self._apply_target(m.type_mask, (north, east, down), (m.vx, m.vy, m.vz),
                                  (m.afx, m.afy, m.afz), m.yaw, m.yaw_rate)

    def _apply_target(self, mask: int, pos: tuple, vel: tuple, acc: tuple, yaw: float, yaw_rate: float) -> bool:
        use_pos, use_vel, use_acc = not mask & MASK_POS, not mask & MASK_VEL, not mask & MASK_ACC
        use_yaw, use_rate = not mask & MASK_YAW, not mask & MASK_YAW_RATE
        values = [*(pos if use_pos else ()), *(vel if use_vel else ()), *(acc if use_acc else ()),
                  *((yaw,) if use_yaw else ()), *((yaw_rate,) if use_rate else ())]
        if not _finite(*values):
            return False
        v = self.v
        zero = (0.0, 0.0, 0.0)
        if use_pos:
            target = Target(pos_ned_m=pos, vel_ned_m_s=vel if use_vel else zero, acc_ned_m_s2=acc if use_acc else zero)
        elif use_vel:
            target = Target(vel_ned_m_s=vel, acc_ned_m_s2=acc if use_acc else zero)
        elif use_acc:
            target = Target(vel_ned_m_s=v.dyn.state.vel_ned_m_s, acc_ned_m_s2=acc)
        else:
            old = v.target
            target = Target(old.pos_ned_m, old.vel_ned_m_s, old.acc_ned_m_s2)
        target.yaw_rad = yaw if use_yaw else None
        target.yaw_rate_rad_s = yaw_rate if use_rate else 0.0
        if target.yaw_rad is None and not use_rate:
            target.yaw_rad = v.target.yaw_rad  # keep the heading the last setpoint asked for
        # ArduPilot's GUID_TIMEOUT stops velocity, acceleration and attitude targets only: a lone
        # position target is held for ever
        return v.set_guided_target(target, stream=use_vel or use_acc)

    def data_packet(self, m: Any) -> bool:
        """DATA16/32/64/96: Skybrush's GCS packets (type 0x5C: start time and authorisation)."""
        n = min(int(m.len), len(m.data))
        return self.v.show.handle_data(int(m.type), bytes(m.data[:n]))

    def led_control(self, m: Any) -> bool:
        """LED_CONTROL: custom_len 3 (RGB) or 4 (RGB + flash rate, Hz; flashing not simulated: the colour
        is shown solid) sets the light, as ArduPilot's AP_Notify with NTF_LED_OVERRIDE. Instance 42 with
        pattern 42 is Skybrush's light signal (the drone-show manager's, in every mode)."""
        if m.instance == 42 and m.pattern == 42 and self.v.show.handle_led_control(
                m.target_system, m.custom_len, bytes(m.custom_bytes)):
            return True
        if m.custom_len not in (3, 4):
            return False
        r, g, b = (int(x) for x in m.custom_bytes[:3])
        return self.v.set_led((r, g, b))

    # ------------------------------------------------------------------ parameters
    def _send_param(self, index: int) -> None:
        name = self.names[index]
        value = get_param(self.v.cfg, name, self.v.sysid)
        if value is None:  # cannot happen: the names are param_names()
            return
        self.ep.send_param_value(name, float(value), len(self.names), index)

    def param_request_list(self, m: Any) -> bool:
        """PARAM_REQUEST_LIST: every parameter, in index order."""
        for i in range(len(self.names)):
            self._send_param(i)
        return True

    def param_request_read(self, m: Any) -> bool:
        """PARAM_REQUEST_READ by name (param_index -1) or index; unknown ones get no answer, as in ArduPilot."""
        name = _param_name(m.param_id)
        if m.param_index >= 0:
            if m.param_index >= len(self.names):
                return False
            self._send_param(m.param_index)
            return True
        if name not in self.names:
            return False
        self._send_param(self.names.index(name))
        return True

    def param_set(self, m: Any) -> bool:
        """PARAM_SET: answered with the new PARAM_VALUE; unknown names get no answer (as ArduPilot); a
        refused value (read-only, not finite, out of range) is kept OLD: "Param write denied" and the
        old PARAM_VALUE."""
        name = _param_name(m.param_id)
        try:
            new = set_param(self.v.cfg, name, float(m.param_value))
        except ParamRefused as exc:
            self.v.events.say(mavlink.MAV_SEVERITY_WARNING, str(exc))
            self._send_param(self.names.index(name))
            return True
        if new is None:
            return False
        self.v.set_config(new)
        if name == "SR0_POSITION":
            self._set_stream_rate(new.telemetry_hz)
        self._send_param(self.names.index(name))
        return True

    def _set_stream_rate(self, hz: float) -> None:
        for msg_id in (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                       mavlink.MAVLINK_MSG_ID_ATTITUDE):
            self._set_interval(msg_id, 1e6 / hz if hz > 0 else -1)

    def request_data_stream(self, m: Any) -> bool:
        """REQUEST_DATA_STREAM (legacy, MAVProxy): sets the position/attitude rate."""
        if m.start_stop and m.req_message_rate > 0:
            self._set_stream_rate(float(m.req_message_rate))
        return True

    # ------------------------------------------------------------------ link
    def heartbeat(self, m: Any) -> bool:
        """A GCS's HEARTBEAT keeps the GCS failsafe (FS_GCS_ENABLE) away."""
        if m.type == mavlink.MAV_TYPE_GCS:
            self.v.gcs_heard_s = self.v.time_s
        return True

    def ping(self, m: Any) -> bool:
        """PING request (target 0) -> PING reply to the sender."""
        if m.target_system != 0:
            return False
        self.ep.send_ping(m.time_usec, m.seq, m.get_srcSystem(), m.get_srcComponent())
        return True

    def file_transfer_protocol(self, m: Any) -> bool:
        """FILE_TRANSFER_PROTOCOL: served by sitl.ftp; the replies go to the requester."""
        if m.target_component not in (0, mavlink.MAV_COMP_ID_AUTOPILOT1):
            return False
        for payload in self.ftp.handle(bytes(m.payload), m.get_srcSystem(), m.get_srcComponent()):
            self.ep.send_ftp(payload, m.get_srcSystem(), m.get_srcComponent())
        return True

    def timesync(self, m: Any) -> bool:
        """TIMESYNC request (tc1 == 0) -> reply with our clock in tc1."""
        if m.tc1 != 0:
            return True
        self.ep.send_timesync(time.monotonic_ns(), m.ts1)
        return True


def _c_int(x: float) -> int:
    """C's (int32_t) cast of a float as ArduPilot's COMMAND_LONG conversion does it (NaN -> 0)."""
    if not math.isfinite(x):
        return 0
    return max(-2**31, min(2**31 - 1, int(x)))


def _param_name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0].strip()


def _replace(cfg: Any, **changes: Any) -> Any:
    import dataclasses

    return dataclasses.replace(cfg, **changes)
