"""Skybrush binary show files (``.skyb``): the per-drone file that Skybrush's firmware plays onboard.

One file holds one drone's show: its trajectory and its light program. The layout is the one
skybrush-server writes (``flockwave/server/show/formats.py``, which uploads it to a drone as
``/collmot/show.skyb`` over MAVLink FTP) and libskybrush parses (``src/formats/binary.c``,
``src/trajectory/``, ``src/lights/``). Every integer is little-endian::

    header     "skyb"  version u8 = 2  features u8 = 0x01 (CRC32)  crc32 u32
    blocks     type u8  length u16  body[length]         (length <= 65535; types below)
      1 trajectory     scale u8 (1..127; bit 7 "has yaw" is 0)
                       start point: x, y, z, yaw int16 (yaw 0)
                       segments, each: format u8 (2 bits per axis: x | y << 2 | z << 4 | yaw << 6;
                                       0 constant, 1 linear, 2 cubic Bézier, 3 degree-7 Bézier)
                                       duration u16 (ms)
                                       x values, then y values, then z values (none for yaw):
                                       0 -> none, 1 -> the end, 2 -> c1, c2, the end (3 -> 7 values)
      2 light program  Skybrush light bytecode (:func:`shows.skybrush.encode_light_program`)

- A segment starts where the previous one ended (the first at the start point); segment k starts at
  the sum of the durations before it, in whole milliseconds from show start (t = 0).
- A coordinate is stored as ``int(metres * 1000 / scale)`` (truncated toward zero, as skybrush-server
  does, so that every value fits in an int16) and read as ``value * scale`` millimetres. ``scale`` is
  skybrush-server's choice: ``ceil((ceil(max |coordinate| * 1000) + 1) / 32768)`` over every keypoint
  and control point, so a show within ±32.767 m has 1 mm steps, ±135 m 5 mm steps.
- ``crc32`` is ArduPilot's CRC32 (MAVLink FTP's: reflected polynomial 0x04C11DB7, initial value 0, no
  final xor) of the whole file with the four CRC bytes taken as zero.
- Coordinates are the show frame's (ENU metres, x right of the audience, y away from it, z up), which
  is Skybrush's local frame once its orientation (the bearing of X) is heading + 90°:
  :func:`shows.skybrush.orientation_deg`. The file holds no origin: the ground station sends it.

Our trajectories are cubic Hermite splines, so each keyframe interval is one cubic Bézier exactly (a
segment with no motion is written constant, as in the .skyc). Keyframe times are rounded to whole
milliseconds on the absolute timeline (no drift); a segment longer than 65 s is split into equal
pieces (de Casteljau); a first keyframe after t = 0 gets a constant segment before it (a drone sits at
its first position until then). Light times are 20 ms ticks, as in the .skyc.
"""

from __future__ import annotations

import math
import re
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ExportError, SkybFormatError
from .io import replace_dir
from .model import Drone, Show
from .skybrush import encode_light_program, orientation_deg, trajectory_points

#: File marker, and the version and feature flags we write (version 2, CRC32 present).
SKYB_MARKER = b"skyb"
SKYB_VERSION = 2
FEATURE_CRC32 = 0x01
#: Block types (libskybrush ``sb_binary_block_type_t``).
BLOCK_TRAJECTORY, BLOCK_LIGHT_PROGRAM, BLOCK_COMMENT, BLOCK_RTH_PLAN, BLOCK_YAW_CONTROL, BLOCK_EVENT_LIST = range(1, 7)
#: Segment formats per axis: values stored after the duration.
FMT_CONSTANT, FMT_LINEAR, FMT_CUBIC, FMT_POLY7 = 0, 1, 2, 3
VALUES_PER_FORMAT = {FMT_CONSTANT: 0, FMT_LINEAR: 1, FMT_CUBIC: 3, FMT_POLY7: 7}
#: Limits of the format: block body and segment duration (u16), scale (7 bits).
MAX_BLOCK_BYTES = 65535
MAX_SEGMENT_MS = 65535
MAX_SCALE = 127
#: Segments longer than this are split (skybrush-server's ``max_length=65`` s).
SPLIT_SEGMENT_MS = 65000
#: The files an export writes into its folder (and the only ones it will replace there).
SKYB_NAME = re.compile(r"Drone [1-9][0-9]*\.skyb")

_BLOCK_HEADER = struct.Struct("<BH")
_POINT = struct.Struct("<hhhh")
_HEADER_BYTES = len(SKYB_MARKER) + 2 + 4


def crc32_ap(data: bytes, crc: int = 0) -> int:
    """ArduPilot's CRC32 (MAVLink FTP's and the .skyb header's): zlib's polynomial, initial value
    ``crc`` (0 to start), no final xor."""
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF


def skyb_file_name(drone: Drone) -> str:
    """``Drone <id+1>.skyb``: 1-based like MAVLink system ids and the per-drone CSV exports."""
    return f"Drone {drone.id + 1}.skyb"


# --------------------------------------------------------------------------------------------- encoding


@dataclass(frozen=True)
class _Segment:
    duration_ms: int
    points_m: np.ndarray
    """(2, 3) start, end (no control points: linear or constant) or (4, 3) start, c1, c2, end."""


def _split(points: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """de Casteljau: the Bézier ``points`` (n, 3) split at parameter s into two of the same degree."""
    left, right, pts = [points[0]], [points[-1]], points
    while len(pts) > 1:
        pts = (1 - s) * pts[:-1] + s * pts[1:]
        left.append(pts[0])
        right.append(pts[-1])
    return np.array(left), np.array(right[::-1])


def _segments(drone: Drone) -> tuple[np.ndarray, list[_Segment], int]:
    """Start point (3,), the segments of a drone's trajectory on the absolute millisecond timeline, and
    the scale (skybrush-server's ``propose_scaling_factor``: the smallest that fits every keypoint and
    control point in an int16; pieces of a split segment lie within their hull)."""
    keys = trajectory_points(drone)
    extreme = max(max(abs(c) for c in p) for k in keys for p in [k[1], *k[2]])
    scale = max(math.ceil((math.ceil(extreme * 1000.0) + 1) / 32768), 1)
    ms = [int(round(k[0] * 1000.0)) for k in keys]
    start = np.asarray(keys[0][1], dtype=np.float64)
    out: list[_Segment] = []
    if ms[0] > 0:
        out.append(_Segment(ms[0], np.array([start, start])))
    for k in range(1, len(keys)):
        dur = ms[k] - ms[k - 1]
        if dur <= 0:
            raise ExportError(f"drone {drone.id + 1}: trajectory keyframes {k - 1} and {k} (t = {keys[k - 1][0]:.6f} s, "
                              f"{keys[k][0]:.6f} s) are less than 1 ms apart; .skyb times are whole milliseconds")
        pts = np.array([keys[k - 1][1], *keys[k][2], keys[k][1]], dtype=np.float64)
        pieces = dur // SPLIT_SEGMENT_MS + 1
        done_ms = 0
        for j in range(1, pieces + 1):
            end_ms = dur if j == pieces else int(round(dur * j / pieces))
            if j < pieces:  # equal pieces, split as skybrush-server does (1/n of what is left)
                head, pts = _split(pts, 1.0 / (pieces - j + 1))
            else:
                head = pts
            out.append(_Segment(end_ms - done_ms, head))
            done_ms = end_ms
    return start, out, scale


def _axis(values: list[int]) -> tuple[int, bytes]:
    """Format and stored values of one axis of a segment (``values``: start, [c1, c2,] end)."""
    if all(v == values[0] for v in values):
        return FMT_CONSTANT, b""
    fmt = FMT_LINEAR if len(values) == 2 else FMT_CUBIC
    return fmt, struct.pack(f"<{len(values) - 1}h", *values[1:])


def encode_trajectory_block(drone: Drone) -> bytes:
    """The body of a drone's trajectory block (see the module docstring)."""
    start, segments, scale = _segments(drone)
    if scale > MAX_SCALE:
        raise ExportError(f"drone {drone.id + 1}: the trajectory reaches {scale * 32.768:.0f} m from the origin; "
                          f".skyb coordinates reach at most {MAX_SCALE * 32.767:.0f} m")
    unit = 1000.0 / scale
    out = bytearray([scale])
    q0 = [int(c * unit) for c in start]
    out += _POINT.pack(*q0, 0)
    for seg in segments:
        q = [[int(c * unit) for c in p] for p in seg.points_m]
        axes = [_axis([p[a] for p in q]) for a in range(3)]
        out += _BLOCK_HEADER.pack(axes[0][0] | axes[1][0] << 2 | axes[2][0] << 4, seg.duration_ms)
        for _, data in axes:
            out += data
    return bytes(out)


def _block(kind: int, body: bytes, what: str) -> bytes:
    if len(body) > MAX_BLOCK_BYTES:
        raise ExportError(f"{what} needs {len(body)} bytes; a .skyb block holds at most {MAX_BLOCK_BYTES}")
    return _BLOCK_HEADER.pack(kind, len(body)) + body


def encode_drone(show: Show, index: int) -> bytes:
    """The ``.skyb`` bytes of drone ``index`` (0-based, as ``show.drones[index]``): version 2 with its
    CRC32, a trajectory block then a light program block (the order skybrush-server writes).

    This is the file a ground station uploads for the Skybrush firmware's onboard playback: skybrush-server
    puts it on the vehicle as ``/collmot/show.skyb`` over MAVLink FTP, then sends COMMAND_INT
    MAV_CMD_USER_2 (31011, frame GLOBAL) with param1 = 0 (the "set show origin" code), param4 = the
    orientation (:func:`shows.skybrush.orientation_deg`, the bearing of X), x, y = latitude, longitude
    × 1e7 and z = AMSL in mm (-32768000 for none), the same for every drone.
    The trajectory starts at t = 0 of the show (the firmware's show clock, started by the GCS), in the
    show frame's metres; before its first keyframe a drone sits at its first position, after its last
    at its last. Raises ExportError (one line naming the drone) when the drone cannot be written: a
    trajectory farther than 4,161 m from the origin, keyframes less than 1 ms apart, or a block over
    65,535 bytes (about 3,100 moving segments); IndexError for an index outside the show.
    """
    if not 0 <= index < show.drone_count:
        raise IndexError(f"drone index {index} is outside the show's 0..{show.drone_count - 1}")
    drone = show.drones[index]
    blocks = (_block(BLOCK_TRAJECTORY, encode_trajectory_block(drone), f"drone {drone.id + 1}: the trajectory")
              + _block(BLOCK_LIGHT_PROGRAM, encode_light_program(drone.lights), f"drone {drone.id + 1}: the light program"))
    head = SKYB_MARKER + bytes([SKYB_VERSION, FEATURE_CRC32])
    crc = crc32_ap(blocks, crc32_ap(head + b"\0\0\0\0"))
    return head + struct.pack("<I", crc) + blocks


def skyb_files(show: Show) -> Iterator[tuple[str, bytes]]:
    """(file name, .skyb bytes) of every drone, made one at a time."""
    for index, drone in enumerate(show.drones):
        yield skyb_file_name(drone), encode_drone(show, index)


def skyb_warnings(show: Show) -> list[str]:
    """What an operator must know before flying the .skyb files of a show (one line each)."""
    if show.frame.origin_lat_deg is None:
        return ["the show has no geodetic origin: the .skyb files hold show-frame coordinates only, and the "
                "ground station has no origin to send (MAV_CMD_USER_2) before the drones can fly them; "
                f"their orientation would be {orientation_deg(show.frame):g} deg (the bearing of X)"]
    return []


def write_skyb_dir(show: Show, folder: str | Path) -> list[Path]:
    """Make folder hold one ``Drone <n>.skyb`` per drone and nothing else, all at once (written beside
    it, then swapped in; a folder holding other files is refused; on any error nothing changes);
    returns the paths."""
    folder = Path(folder)
    replace_dir(folder, skyb_files(show), SKYB_NAME)
    return [folder / skyb_file_name(d) for d in show.drones]


# --------------------------------------------------------------------------------------------- decoding


@dataclass(frozen=True)
class SkybFile:
    """A parsed .skyb: header fields and the blocks as (type, body) pairs, in file order."""

    version: int
    features: int
    crc32: int | None
    blocks: tuple[tuple[int, bytes], ...]

    def block(self, kind: int) -> bytes:
        """The body of the first block of this type (SkybFormatError when there is none)."""
        for k, body in self.blocks:
            if k == kind:
                return body
        raise SkybFormatError(f"no block of type {kind}")


def read_skyb(data: bytes) -> SkybFile:
    """Parse a .skyb (version 1 or 2) and check its CRC32 when it has one; SkybFormatError (one line,
    with the byte offset) on anything malformed."""
    if data[:4] != SKYB_MARKER:
        raise SkybFormatError(f"byte 0: expected the marker b'skyb', got {bytes(data[:4])!r}")
    if len(data) < 5 or data[4] not in (1, 2):
        raise SkybFormatError(f"byte 4: version {data[4] if len(data) > 4 else None} is not 1 or 2")
    version, features, crc, pos = data[4], 0, None, 5
    if version == 2:
        if len(data) < 6:
            raise SkybFormatError("byte 5: the feature flags are missing")
        features, pos = data[5], 6
        if features & FEATURE_CRC32:
            if len(data) < _HEADER_BYTES:
                raise SkybFormatError("byte 6: the CRC32 is cut short")
            crc = struct.unpack_from("<I", data, 6)[0]
            observed = crc32_ap(data[_HEADER_BYTES:], crc32_ap(bytes(data[:6]) + b"\0\0\0\0"))
            if observed != crc:
                raise SkybFormatError(f"byte 6: CRC32 {crc:08x} in the header, {observed:08x} computed")
            pos = _HEADER_BYTES
    blocks = []
    while pos < len(data):
        if pos + 3 > len(data):
            raise SkybFormatError(f"byte {pos}: block header cut short")
        kind, length = _BLOCK_HEADER.unpack_from(data, pos)
        if pos + 3 + length > len(data):
            raise SkybFormatError(f"byte {pos}: block of type {kind} says {length} bytes, {len(data) - pos - 3} left")
        blocks.append((kind, bytes(data[pos + 3:pos + 3 + length])))
        pos += 3 + length
    return SkybFile(version, features, crc, tuple(blocks))


@dataclass(frozen=True)
class SkybTrajectory:
    """A decoded trajectory block: scale, start point (metres) and segments.

    segments: (start_ms, duration_ms, per-axis control values in metres, start point first).
    """

    scale: int
    start_m: tuple[float, float, float]
    segments: tuple[tuple[int, int, tuple[tuple[float, ...], ...]], ...]

    def sample(self, t_s: np.ndarray) -> np.ndarray:
        """Positions (T, 3) in metres at times t_s (T,) as the firmware plays them: the start point
        before the first segment's start, the last end point after the last segment."""
        t_ms = np.atleast_1d(np.asarray(t_s, dtype=np.float64)) * 1000.0
        out = np.broadcast_to(np.asarray(self.start_m), (len(t_ms), 3)).copy()
        for t0, dur, axes in self.segments:
            ends = np.array([ax[-1] for ax in axes])
            out[t_ms >= t0 + dur] = ends
            inside = (t_ms >= t0) & (t_ms < t0 + dur)
            if not inside.any():
                continue
            s = (t_ms[inside] - t0) / dur
            for a, ctrl in enumerate(axes):
                n = len(ctrl) - 1
                out[inside, a] = sum(math.comb(n, i) * (1 - s) ** (n - i) * s ** i * c for i, c in enumerate(ctrl))
        return out


def decode_trajectory_block(body: bytes) -> SkybTrajectory:
    """Decode a trajectory block body (SkybFormatError on a malformed one)."""
    if len(body) < 9:
        raise SkybFormatError(f"trajectory block of {len(body)} bytes; the start point needs 9")
    scale = body[0] & 0x7F
    if scale == 0:
        raise SkybFormatError("trajectory block: scale 0")
    unit_m = scale / 1000.0
    x, y, z, _ = _POINT.unpack_from(body, 1)
    current = [x * unit_m, y * unit_m, z * unit_m]
    start = tuple(current)
    pos, t_ms, segments = 9, 0, []
    while pos < len(body):
        if pos + 3 > len(body):
            raise SkybFormatError(f"trajectory byte {pos}: segment header cut short")
        fmt, dur = _BLOCK_HEADER.unpack_from(body, pos)
        pos += 3
        axes = []
        for a in range(4):
            n = VALUES_PER_FORMAT[(fmt >> (2 * a)) & 0x03]
            if pos + 2 * n > len(body):
                raise SkybFormatError(f"trajectory byte {pos}: segment values cut short")
            vals = struct.unpack_from(f"<{n}h", body, pos)
            pos += 2 * n
            if a < 3:
                axes.append((current[a], *[v * unit_m for v in vals]))
        segments.append((t_ms, dur, tuple(axes)))
        current = [ax[-1] for ax in axes]
        t_ms += dur
    return SkybTrajectory(scale, (float(start[0]), float(start[1]), float(start[2])), tuple(segments))
