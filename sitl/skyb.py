"""The vehicle-side reader of Skybrush's ``.skyb`` binary show file, as the Skybrush firmware reads it.

Written from the format as libskybrush (the C library of Skybrush's ArduPilot fork, pinned commit
c969b6fc) parses and plays it; our own code, independent of the exporter in ``shows/skyb.py``.

File: ``b"skyb"``, version byte (1 or 2); version 2 has a feature byte, and with feature bit 0 an AP-CRC32
of the whole file (its own 4 bytes read as zero) follows as uint32 LE. Then blocks until the end of the
file: type (uint8: 1 trajectory, 2 light program, 3 comment, 4 RTH plan, 5 yaw control, 6 event list),
length (uint16 LE), body. The first block of a type is the one used.

Trajectory block: a header byte (bit 7: yaw used; bits 0-6: the scale, millimetres per unit), the start
point x, y, z (int16 LE x scale, mm) and yaw (int16 LE, 0.1 degree); then segments: a header byte with two
bits per axis (x bits 0-1, y 2-3, z 4-5, yaw 6-7: 1, 2, 4 or 8 Bezier control points, the first being the
previous segment's end, so 0, 1, 3 or 7 are stored), the duration (uint16 LE, ms), then each axis' stored
control points. Segment times are absolute from the show start (t = 0); before 0 and after the last segment
the trajectory holds its first and last point. Show frame: x, y, z millimetres, x along the show's
orientation, y to its left, z up (Skybrush's NWU when the orientation is 0).

Light program block: bytecode played by :class:`LightPlayer` (durations are varints in 20 ms units).
"""

from __future__ import annotations

import bisect
import math
import struct
from dataclasses import dataclass, field

from sitl.errors import ShowFileError
from sitl.ftp import crc32_ardupilot

MAGIC = b"skyb"
BLOCK_TRAJECTORY = 1
BLOCK_LIGHT_PROGRAM = 2
BLOCK_COMMENT = 3
BLOCK_RTH_PLAN = 4
BLOCK_YAW_CONTROL = 5
BLOCK_EVENT_LIST = 6
FEATURE_CRC32 = 1


#: ArduPilot's CRC32 (the header's, and MAVLink FTP's CalcFileCRC32): one implementation in the SITL
ap_crc32 = crc32_ardupilot


# ---------------------------------------------------------------------- trajectory
@dataclass(frozen=True)
class Segment:
    """One Bezier segment, show frame, millimetres: ``ctrl[axis]`` holds 1, 2, 4 or 8 control points of
    x, y, z (the first is the previous segment's end); ``yaw_deg`` the yaw control points."""

    start_ms: int
    duration_ms: int
    ctrl: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]
    yaw_deg: tuple[float, ...]

    @property
    def end_ms(self) -> int:
        """Absolute end time, ms."""
        return self.start_ms + self.duration_ms


def _bezier(points: tuple[float, ...], u: float) -> float:
    """De Casteljau evaluation at u in [0, 1]."""
    p = list(points)
    n = len(p)
    for r in range(1, n):
        for i in range(n - r):
            p[i] = p[i] + (p[i + 1] - p[i]) * u
    return p[0]


def _diff(points: tuple[float, ...]) -> tuple[float, ...]:
    """Control points of the derivative (d/du) of a Bezier curve."""
    n = len(points) - 1
    if n <= 0:
        return (0.0,)
    return tuple(n * (points[i + 1] - points[i]) for i in range(n))


@dataclass(frozen=True)
class Trajectory:
    """A parsed trajectory: start point (mm, yaw degrees), scale and segments in time order."""

    scale: int
    use_yaw: bool
    start_mm: tuple[float, float, float]
    start_yaw_deg: float
    segments: tuple[Segment, ...]
    _ends: tuple[int, ...] = field(default=(), repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_ends", tuple(s.end_ms for s in self.segments))

    @property
    def duration_s(self) -> float:
        """Sum of the segment durations, seconds."""
        return sum(s.duration_ms for s in self.segments) / 1000.0

    def end_mm(self) -> tuple[float, float, float]:
        """The last point (held after the last segment)."""
        if not self.segments:
            return self.start_mm
        c = self.segments[-1].ctrl
        return (c[0][-1], c[1][-1], c[2][-1])

    def _locate(self, t_s: float) -> tuple[Segment | None, float]:
        """(segment, u) at ``t_s``: the first segment that ends at or after t (libskybrush's player walks
        forward while a segment ends before t), times before 0 read as 0; (None, 1) after the last one."""
        # to the ns: a time on a segment boundary belongs to the earlier segment, as in libskybrush (whose
        # float seconds compare equal there; 7.412 * 1000 in doubles is a hair past 7412)
        t_ms = round(max(t_s, 0.0) * 1000.0, 6) if math.isfinite(t_s) else math.inf
        i = bisect.bisect_left(self._ends, t_ms) if math.isfinite(t_ms) else len(self.segments)
        if i >= len(self.segments):
            return None, 1.0
        seg = self.segments[i]
        u = (t_ms - seg.start_ms) / seg.duration_ms if seg.duration_ms > 0 else 0.5
        return seg, min(max(u, 0.0), 1.0)

    def position_mm(self, t_s: float) -> tuple[float, float, float]:
        """Position at ``t_s`` seconds after the show start, show frame, mm."""
        seg, u = self._locate(t_s)
        if seg is None:
            return self.end_mm()
        c = seg.ctrl
        return (_bezier(c[0], u), _bezier(c[1], u), _bezier(c[2], u))

    def velocity_mm_s(self, t_s: float) -> tuple[float, float, float]:
        """Velocity, mm/s (zero outside the segments)."""
        return self._derivative(t_s, 1)

    def acceleration_mm_s2(self, t_s: float) -> tuple[float, float, float]:
        """Acceleration, mm/s^2 (zero outside the segments)."""
        return self._derivative(t_s, 2)

    def _derivative(self, t_s: float, order: int) -> tuple[float, float, float]:
        seg, u = self._locate(t_s)
        if seg is None:
            return (0.0, 0.0, 0.0)
        k = (1000.0 / seg.duration_ms if seg.duration_ms > 0 else 1.0) ** order
        axes = []
        for ctrl in seg.ctrl[:3]:
            for _ in range(order):
                ctrl = _diff(ctrl)
            axes.append(k * _bezier(ctrl, u))
        return (axes[0], axes[1], axes[2])


def _i16(buf: bytes, off: int, what: str) -> int:
    if off + 2 > len(buf):
        raise ShowFileError(f"trajectory: {what} at byte {off} runs past the end of the block")
    return struct.unpack_from("<h", buf, off)[0]


def parse_trajectory(body: bytes) -> Trajectory:
    """A trajectory block's body -> :class:`Trajectory` (ShowFileError names what is wrong)."""
    if len(body) < 9:
        raise ShowFileError(f"trajectory: block of {len(body)} bytes is shorter than its 9-byte header")
    use_yaw = bool(body[0] & 0x80)
    scale = body[0] & 0x7F
    off = 1
    x, y, z = (_i16(body, off + 2 * i, "start point") * scale for i in range(3))
    yaw = (_i16(body, off + 6, "start yaw") % 3600) / 10.0
    off = 9
    segments: list[Segment] = []
    prev = [float(x), float(y), float(z), yaw]
    t_ms = 0
    while off < len(body) and scale > 0:
        head = body[off]
        if off + 3 > len(body):
            raise ShowFileError(f"trajectory: segment {len(segments)} at byte {off}: truncated duration")
        duration = struct.unpack_from("<H", body, off + 1)[0]
        off += 3
        axes: list[tuple[float, ...]] = []
        for a in range(4):
            n = 1 << ((head >> (2 * a)) & 3)
            pts = [prev[a]]
            for _ in range(n - 1):
                v = _i16(body, off, f"segment {len(segments)} control point")
                off += 2
                pts.append(((v % 3600) / 10.0) if a == 3 else float(v * scale))
            axes.append(tuple(pts))
            prev[a] = pts[-1]
        segments.append(Segment(t_ms, duration, (axes[0], axes[1], axes[2]), axes[3]))
        t_ms += duration
    return Trajectory(scale, use_yaw, (float(x), float(y), float(z)), yaw, tuple(segments))


# ---------------------------------------------------------------------- trajectory statistics
def _leftmost_touch(points: tuple[float, ...], value: float) -> float | None:
    """Smallest u in [0, 1] where the Bezier curve equals ``value`` (None if it never does)."""
    f0 = _bezier(points, 0.0)
    if f0 == value:
        return 0.0
    if len(points) == 1:
        return None
    n = 64
    prev_u, prev_f = 0.0, f0 - value
    for k in range(1, n + 1):
        u = k / n
        f = _bezier(points, u) - value
        if f == 0.0:
            return u
        if (f > 0) != (prev_f > 0):
            lo, hi, flo = prev_u, u, prev_f
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                fm = _bezier(points, mid) - value
                if (fm > 0) == (flo > 0):
                    lo, flo = mid, fm
                else:
                    hi = mid
            return 0.5 * (lo + hi)
        prev_u, prev_f = u, f
    return None


def travel_time_s(distance: float, speed: float, accel: float) -> float:
    """Time to cover ``distance`` from rest to rest, accelerating and braking at ``accel`` with at most
    ``speed`` (libskybrush's sb_get_travel_time_for_distance; any units, consistently)."""
    if distance < 0 or speed <= 0 or accel <= 0:
        return math.inf
    if distance == 0:
        return 0.0
    t1 = speed / accel
    s1 = accel / 2.0 * t1 * t1
    if distance >= 2 * s1:
        return 2 * t1 + (distance - 2 * s1) / speed
    return 2 * math.sqrt(distance / accel)


@dataclass(frozen=True)
class TrajectoryStats:
    """What the firmware derives from a trajectory when it loads it (seconds from the show start)."""

    duration_s: float
    #: when the takeoff must begin: the trajectory first reaches ``min_ascent`` above its start, minus the
    #: time a takeoff at the given speed and acceleration needs to climb that much (inf: never)
    takeoff_time_s: float
    #: when to switch to landing: the end of the last segment that is not a vertical descent, or the point
    #: of the final vertical descent from which at most ``preferred_descent`` is left
    landing_time_s: float
    start_to_end_xy_mm: float


def trajectory_stats(traj: Trajectory, min_ascent_mm: float, takeoff_speed_mm_s: float, accel_mm_s2: float,
                     preferred_descent_mm: float | None = None, verticality_mm: float = 50.0) -> TrajectoryStats:
    """libskybrush's sb_trajectory_stats_calculator_run as the firmware calls it (units mm)."""
    descent = min_ascent_mm if preferred_descent_mm is None else preferred_descent_mm
    sz = traj.start_mm[2]
    target = sz + min_ascent_mm
    earliest = math.inf
    landing = 0.0
    run_start: int | None = None  # index of the first segment of the current run of vertical descents
    run_top = run_bottom = 0.0
    for i, seg in enumerate(traj.segments):
        cz = seg.ctrl[2]
        if not math.isfinite(earliest):
            u = _leftmost_touch(cz, target)
            if u is not None:
                earliest = (seg.start_ms + u * seg.duration_ms) / 1000.0
        cx, cy = seg.ctrl[0], seg.ctrl[1]
        vertical = abs(cx[0] - cx[-1]) <= verticality_mm and abs(cy[0] - cy[-1]) <= verticality_mm and cz[0] >= cz[-1]
        if vertical:
            if run_start is None:
                run_start, run_top = i, cz[0]
            run_bottom = cz[-1]
        else:
            landing = seg.end_ms / 1000.0
            run_start = None
    adjust = travel_time_s(min_ascent_mm, takeoff_speed_mm_s, accel_mm_s2)
    takeoff = earliest - adjust if math.isfinite(earliest) and math.isfinite(adjust) else math.inf
    if run_start is not None:
        landing = _landing_in_descent(traj.segments[run_start:], run_top - (run_bottom + descent))
    end = traj.end_mm()
    xy = math.hypot(end[0] - traj.start_mm[0], end[1] - traj.start_mm[1])
    return TrajectoryStats(traj.duration_s, takeoff, landing, xy)


def _landing_in_descent(run: tuple[Segment, ...], to_descend: float) -> float:
    """The time within the final run of vertical descents from which ``preferred_descent`` is left."""
    first = run[0]
    if to_descend <= 0:
        return first.start_ms / 1000.0
    altitude = first.ctrl[2][0]
    for seg in run:
        delta = altitude - seg.ctrl[2][-1]
        if delta <= to_descend:
            to_descend -= delta
            altitude = seg.ctrl[2][-1]
            continue
        u = _leftmost_touch(seg.ctrl[2], altitude - to_descend)
        return (seg.start_ms + (u or 0.0) * seg.duration_ms) / 1000.0
    return run[-1].end_ms / 1000.0


# ---------------------------------------------------------------------- light program
_F32 = struct.Struct("<f")


def _f32(x: float) -> float:
    """``x`` rounded to single precision (C's float)."""
    return _F32.unpack(_F32.pack(x))[0]


RGB = tuple[int, int, int]
BLACK: RGB = (0, 0, 0)
WHITE: RGB = (255, 255, 255)

#: command code -> (fixed argument bytes before the varint duration or address, has a trailing varint)
_CMD_END, _CMD_NOP, _CMD_SLEEP, _CMD_WAIT_UNTIL = 0x00, 0x01, 0x02, 0x03
_CMD_SET_COLOR, _CMD_SET_GRAY, _CMD_SET_BLACK, _CMD_SET_WHITE = 0x04, 0x05, 0x06, 0x07
_CMD_FADE_COLOR, _CMD_FADE_GRAY, _CMD_FADE_BLACK, _CMD_FADE_WHITE = 0x08, 0x09, 0x0A, 0x0B
_CMD_LOOP_BEGIN, _CMD_LOOP_END, _CMD_RESET_CLOCK = 0x0C, 0x0D, 0x0E
_CMD_SET_FROM_CH, _CMD_FADE_FROM_CH, _CMD_JUMP, _CMD_TRIG_JUMP = 0x10, 0x11, 0x12, 0x13
_CMD_SET_PYRO, _CMD_SET_PYRO_ALL = 0x14, 0x15
#: the time unit of durations and WAIT_UNTIL timestamps, ms
FRAME_MS = 20
#: libskybrush's CONFIG_MAX_LOOP_DEPTH
MAX_LOOP_DEPTH = 4


class LightPlayer:
    """Plays light-program bytecode as libskybrush's BytecodePlayer/CommandExecutor does: ``color_at(ms)``
    seeks forward (rewinding when asked for an earlier time) through the commands' wake-up times.

    The player starts black. SET_* shows its colour at once and then waits its duration; FADE_* goes
    linearly (truncated to integers) from the current colour to its target over its duration; a command
    without a duration (NOP, loops, jumps) takes 1 ms of the player's clock, as in libskybrush. Signal
    channels (the *_FROM_CHANNELS commands) read as black: a vehicle has no RC light channels here.
    """

    def __init__(self, code: bytes) -> None:
        self.code = bytes(code)
        self._rewind()

    # -------------------------------------------------------------- executor state
    def _rewind(self) -> None:
        self.pc = 0
        self.ended = len(self.code) == 0
        self.loops: list[list[int]] = []  # [start address, iterations left plus one (0 = forever)]
        self.color: RGB = BLACK
        self.fade_from: RGB = BLACK
        self.fade_to: RGB = BLACK
        self.fade_start = 0
        self.fade_len = 0
        self.fading = False
        self.clock0 = 0  # host time of the executor clock's zero
        self.cumulative = 0  # executor time at which the current command's wait ends
        self.wake = 0  # host time of the next command
        self.cmd_start = 0
        self.cur_ts = 0
        self.next_ts = 0
        self._reset_pending = True
        self._step(0)

    def _byte(self) -> int:
        if self.pc < len(self.code):
            b = self.code[self.pc]
            self.pc += 1
            return b
        self.pc += 1
        return _CMD_END

    def _varint(self) -> int:
        result, shift = 0, 0
        while True:
            b = self._byte()
            result |= (b & 0x7F) << shift
            shift += 7
            if not b & 0x80 or shift > 63:
                return result

    def _delay(self) -> int:
        duration = self._varint() * FRAME_MS
        self.cumulative += duration
        self.wake = max(self.wake, self.clock0 + self.cumulative)
        return duration

    def _set(self, color: RGB) -> None:
        self._delay()
        self.color = color
        self.fade_from = color
        self.fading = False

    def _fade(self, color: RGB) -> None:
        now = self.cmd_start
        self._delay()
        self.fade_to = color
        self.fade_start = now
        self.fade_len = self.wake - now
        self.fading = True
        self._fade_step(now)

    def _fade_step(self, now: int) -> bool:
        # in single precision, as libskybrush (a channel that lands on an integer is truncated alike)
        p = 0.0 if now < self.fade_start else (1.0 if self.fade_len == 0 else min(_f32((now - self.fade_start) / self.fade_len), 1.0))
        a, b = self.fade_from, self.fade_to
        self.color = tuple(int(min(max(_f32(a[i] + _f32((b[i] - a[i]) * p)), 0.0), 255.0)) for i in range(3))  # type: ignore[assignment]
        return p < 1.0

    def _execute(self) -> None:
        if self.ended:
            self.wake = self.cmd_start + 60000
            return
        c = self._byte()
        if c == _CMD_END:
            self.ended = True
        elif c == _CMD_NOP:
            pass
        elif c == _CMD_SLEEP:
            self._delay()
        elif c == _CMD_WAIT_UNTIL:
            deadline = self._varint() * FRAME_MS
            self.wake = max(self.wake, self.clock0 + deadline)
            self.cumulative = self.wake - self.clock0
        elif c in (_CMD_SET_COLOR, _CMD_FADE_COLOR):
            rgb = (self._byte(), self._byte(), self._byte())
            (self._set if c == _CMD_SET_COLOR else self._fade)(rgb)
        elif c in (_CMD_SET_GRAY, _CMD_FADE_GRAY):
            g = self._byte()
            (self._set if c == _CMD_SET_GRAY else self._fade)((g, g, g))
        elif c in (_CMD_SET_BLACK, _CMD_SET_WHITE):
            self._set(BLACK if c == _CMD_SET_BLACK else WHITE)
        elif c in (_CMD_FADE_BLACK, _CMD_FADE_WHITE):
            self._fade(BLACK if c == _CMD_FADE_BLACK else WHITE)
        elif c == _CMD_LOOP_BEGIN:
            n = self._byte()
            if len(self.loops) < MAX_LOOP_DEPTH:
                self.loops.append([self.pc, n])
        elif c == _CMD_LOOP_END:
            self._loop_end()
        elif c == _CMD_RESET_CLOCK:
            self.clock0 = self.cmd_start
            self.cumulative = 0
        elif c in (_CMD_SET_FROM_CH, _CMD_FADE_FROM_CH):
            self.pc += 3
            (self._set if c == _CMD_SET_FROM_CH else self._fade)(BLACK)
        elif c == _CMD_JUMP:
            self.pc = self._varint()
            self.loops.clear()
        elif c == _CMD_TRIG_JUMP:
            params = self._byte()
            if params & 0x30:
                self._varint()  # no signal channels: a trigger never fires
        elif c in (_CMD_SET_PYRO, _CMD_SET_PYRO_ALL):
            self._byte()
        else:
            self.ended = True  # unknown command code: execution stops (libskybrush sets an error)

    def _loop_end(self) -> None:
        if not self.loops:
            return
        top = self.loops[-1]
        if top[1] == 0:
            self.pc = top[0]
        elif top[1] == 1:
            self.loops.pop()
        else:
            top[1] -= 1
            self.pc = top[0]

    def _step(self, now: int) -> int:
        if self._reset_pending:
            self.clock0 = now
            self.cumulative = 0
            self.color = self.fade_from = BLACK
            self._reset_pending = False
            self.wake = now
        if self.ended:
            self.wake = now + 60000
            return self.wake
        if self.fading and not self._fade_step(now):
            self.fading = False
            self.fade_from = self.fade_to
        if now >= self.wake:
            self.cmd_start = now
            self._execute()
        return self.wake

    # -------------------------------------------------------------- public
    def color_at(self, t_ms: int) -> RGB:
        """The colour ``t_ms`` milliseconds after the show start."""
        t_ms = max(int(t_ms), 0)
        if t_ms < self.cur_ts:
            self._rewind()
        guard = 0
        while t_ms > self.next_ts:
            proposal = self._step(self.next_ts)
            if proposal <= self.next_ts:
                proposal = self.next_ts + 1
            self.cur_ts, self.next_ts = self.next_ts, proposal
            guard += 1
            if guard > 2_000_000:  # a program that never waits (an endless loop of NOPs)
                break
        self.next_ts = self._step(t_ms)
        self.cur_ts = t_ms
        return self.color


# ---------------------------------------------------------------------- the file
@dataclass(frozen=True)
class SkybFile:
    """A parsed ``.skyb``: version, the first block of each type, and the parsed trajectory."""

    version: int
    crc_checked: bool
    blocks: tuple[tuple[int, bytes], ...]
    trajectory: Trajectory | None
    light_program: bytes | None
    has_yaw_control: bool

    def block(self, kind: int) -> bytes | None:
        """The body of the first block of ``kind`` (None if there is none)."""
        return next((b for k, b in self.blocks if k == kind), None)


def parse_skyb(data: bytes) -> SkybFile:
    """Parse a whole ``.skyb`` file; ShowFileError says what is wrong (bad header, CRC, truncated block)."""
    data = bytes(data)
    if len(data) < 5 or data[:4] != MAGIC:
        raise ShowFileError("not a Skybrush binary show file (no 'skyb' header)")
    version = data[4]
    if version not in (1, 2):
        raise ShowFileError(f"unsupported .skyb version {version} (1 and 2 are read)")
    off = 5
    features = 0
    crc_checked = False
    if version == 2:
        if len(data) < 6:
            raise ShowFileError("truncated .skyb header (no feature byte)")
        features = data[5]
        off = 6
        if features & FEATURE_CRC32:
            if len(data) < 10:
                raise ShowFileError("truncated .skyb header (no CRC32)")
            expected = struct.unpack_from("<I", data, 6)[0]
            observed = ap_crc32(data[:6] + b"\0\0\0\0" + data[10:])
            if expected != observed:
                raise ShowFileError(f"CRC32 mismatch: header says {expected:#010x}, contents give {observed:#010x}")
            crc_checked = True
            off = 10
    blocks: list[tuple[int, bytes]] = []
    while off < len(data):
        if off + 3 > len(data):
            raise ShowFileError(f"truncated block header at byte {off}")
        kind = data[off]
        length = struct.unpack_from("<H", data, off + 1)[0]
        off += 3
        if off + length > len(data):
            raise ShowFileError(f"block {len(blocks)} (type {kind}) needs {length} bytes, "
                                f"{len(data) - off} are left")
        blocks.append((kind, data[off:off + length]))
        off += length
    first = {k: b for k, b in reversed(blocks)}
    traj_body = first.get(BLOCK_TRAJECTORY)
    traj = parse_trajectory(traj_body) if traj_body is not None else None
    return SkybFile(version, crc_checked, tuple(blocks), traj, first.get(BLOCK_LIGHT_PROGRAM),
                    BLOCK_YAW_CONTROL in first)


__all__ = ["LightPlayer", "Segment", "SkybFile", "Trajectory", "TrajectoryStats", "ap_crc32", "parse_skyb",
           "parse_trajectory", "trajectory_stats", "travel_time_s"]
